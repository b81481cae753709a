"""``strains_v0``: one PettingZoo agent per strain, each setting its cells' conjugation
effort and growth, at a growth cost (the plasmid burden).

## Description
A scene's colony (default ``traps``: two side traps on a main channel with
flow, each holding a donor strain and two recipient strains, so 6 strains;
``plain`` has 2, ``mixing`` 2) is simulated by
:class:`conjugation_env.sim.Simulator` (the DiSCUS model, see ``docs/model.md``).  It
first grows with every strain at the model's rates (effort 1, growth 1) to
``start_minutes`` (default 100); then, every ``decision_minutes`` (default 20)
simulated minutes until ``end_minutes`` (default: the scene's ``minutes``;
traps 600, so 25 decisions), every strain's agent chooses, for its own cells,

* a **conjugation effort** e in [0, ``max_effort``]: an eligible plasmid
  carrier of the strain succeeds in a conjugation trial with probability
  ``1 - (1 - p)**e`` instead of the model's p (p_d, p_t1 or p_t2): e = 0
  never transfers, e = 1 is the model
  (:meth:`~conjugation_env.sim.Simulator.set_strain_modulation`);
* a **growth modulation** g in [0, 1]: at a growth tick an unpressured cell
  grows with chance g (1 = the model);

and both are held for the whole interval.  Nothing else is controlled: in a
flow scene the main-channel flow stays at the scene's ``flow_strength`` (traps:
40 lattice units per minute; override with ``parameters={"flow_strength": ...}``).

**Plasmid burden.**  Effort costs growth to the cells that carry the plasmid:
a carrier grows with chance ``g * (1 - burden * e / max_effort)`` (plasmid-free
cells with chance g).  The simulator's growth modulation is per strain, not per
cell, so the strain's growth chance over the interval is the mean of that
per-cell rule over the strain's cells at the decision instant::

    growth_chance = g * (1 - burden * f * e / max_effort)

with f the fraction of the strain's living cells that carry the plasmid
(donor strains: f = 1; a recipient strain's carriers are its
transconjugants, whose effort drives their own onward transfers).
``burden`` in [0, 1] (default 0.5: at full effort a carrier grows half as
often), ``max_effort`` > 0 (default 2, so that the middle of the action range
is the model's effort 1).  ``info[agent]["growth_chance"]`` is the value used.

## Agents
``possible_agents = ["strain_0", "strain_1", ...]``, agent ``strain_i``
controlling ``scene.strains[i]`` (names in ``info[agent]["strain"]``).  A
*donor strain* is one whose scene populations start with the plasmid (role
donor or transconjugant); the others are *recipient strains*.

## Action space (per agent, the same for all)
``Box(-1, 1, (2,), float32)``: ``[a_e, a_g]`` -> effort ``e = (a_e + 1) / 2 *
max_effort``, growth modulation ``g = (a_g + 1) / 2``.  A bad action (outside
the space, wrong shape or type, NaN) raises ``ValueError`` naming the agent and
the space; nothing is clipped.  Every agent in :attr:`agents` needs an action;
an action for an agent that has finished is ignored; an unknown name is an error.

## Observation space (per agent, the same for all)
All float32 in [0, 1]:

* default: ``Dict({"grid": Box(0, 1, (4, H, W)), "scalars": Box(0, 1, (14,))})``.
  ``grid`` channels 0-2: the shared occupancy grid of
  :func:`~conjugation_env.envs.observation.role_grid` (area fraction of
  each ``H x W`` bin covered by donors, recipients, transconjugants; row 0 =
  top of the domain); channel 3: the same for the agent's own strain's cells
  (all roles).  ``scalars`` 0-7: the shared
  :data:`~conjugation_env.envs.observation.SCALAR_NAMES` (progress, donors,
  recipients, transconjugants (each / capacity), Y, mixes left (always 0),
  flow / 150, washed-out fraction); 8-13 the agent's own
  :data:`AGENT_SCALAR_NAMES`: its living cells / capacity, the fraction of
  them carrying the plasmid, donor strain (1) or recipient strain (0), its
  effort / max_effort and growth modulation g as last chosen (before the first
  decision: the model's 1 / max_effort and 1), and its index i / (n - 1).
* ``flat_obs=True``: one ``Box(0, 1, (4*H*W + 14,))``, the grid raveled
  (C-order: channel, row, column) then the scalars: for ``MlpPolicy``, and
  needed by SuperSuit's ``black_death`` (Box observations only).

``grid_shape`` default 36 x 36; :meth:`StrainsParallelEnv.state` is the shared
part alone (flat: 3*H*W grid then the 8 shared scalars).  ``env.observation_layout``
(an :class:`~conjugation_env.envs.observation.ObservationLayout`) names the parts
of an agent's observation, either form: ``layout.split(obs)["own_plasmid"]``.

## Rewards (``reward_mode``)
* ``"cooperative"`` (default): every agent gets the colony's gain minus what the
  burden cost it::

      reward = Y(now) - Y(previous decision) - burden_price * lost / (length * N)

  Y = T/(R+T) of the whole colony.  ``lost`` is the growth the plasmid burden
  actually cost in the step, in lattice units of elongation, from the model:
  summed over the strains, the strain's growth opportunities in the step (its
  cells that passed the pressure tests at a growth tick,
  ``Simulator.growth_trials_by_strain``; each grows one lattice unit with the
  strain's growth chance) times the chance the burden took away, ``g -
  growth_chance = g * burden * f * e / max_effort`` (the expected growth lost at
  the opportunities the strain really had; ``info[agent]["growth_lost"]`` per
  strain).  ``length`` (the model's birth length, lattice units) is the
  elongation of one cell cycle, so ``lost / length`` is cells not made, and
  ``N`` the living cells at the decision: the charge is the relative growth the
  burden cost (cells lost per cell), priced at ``burden_price`` units of Y per
  unit (``info[agent]["burden_charge"]``).  Effort 0 is never charged, and
  ``burden_price=0`` is the plain ``Y(end) - Y(start)`` return.  The default
  0.5 makes the trade-off real: on traps (defaults, training seeds 0-7, every
  strain at one constant effort, growth 1) the Y gain was -0.035, 0.133,
  0.312, 0.281, 0.350 at effort 0, 0.5, 1, 1.5, 2 and the charge at price 1 was
  0.48 at effort 1 and 0.93 at effort 2, so at price 0.5 the best constant
  effort is 1 (return 0.07), not the maximum (-0.12); at price 1 it would be 0.
  The growth modulation g itself is not charged, and slowing growth pays: fewer
  new plasmid-free cells dilute Y, and there is less growth for the burden to
  take.  Every strain at effort 1.5 and growth 0.25 returns 0.285 on training
  seeds 0-14 against 0.028 for the model's effort 1 at growth 1, the best of
  20 constant actions (``tuned-action`` in :mod:`agents.strains`).
* ``"competitive"``: per step, let ``at_risk_k`` = plasmid-free cells of strain
  k at the decision plus those born to them by division during the step (every
  recipient cell that could have been converted), ``at_risk`` their sum over
  strains, ``transfers_k`` the transfers given by strain k's cells in the step
  (``sim.conjugations_by_strain``), and ``conversions_k`` strain k's cells
  that received the plasmid in the step (``R_k(before) + divisions - wash-outs
  - R_k(after)``, counted from the ledger).  Then

  - donor strain k: ``transfers_k / max(1, at_risk)`` in [0, 1] (the share of
    all convertible cells it converted; the donor strains' rewards sum to at
    most 1; effort 0 earns exactly 0);
  - recipient strain k: ``-conversions_k / max(1, at_risk_k)`` in [-1, 0] (minus
    the share of its own convertible cells that got the plasmid).

  The burden is in these rewards only through the transfers it slows down.
  ``info[agent]`` has ``transfers``, ``conversions``, ``at_risk``, ``growth_lost``
  and ``burden_charge`` for both modes.

## Episode end and dead strains
The episode ends after ``n_decisions = ceil((end - start) / decision_minutes)``
decisions: every agent left is *terminated* there (``terminated=True``,
``truncated=False``).  That is the task's end, not a cut-off: the return is
complete there and the progress is observed, so a learner must not bootstrap
a value beyond it (RLlib bootstraps truncated episodes; the Gymnasium envs end
the same way).  ``truncated`` is never set.  A strain whose cells are
all gone (washed out; a recipient strain converted to transconjugants is
still alive) is *terminated*: its agent gets one last observation, reward and
``terminated=True`` in that step, and is removed from :attr:`agents` (PettingZoo's
agent death; it never comes back).  Every possible agent is in :attr:`agents`
at reset, even a strain already extinct at the end of pre-growth: it is then
terminated at the first step.  When every cell is gone all agents terminate.

SuperSuit's vector envs need a fixed agent set: wrap with ``black_death``
(dead agents then get zero observations and rewards until the episode ends),
which takes Box observations (``flat_obs=True``).  Use
:func:`conjugation_env.strains_v0.black_death`: SuperSuit 3.11's
``black_death_v3`` ends the episode only when every agent is terminated *and*
truncated, so this env's end (terminated only) never reaches the vector env
(the episode never resets); the helper adds the missing end (fixed upstream in
SuperSuit PR #265).

## Parameter sharing (SuperSuit + Stable-Baselines3)
One policy for every strain: the recipe is in :mod:`conjugation_env.strains_v0`,
which holds this env's constructors (``parallel_env``, ``env``, ``raw_env``) and
``black_death``.

## Starting state, seeding and the reset cache
As :class:`~conjugation_env.envs.conjugation.ConjugationEnv`: both wrap the
same episode engine (:class:`~conjugation_env.envs.engine.EpisodeEngine`, this
env's :attr:`~StrainsParallelEnv.engine`).  ``reset(seed=s)`` seeds the env's
generator ``np_random`` as Gymnasium does (``seed=None`` continues it, or starts
one from fresh entropy), which draws the simulator seed (from
``range(initial_states)`` if set, else from [0, 2**31 - 1)); the episode starts
from the cached pre-grown state of that seed, so equal seeds give equal
trajectories (``cache_info()`` counts hits and misses).  ``reset`` accepts
``options`` (PettingZoo's API) and ignores them.

## Info (per agent)
``strain`` (name), ``donor_strain``, ``cells``, ``plasmid_cells``, ``effort``,
``growth_modulation``, ``growth_chance``, ``transfers``, ``conversions``,
``at_risk``, ``growth_lost`` (lattice units), ``burden_charge`` (units of Y)
(this step; 0 at reset), ``Y``, ``minutes`` (simulated),
``decision``, ``sim_seed``; at reset ``cache_hit``.

## Rendering
``"rgb_array"``: ``(H, W, 3)`` uint8 frames and ``"human"``: a matplotlib
window, both ConjugationEnv's (:mod:`conjugation_env.envs.rendering`:
:func:`conjugation_env.sim.render.render_rgb`, with time and counts, and flow
arrows in flow scenes); ``metadata["render_fps"]`` 4.  ``render_colours="strain"``
draws every strain in its own colour (:data:`conjugation_env.sim.render.STRAIN_COLOURS`,
plasmid carriers outlined in white), so the six strains of ``traps`` can be told
apart; the default ``"auto"`` (as ``"role"`` in scenes with conjugation) draws
donors red, recipients yellow and transconjugants green.
"""

from __future__ import annotations

from collections.abc import Mapping
from os import PathLike
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ..checks import number
from ..sim.cells import DIVIDED, RECIPIENT, WASHED_OUT
from ..sim.scene import Scene
from ..sim.simulator import Simulator
from .engine import CACHE_SIZE, EngineSettings, EpisodeEngine, seeded_generator
from .observation import (
    CHANNELS,
    GRID_SHAPE,
    MAX_FLOW,
    SCALAR_NAMES,
    ObservationLayout,
    check_grid_shape,
    occupancy_grid,
    rod_lengths,
    role_grid,
    scalar_vector,
)
from .rendering import RENDER_FPS, RENDER_MODES, RENDER_WIDTH, Renderer
from .spaces import box_action, observation_space

__all__ = ["StrainsParallelEnv", "REWARD_MODES", "AGENT_SCALAR_NAMES", "GRID_CHANNELS"]

#: Accepted ``reward_mode`` values.
REWARD_MODES = ("cooperative", "competitive")
#: Defaults.
SCENE = "traps"
DECISION_MINUTES = 20.0
START_MINUTES = 100.0
MAX_EFFORT = 2.0
BURDEN = 0.5
#: Units of Y the cooperative reward charges per unit of relative growth lost to the burden.
BURDEN_PRICE = 0.5
#: The agent's own scalars (observation scalars 8-13).
AGENT_SCALAR_NAMES = ("own_cells", "own_plasmid", "donor_strain", "effort", "growth",
                      "strain_index")
#: Grid channels of an agent's observation.
GRID_CHANNELS = (*CHANNELS, "own_strain")


class StrainsParallelEnv(EngineSettings, ParallelEnv):
    """One agent per strain of a scene; see the module docstring for the whole story.

    Parameters
    ----------
    scene:
        A shipped scene name (``"traps"``, ``"plain"``, ``"traps:strong"``), a
        scene file path, or a :class:`~conjugation_env.sim.scene.Scene`.
    reward_mode:
        ``"cooperative"`` (shared change in Y) or ``"competitive"``.
    decision_minutes, start_minutes, end_minutes:
        Simulated minutes between decisions (> 0), of pre-growth (>= 0), and
        the end of the episode (> start; default the scene's ``minutes``).
    max_effort:
        Conjugation effort at action component 0 = +1 (> 0; 1 = the model).
    burden:
        Growth cost of effort for plasmid carriers, in [0, 1] (see the burden formula).
    burden_price:
        What the cooperative reward charges for the growth the burden cost, in
        units of Y per unit of relative growth lost (>= 0; 0: no charge).
    grid_shape:
        Grid bins ``(rows, columns)`` or one integer, each in [4, 512].
    flat_obs:
        One flat ``Box`` per agent instead of the ``Dict``.
    parameters:
        Model parameter overrides (e.g. ``{"flow_strength": 150}``).
    cache_size, initial_states:
        The reset cache (see :class:`~conjugation_env.envs.engine.EpisodeEngine`).
    render_mode:
        ``None``, ``"rgb_array"`` or ``"human"``.
    render_width:
        Frame width in pixels (even, in [16, 2000]).
    render_colours:
        ``"auto"``, ``"role"`` or ``"strain"``: cells in their role or strain colour
        (see the module docstring).
    """

    metadata = {"name": "strains_v0", "render_modes": list(RENDER_MODES),
                "render_fps": RENDER_FPS, "is_parallelizable": True}

    def __init__(self, scene: str | PathLike | Scene = SCENE, *,
                 reward_mode: str = "cooperative",
                 decision_minutes: float = DECISION_MINUTES,
                 start_minutes: float = START_MINUTES, end_minutes: float | None = None,
                 max_effort: float = MAX_EFFORT, burden: float = BURDEN,
                 burden_price: float = BURDEN_PRICE,
                 grid_shape: int | tuple[int, int] = GRID_SHAPE, flat_obs: bool = False,
                 parameters: Mapping[str, Any] | None = None, cache_size: int = CACHE_SIZE,
                 initial_states: int | None = None, render_mode: str | None = None,
                 render_width: int = RENDER_WIDTH, render_colours: str = "auto") -> None:
        if reward_mode not in REWARD_MODES:
            raise ValueError(f"reward_mode={reward_mode!r}: expected one of "
                             f"{', '.join(repr(m) for m in REWARD_MODES)}")
        self.reward_mode = reward_mode
        self.max_effort = number("max_effort", max_effort, lo=0.0, lo_open=True,
                                 unit="conjugation effort at action +1")
        self.burden = number("burden", burden, lo=0.0, hi=1.0,
                             unit="growth cost of full effort to a carrier")
        self.burden_price = number("burden_price", burden_price, lo=0.0,
                                   unit="units of Y per cell of growth lost per cell")
        #: The episode engine: time grid, pre-growth, reset cache, live simulator.
        self.engine = EpisodeEngine(
            scene, parameters, decision_minutes=decision_minutes, start_minutes=start_minutes,
            end_minutes=end_minutes, cache_size=cache_size, initial_states=initial_states)
        self.grid_shape, self.flat_obs = check_grid_shape(grid_shape), bool(flat_obs)
        self._renderer = Renderer(render_mode, render_width, RENDER_FPS, render_colours)
        self.render_mode = render_mode
        #: The generator that draws simulator seeds (None before the first reset).
        self.np_random: np.random.Generator | None = None

        strains = self.scene.strains
        self.n_strains = len(strains)
        #: True for strains whose populations start with the plasmid.
        self.donor_strain = np.zeros(self.n_strains, dtype=bool)
        for pop in self.scene.populations:
            if pop.role != RECIPIENT:
                self.donor_strain[strains.index(pop.strain)] = True
        self.possible_agents = [f"strain_{k}" for k in range(self.n_strains)]
        self.agents: list[str] = []
        self._index = {a: k for k, a in enumerate(self.possible_agents)}

        #: The named parts of an agent's observation (:meth:`ObservationLayout.split`).
        self.observation_layout = ObservationLayout(
            self.grid_shape, GRID_CHANNELS, SCALAR_NAMES + AGENT_SCALAR_NAMES, self.flat_obs)
        self._state_layout = ObservationLayout(self.grid_shape, flat=True)
        self.state_space = observation_space(self._state_layout)
        self._action_spaces = {a: spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
                               for a in self.possible_agents}
        self._observation_spaces = {a: observation_space(self.observation_layout)
                                    for a in self.possible_agents}

        self._last_y = 0.0
        self._effort = np.ones(self.n_strains)
        self._growth = np.ones(self.n_strains)
        self._chance = np.ones(self.n_strains)

    # ======================================================================
    # PettingZoo API
    # ======================================================================
    def observation_space(self, agent: str) -> spaces.Space:
        """The agent's observation space (the same object at every call)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        """The agent's action space (the same object at every call)."""
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """Start an episode from the pre-grown colony of a drawn simulator seed.

        ``options`` is accepted (PettingZoo's API) and ignored.
        """
        self.np_random = seeded_generator(seed, self.np_random)
        hit = self.engine.reset(self.np_random)
        sim = self.engine.sim
        self._renderer.refresh(sim)
        self.agents = self.possible_agents[:]
        self._last_y = sim.Y
        self._effort = sim.strain_conjugation.astype(np.float64).copy()
        self._growth = sim.strain_growth.astype(np.float64).copy()
        self._chance = self._growth.copy()
        observations = self._observations(self.agents)
        zero = np.zeros(self.n_strains, dtype=np.int64)
        infos = self._infos(self.agents, zero, zero, zero, np.zeros(self.n_strains), 0.0)
        for info in infos.values():
            info["cache_hit"] = hit
        return observations, infos

    def step(self, actions: Mapping[str, Any]):
        """Apply every live agent's action, simulate ``decision_minutes``, observe.

        Returns ``(observations, rewards, terminations, truncations, infos)``,
        dicts keyed by the agents alive at the start of the step.
        """
        parsed = self._parse_actions(actions)  # every action checked before any is applied
        sim = self.engine.sim
        self._decide(sim, parsed)
        it0 = sim.iteration
        recipients0 = self._recipients(sim)
        given0 = sim.conjugations_by_strain.copy()
        trials0, cells0 = sim.growth_trials_by_strain.copy(), sim.cells.n
        self.engine.advance()
        transfers = sim.conjugations_by_strain - given0
        conversions, at_risk = self._conversions(sim, it0, recipients0)
        lost = (sim.growth_trials_by_strain - trials0) * (self._growth - self._chance)
        charge = self.burden_price * float(lost.sum()) / (sim.params.length * max(1, cells0))
        y = sim.Y
        delta_y = y - self._last_y
        self._last_y = y

        live = self.agents
        alive = np.bincount(sim.cells.strain, minlength=self.n_strains) > 0
        rewards, terminations, truncations = {}, {}, {}
        for agent in live:
            k = self._index[agent]
            rewards[agent] = self._reward(k, delta_y - charge, transfers, conversions, at_risk)
            terminations[agent] = self.engine.over or not bool(alive[k])
            truncations[agent] = False  # the last decision is the task's end (see the docs)
        observations = self._observations(live)
        infos = self._infos(live, transfers, conversions, at_risk, lost, charge)
        self.agents = [a for a in live if not (terminations[a] or truncations[a])]
        self._renderer.refresh(sim)
        return observations, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        """The current frame (``rgb_array``), or show it in a window (``human``)."""
        return self._renderer.render(self.engine.sim)

    def close(self) -> None:
        """Close the ``human`` window, if any (safe to call twice)."""
        self._renderer.close()

    def state(self) -> np.ndarray:
        """The shared part of the observations, flat: the 3-channel grid then the 8
        shared scalars (:attr:`state_space`)."""
        sim = self.engine.sim
        if sim is None:
            raise RuntimeError("state() before reset(): call reset() first")
        return self._state_layout.join(*self._shared(sim))

    # ======================================================================
    # Read-outs
    # ======================================================================
    @property
    def sim(self) -> Simulator | None:
        """The live simulator of the current episode (None before the first reset)."""
        return self.engine.sim

    @property
    def core(self) -> EpisodeEngine:
        """The episode engine, as :attr:`engine` (``core.cache_info()``, as before)."""
        return self.engine

    @property
    def decision(self) -> int:
        """Decisions taken in this episode."""
        return self.engine.decision

    def cache_info(self) -> dict[str, int]:
        """Reset cache statistics: hits, misses, entries, capacity."""
        return self.engine.cache_info()

    # ======================================================================
    # Internals
    # ======================================================================
    def _parse_actions(self, actions: Any) -> dict[str, np.ndarray]:
        """Every live agent's action, checked (float64 ``[a_e, a_g]``), or an error."""
        if self.engine.sim is None:
            raise RuntimeError("step() before reset(): call reset() first")
        if not self.agents:
            raise RuntimeError(f"the episode is over ({self.n_decisions} decisions, "
                               f"{self.end_minutes:g} min, or every strain gone): call reset()")
        if not isinstance(actions, Mapping):
            raise ValueError(f"actions={actions!r}: expected a dict agent -> action")
        unknown = [a for a in actions if a not in self._index]
        if unknown:
            raise ValueError(f"actions for unknown agents {unknown}; the agents are "
                             f"{self.possible_agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for live agents {missing}: every agent in "
                             f"env.agents needs one")
        return {a: box_action(actions[a], self._action_spaces[a], agent=a) for a in self.agents}

    def _decide(self, sim: Simulator, parsed: dict[str, np.ndarray]) -> None:
        """Set each acting strain's effort and growth chance (the burden formula)."""
        n_cells, carriers = self._strain_counts(sim)
        for agent, a in parsed.items():
            k = self._index[agent]
            effort = float((a[0] + 1.0) * 0.5 * self.max_effort)
            growth = float((a[1] + 1.0) * 0.5)
            share = 1.0 if self.donor_strain[k] else (carriers[k] / n_cells[k] if n_cells[k]
                                                       else 0.0)
            chance = growth * (1.0 - self.burden * share * effort / self.max_effort)
            chance = min(1.0, max(0.0, chance))  # float rounding only
            sim.set_strain_modulation(k, conjugation=effort, growth=chance)
            self._effort[k], self._growth[k], self._chance[k] = effort, growth, chance

    def _conversions(self, sim: Simulator, it0: int, recipients0: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        """``(conversions, at_risk)`` per strain since iteration ``it0``, from the ledger:
        at risk = plasmid-free cells at ``it0`` plus those born to them since."""
        ledger = sim.ledger
        window = ledger.column("fate_iteration") >= it0
        fate = ledger.column("fate")[window]
        was_recipient = ledger.column("fate_role")[window] == RECIPIENT
        strain = ledger.column("strain")[window].astype(np.int64)
        born = np.bincount(strain[(fate == DIVIDED) & was_recipient], minlength=self.n_strains)
        gone = np.bincount(strain[(fate == WASHED_OUT) & was_recipient],
                           minlength=self.n_strains)
        at_risk = recipients0 + born
        return at_risk - gone - self._recipients(sim), at_risk

    def _reward(self, k: int, shared: float, transfers: np.ndarray, conversions: np.ndarray,
                at_risk: np.ndarray) -> float:
        """Strain ``k``'s reward for the step (see the module docstring's Rewards):
        ``shared`` (the change in Y minus the burden charge) when cooperative."""
        if self.reward_mode == "cooperative":
            return float(shared)
        if self.donor_strain[k]:
            return float(transfers[k] / max(1, int(at_risk.sum())))
        return float(-conversions[k] / max(1, int(at_risk[k])))

    def _strain_counts(self, sim: Simulator) -> tuple[np.ndarray, np.ndarray]:
        """Living cells, and those carrying the plasmid, per strain."""
        cells = sim.cells
        return (np.bincount(cells.strain, minlength=self.n_strains),
                np.bincount(cells.strain[cells.plasmid], minlength=self.n_strains))

    def _recipients(self, sim: Simulator) -> np.ndarray:
        """Plasmid-free living cells per strain."""
        cells = sim.cells
        return np.bincount(cells.strain[cells.role == RECIPIENT], minlength=self.n_strains)

    def _shared(self, sim: Simulator) -> tuple[np.ndarray, np.ndarray]:
        """The shared grid (by role) and the 8 shared scalars."""
        scalars = scalar_vector(sim, progress=self.engine.progress, mixes_left=0, mix_budget=0,
                                flow=sim.flow_strength, max_flow=MAX_FLOW,
                                cell_capacity=self.engine.capacity)
        return role_grid(sim, self.grid_shape), scalars

    def _strain_grids(self, sim: Simulator) -> np.ndarray:
        """Occupancy of each strain's cells, ``(n_strains, H, W)`` float32 in [0, 1]."""
        return occupancy_grid(sim.world.positions(), sim.world.angles(), rod_lengths(sim),
                              sim.cells.strain, cell_width=sim.params.width,
                              domain=(sim.scene.width, sim.scene.height), shape=self.grid_shape,
                              channels=self.n_strains, rounding=sim.params.end_rounding)

    def _observations(self, agents: list[str]) -> dict[str, Any]:
        sim = self.engine.sim
        grid, shared = self._shared(sim)
        own = self._strain_grids(sim)
        n_cells, carriers = self._strain_counts(sim)
        out = {}
        for agent in agents:
            k = self._index[agent]
            mine = np.array([
                n_cells[k] / self.engine.capacity,
                carriers[k] / n_cells[k] if n_cells[k] else 0.0,
                float(self.donor_strain[k]),
                self._effort[k] / self.max_effort,
                self._growth[k],
                k / max(1, self.n_strains - 1),
            ], dtype=np.float64)
            scalars = np.concatenate([shared, np.clip(mine, 0.0, 1.0).astype(np.float32)])
            out[agent] = self.observation_layout.join(np.concatenate([grid, own[k:k + 1]]),
                                                      scalars)
        return out

    def _infos(self, agents: list[str], transfers: np.ndarray, conversions: np.ndarray,
               at_risk: np.ndarray, lost: np.ndarray, charge: float
               ) -> dict[str, dict[str, Any]]:
        sim = self.engine.sim
        n_cells, carriers = self._strain_counts(sim)
        common = {"Y": float(sim.Y), "minutes": float(sim.minutes),
                  "decision": self.engine.decision, "sim_seed": self.engine.sim_seed,
                  "burden_charge": float(charge)}
        out = {}
        for agent in agents:
            k = self._index[agent]
            out[agent] = {
                "strain": self.scene.strains[k], "donor_strain": bool(self.donor_strain[k]),
                "cells": int(n_cells[k]), "plasmid_cells": int(carriers[k]),
                "effort": float(self._effort[k]), "growth_modulation": float(self._growth[k]),
                "growth_chance": float(self._chance[k]), "transfers": int(transfers[k]),
                "conversions": int(conversions[k]), "at_risk": int(at_risk[k]),
                "growth_lost": float(lost[k]), **common}
        return out
