"""``strains_v0``: one PettingZoo agent per strain, each setting its cells' conjugation
effort and growth, at a growth cost (the plasmid burden).

## Description
A scene's colony (default ``traps``: two side traps on a main channel with
flow, each holding a donor strain and two recipient strains, so 6 strains;
``plain`` has 2, ``mixing`` 2) is simulated by
:class:`conjugation_env.sim.Simulator` (the DiSCUS model, see MODEL.md).  It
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
  :func:`~conjugation_env.envs.observation.occupancy_grid` (area fraction of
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
part alone (flat: 3*H*W grid then the 8 shared scalars).

## Rewards (``reward_mode``)
* ``"cooperative"`` (default): every agent gets ``Y(now) - Y(previous decision)``,
  Y = T/(R+T) of the whole colony; an agent alive to the end has the return
  ``Y(end) - Y(start)``.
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

  ``info[agent]`` has ``transfers``, ``conversions`` and ``at_risk`` for both modes.

## Episode end and dead strains
Truncation (``truncated=True`` for every agent left) after ``n_decisions =
ceil((end - start) / decision_minutes)`` decisions.  A strain whose cells are
all gone (washed out; a recipient strain converted to transconjugants is
still alive) is *terminated*: its agent gets one last observation, reward and
``terminated=True`` in that step, and is removed from :attr:`agents` (PettingZoo's
agent death; it never comes back).  Every possible agent is in :attr:`agents`
at reset, even a strain already extinct at the end of pre-growth: it is then
terminated at the first step.  When every cell is gone all agents terminate.

SuperSuit's vector envs need a fixed agent set: wrap with ``black_death``
(dead agents then get zero observations and rewards until the episode ends),
which takes Box observations (``flat_obs=True``).  Use :func:`black_death`
here: SuperSuit 3.11's ``black_death_v3`` ANDs terminated with truncated, so a
time-limit end never reaches the vector env (the episode never resets); the
helper adds the missing end (fixed upstream in SuperSuit PR #265).

## Parameter sharing (SuperSuit + Stable-Baselines3)
::

    import supersuit as ss
    from stable_baselines3 import PPO
    from conjugation_env import strains_v0

    env = strains_v0.parallel_env(flat_obs=True, reward_mode="competitive")
    env = strains_v0.black_death(env)                 # or ss.black_death_v3 once fixed
    vec = ss.pettingzoo_env_to_vec_env_v1(env)        # one env slot per agent
    vec = ss.concat_vec_envs_v1(vec, 4, num_cpus=0, base_class="stable_baselines3")
    model = PPO("MlpPolicy", vec).learn(100_000)      # one policy for every strain

Do not pass ``seed=`` to PPO: it calls the vector env's ``seed()``, which
SuperSuit's lacks; seed with ``stable_baselines3.common.utils.set_random_seed``
and one ``env.reset(seed=...)`` before wrapping (later resets continue that
generator).

## Starting state, seeding and the reset cache
As :class:`~conjugation_env.envs.conjugation.ConjugationEnv`, which this env
holds as its core (``action_mode="mix"``, no mix budget) and never steps:
``reset(seed=s)`` draws the simulator seed from the core's generator (from
``range(initial_states)`` if set), and the episode starts from the core's
cached pre-grown snapshot of that seed, so equal seeds give equal
trajectories.  ``reset`` accepts ``options`` (PettingZoo's API) and ignores them.

## Info (per agent)
``strain`` (name), ``donor_strain``, ``cells``, ``plasmid_cells``, ``effort``,
``growth_modulation``, ``growth_chance``, ``transfers``, ``conversions``,
``at_risk`` (this step; 0 at reset), ``Y``, ``minutes`` (simulated),
``decision``, ``sim_seed``; at reset ``cache_hit``.

## Rendering
``"rgb_array"``: ``(H, W, 3)`` uint8 frames and ``"human"``: a matplotlib
window, both the core's (:func:`conjugation_env.sim.render.render_rgb`, with
time and counts, and flow arrows in flow scenes); ``metadata["render_fps"]`` 4.
"""

from __future__ import annotations

from collections.abc import Mapping
from os import PathLike
from types import SimpleNamespace
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from ..sim.cells import DIVIDED, RECIPIENT, WASHED_OUT
from ..sim.scene import Scene
from .conjugation import CACHE_SIZE, GRID_SHAPE, RENDER_FPS, RENDER_WIDTH, ConjugationEnv, _real
from .observation import CHANNELS, SCALAR_NAMES, occupancy_grid, scalar_vector

__all__ = ["StrainsParallelEnv", "REWARD_MODES", "AGENT_SCALAR_NAMES", "GRID_CHANNELS",
           "parallel_env", "raw_env", "env", "black_death"]

#: Accepted ``reward_mode`` values.
REWARD_MODES = ("cooperative", "competitive")
#: Defaults.
SCENE = "traps"
DECISION_MINUTES = 20.0
START_MINUTES = 100.0
MAX_EFFORT = 2.0
BURDEN = 0.5
#: The agent's own scalars (observation scalars 8-13).
AGENT_SCALAR_NAMES = ("own_cells", "own_plasmid", "donor_strain", "effort", "growth",
                      "strain_index")
#: Grid channels of an agent's observation.
GRID_CHANNELS = (*CHANNELS, "own_strain")


class _ActionCheck:
    """One agent's action validation: :meth:`ConjugationEnv._box` (shape, type, NaN,
    bounds), with errors that name the agent and its space."""

    _box = ConjugationEnv._box

    def __init__(self, agent: str, space: spaces.Box) -> None:
        self.agent = agent
        self.action_space = space

    def _bad_action(self, action: Any, why: str) -> ValueError:
        return ValueError(f"action={action!r} of agent {self.agent!r} is not in its action "
                          f"space {self.action_space}: {why}")


def _strain_view(sim: Any, rows: np.ndarray, channel: np.ndarray) -> SimpleNamespace:
    """The cells ``rows`` of ``sim`` as :func:`occupancy_grid` reads a simulator, with
    ``channel`` (0-2) standing in for their role: up to three strains per grid."""
    xy, ang = sim.world.positions()[rows], sim.world.angles()[rows]
    cells = SimpleNamespace(n=len(rows), role=channel, elongation=sim.cells.elongation[rows])
    world = SimpleNamespace(positions=lambda: xy, angles=lambda: ang)
    return SimpleNamespace(cells=cells, world=world, params=sim.params, scene=sim.scene)


class StrainsParallelEnv(ParallelEnv):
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
    grid_shape:
        Grid bins ``(rows, columns)`` or one integer, each in [4, 512].
    flat_obs:
        One flat ``Box`` per agent instead of the ``Dict``.
    parameters:
        Model parameter overrides (e.g. ``{"flow_strength": 150}``).
    cache_size, initial_states:
        The core's reset cache (see :class:`ConjugationEnv`).
    render_mode:
        ``None``, ``"rgb_array"`` or ``"human"``.
    render_width:
        Frame width in pixels (even, in [16, 2000]).
    """

    metadata = {"name": "strains_v0", "render_modes": ["rgb_array", "human"],
                "render_fps": RENDER_FPS, "is_parallelizable": True}

    def __init__(self, scene: str | PathLike | Scene = SCENE, *,
                 reward_mode: str = "cooperative",
                 decision_minutes: float = DECISION_MINUTES,
                 start_minutes: float = START_MINUTES, end_minutes: float | None = None,
                 max_effort: float = MAX_EFFORT, burden: float = BURDEN,
                 grid_shape: int | tuple[int, int] = GRID_SHAPE, flat_obs: bool = False,
                 parameters: Mapping[str, Any] | None = None, cache_size: int = CACHE_SIZE,
                 initial_states: int | None = None, render_mode: str | None = None,
                 render_width: int = RENDER_WIDTH) -> None:
        if reward_mode not in REWARD_MODES:
            raise ValueError(f"reward_mode={reward_mode!r}: expected one of "
                             f"{', '.join(repr(m) for m in REWARD_MODES)}")
        self.reward_mode = reward_mode
        self.max_effort = _real("max_effort", max_effort, lo=0.0, lo_open=True,
                                what="conjugation effort at action +1")
        self.burden = _real("burden", burden, lo=0.0, what="in [0, 1]")
        if self.burden > 1.0:
            raise ValueError(f"burden={burden!r}: expected a finite number in [0, 1]")
        # the core validates the rest, and owns seeding, the reset cache and rendering
        self._core = ConjugationEnv(
            scene, "mix", decision_minutes=decision_minutes, start_minutes=start_minutes,
            end_minutes=end_minutes, mix_budget=0, grid_shape=grid_shape, flat_obs=False,
            parameters=parameters, cache_size=cache_size, initial_states=initial_states,
            render_mode=render_mode, render_width=render_width)
        core = self._core
        self.scene, self.params = core.scene, core.params
        self.decision_minutes, self.start_minutes = core.decision_minutes, core.start_minutes
        self.end_minutes, self.n_decisions = core.end_minutes, core.n_decisions
        self.grid_shape, self.flat_obs = core.grid_shape, bool(flat_obs)
        self.render_mode = render_mode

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

        rows, cols = self.grid_shape
        n_scalars = len(SCALAR_NAMES) + len(AGENT_SCALAR_NAMES)
        self._action_spaces: dict[str, spaces.Box] = {}
        self._observation_spaces: dict[str, spaces.Space] = {}
        self._checks: dict[str, _ActionCheck] = {}
        for a in self.possible_agents:
            self._action_spaces[a] = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
            self._checks[a] = _ActionCheck(a, self._action_spaces[a])
            if self.flat_obs:
                self._observation_spaces[a] = spaces.Box(
                    0.0, 1.0, (len(GRID_CHANNELS) * rows * cols + n_scalars,), dtype=np.float32)
            else:
                self._observation_spaces[a] = spaces.Dict({
                    "grid": spaces.Box(0.0, 1.0, (len(GRID_CHANNELS), rows, cols),
                                       dtype=np.float32),
                    "scalars": spaces.Box(0.0, 1.0, (n_scalars,), dtype=np.float32)})
        self.state_space = spaces.Box(0.0, 1.0, (len(CHANNELS) * rows * cols
                                                 + len(SCALAR_NAMES),), dtype=np.float32)

        self._decision = 0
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
        _, core_info = self._core.reset(seed=seed)  # renders in "human" mode
        self.agents = self.possible_agents[:]
        self._decision = 0
        sim = self._core.sim
        self._last_y = sim.Y
        self._effort = sim.strain_conjugation.astype(np.float64).copy()
        self._growth = sim.strain_growth.astype(np.float64).copy()
        self._chance = self._growth.copy()
        observations = self._observations(self.agents)
        zero = np.zeros(self.n_strains, dtype=np.int64)
        infos = self._infos(self.agents, zero, zero, zero)
        for info in infos.values():
            info["cache_hit"] = bool(core_info["cache_hit"])
        return observations, infos

    def step(self, actions: Mapping[str, Any]):
        """Apply every live agent's action, simulate ``decision_minutes``, observe.

        Returns ``(observations, rewards, terminations, truncations, infos)``,
        dicts keyed by the agents alive at the start of the step.
        """
        sim = self._core.sim
        if sim is None:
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
        parsed = {a: self._checks[a]._box(actions[a]) for a in self.agents}  # all, first

        # --- the decision: effort, growth, burden ---
        cells = sim.cells
        n_cells = np.bincount(cells.strain, minlength=self.n_strains)
        carriers = np.bincount(cells.strain[cells.plasmid], minlength=self.n_strains)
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

        # --- simulate ---
        it0 = sim.iteration
        recipients0 = self._recipients(sim)
        given0 = sim.conjugations_by_strain.copy()
        sim.run(self._core._targets[self._decision] - sim.iteration)
        self._decision += 1

        # --- accounting ---
        transfers = sim.conjugations_by_strain - given0
        ledger = sim.ledger
        window = ledger.column("fate_iteration") >= it0
        fate = ledger.column("fate")[window]
        was_recipient = ledger.column("fate_role")[window] == RECIPIENT
        strain = ledger.column("strain")[window].astype(np.int64)
        born = np.bincount(strain[(fate == DIVIDED) & was_recipient], minlength=self.n_strains)
        gone = np.bincount(strain[(fate == WASHED_OUT) & was_recipient],
                           minlength=self.n_strains)
        at_risk = recipients0 + born
        conversions = at_risk - gone - self._recipients(sim)
        y = sim.Y
        delta_y = y - self._last_y
        self._last_y = y

        live = self.agents
        alive = np.bincount(sim.cells.strain, minlength=self.n_strains) > 0
        last = self._decision >= self.n_decisions
        rewards, terminations, truncations = {}, {}, {}
        for agent in live:
            k = self._index[agent]
            if self.reward_mode == "cooperative":
                r = delta_y
            elif self.donor_strain[k]:
                r = transfers[k] / max(1, int(at_risk.sum()))
            else:
                r = -conversions[k] / max(1, int(at_risk[k]))
            rewards[agent] = float(r)
            terminations[agent] = not bool(alive[k])
            truncations[agent] = last and not terminations[agent]
        observations = self._observations(live)
        infos = self._infos(live, transfers, conversions, at_risk)
        self.agents = [a for a in live if not (terminations[a] or truncations[a])]
        if self.render_mode == "human":
            self._core.render()
        return observations, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        """The current frame (``rgb_array``), or show it in a window (``human``)."""
        return self._core.render()

    def close(self) -> None:
        """Close the ``human`` window, if any (safe to call twice)."""
        self._core.close()

    def state(self) -> np.ndarray:
        """The shared part of the observations, flat: the 3-channel grid then the 8
        shared scalars (:attr:`state_space`)."""
        sim = self._core.sim
        if sim is None:
            raise RuntimeError("state() before reset(): call reset() first")
        grid, scalars = self._shared(sim)
        return np.concatenate([grid.ravel(), scalars])

    # ======================================================================
    # Read-outs
    # ======================================================================
    @property
    def sim(self):
        """The live simulator of the current episode (None before the first reset)."""
        return self._core.sim

    @property
    def core(self) -> ConjugationEnv:
        """The core env (reset cache statistics: ``core.cache_info()``)."""
        return self._core

    @property
    def decision(self) -> int:
        """Decisions taken in this episode."""
        return self._decision

    # ======================================================================
    # Internals
    # ======================================================================
    def _recipients(self, sim) -> np.ndarray:
        """Plasmid-free living cells per strain."""
        cells = sim.cells
        return np.bincount(cells.strain[cells.role == RECIPIENT], minlength=self.n_strains)

    def _shared(self, sim) -> tuple[np.ndarray, np.ndarray]:
        core = self._core
        grid = occupancy_grid(sim, self.grid_shape)
        progress = (sim.iteration - core._start_iteration) / core._episode_iterations
        scalars = scalar_vector(sim, progress=progress, mixes_left=0, mix_budget=0,
                                flow=sim.flow_strength, max_flow=core.max_flow,
                                cell_capacity=core._capacity)
        return grid, scalars

    def _strain_grids(self, sim) -> np.ndarray:
        """Occupancy of each strain's cells, ``(n_strains, H, W)`` float32 in [0, 1]."""
        rows, cols = self.grid_shape
        out = np.zeros((self.n_strains, rows, cols), dtype=np.float32)
        strain = sim.cells.strain.astype(np.int64)
        for first in range(0, self.n_strains, len(CHANNELS)):
            picked = np.flatnonzero((strain >= first) & (strain < first + len(CHANNELS)))
            if len(picked) == 0:
                continue
            view = _strain_view(sim, picked, (strain[picked] - first).astype(np.int8))
            grids = occupancy_grid(view, self.grid_shape)
            count = min(len(CHANNELS), self.n_strains - first)
            out[first:first + count] = grids[:count]
        return out

    def _observations(self, agents: list[str]) -> dict[str, Any]:
        sim = self._core.sim
        grid, shared = self._shared(sim)
        own = self._strain_grids(sim)
        cells = sim.cells
        n_cells = np.bincount(cells.strain, minlength=self.n_strains)
        carriers = np.bincount(cells.strain[cells.plasmid], minlength=self.n_strains)
        out = {}
        for agent in agents:
            k = self._index[agent]
            mine = np.array([
                n_cells[k] / self._core._capacity,
                carriers[k] / n_cells[k] if n_cells[k] else 0.0,
                float(self.donor_strain[k]),
                self._effort[k] / self.max_effort,
                self._growth[k],
                k / max(1, self.n_strains - 1),
            ], dtype=np.float64)
            scalars = np.concatenate([shared, np.clip(mine, 0.0, 1.0).astype(np.float32)])
            channels = np.concatenate([grid, own[k:k + 1]])
            if self.flat_obs:
                out[agent] = np.concatenate([channels.ravel(), scalars])
            else:
                out[agent] = {"grid": channels, "scalars": scalars}
        return out

    def _infos(self, agents: list[str], transfers: np.ndarray, conversions: np.ndarray,
               at_risk: np.ndarray) -> dict[str, dict[str, Any]]:
        sim = self._core.sim
        cells = sim.cells
        n_cells = np.bincount(cells.strain, minlength=self.n_strains)
        carriers = np.bincount(cells.strain[cells.plasmid], minlength=self.n_strains)
        common = {"Y": float(sim.Y), "minutes": float(sim.minutes),
                  "decision": self._decision, "sim_seed": self._core._sim_seed}
        out = {}
        for agent in agents:
            k = self._index[agent]
            out[agent] = {
                "strain": self.scene.strains[k], "donor_strain": bool(self.donor_strain[k]),
                "cells": int(n_cells[k]), "plasmid_cells": int(carriers[k]),
                "effort": float(self._effort[k]), "growth_modulation": float(self._growth[k]),
                "growth_chance": float(self._chance[k]), "transfers": int(transfers[k]),
                "conversions": int(conversions[k]), "at_risk": int(at_risk[k]), **common}
        return out


# ==========================================================================
# Constructors (PettingZoo's module convention)
# ==========================================================================
def parallel_env(**kwargs: Any) -> StrainsParallelEnv:
    """The parallel env (keyword arguments of :class:`StrainsParallelEnv`)."""
    return StrainsParallelEnv(**kwargs)


def raw_env(**kwargs: Any) -> parallel_to_aec_wrapper:
    """The AEC version of :func:`parallel_env`, unwrapped (agents act in turn)."""
    return parallel_to_aec_wrapper(parallel_env(**kwargs))


def env(**kwargs: Any) -> OrderEnforcingWrapper:
    """The AEC version of :func:`parallel_env`, with PettingZoo's order enforcing."""
    return OrderEnforcingWrapper(raw_env(**kwargs))


try:  # SuperSuit is optional: only the black_death helper needs it
    from supersuit.multiagent_wrappers import black_death as _supersuit_black_death
except ImportError:  # pragma: no cover - exercised only without supersuit
    _supersuit_black_death = None


if _supersuit_black_death is not None:
    class _BlackDeath(_supersuit_black_death.black_death_par):
        """SuperSuit's black_death parallel wrapper, with the episode end it misses.

        SuperSuit <= 3.11 ends the wrapped episode only when every agent is
        terminated *and* truncated; a time-limit end (truncated only) or agents
        that all died in different steps never reach the vector env.  Here the
        episode ends when the wrapped env has no agent left.
        """

        def step(self, actions):
            obs, rewards, terminations, truncations, infos = super().step(actions)
            if self.agents and not self.env.agents:
                done = dict.fromkeys(self.agents, True)
                self.agents.clear()
                return obs, rewards, done, dict(done), infos
            return obs, rewards, terminations, truncations, infos


def black_death(par_env: ParallelEnv) -> ParallelEnv:
    """``supersuit.black_death_v3(par_env)`` with the episode end fixed (see
    :class:`_BlackDeath`): dead agents get zero observations and rewards until
    every agent is done.  Needs SuperSuit and Box observations (``flat_obs=True``).
    """
    if _supersuit_black_death is None:
        raise ImportError("black_death needs SuperSuit: pip install supersuit")
    return _BlackDeath(par_env)
