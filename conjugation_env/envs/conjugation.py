"""``conjugation_env/Conjugation-v0``: any scene, with mixing and/or flow as the actions.

## Description
A population of rod-shaped bacteria (donors, recipients, transconjugants) in a
shipped scene or a scene file, simulated by :class:`conjugation_env.sim.Simulator`
(the DiSCUS model, see ``docs/model.md``).  The colony is first grown, with no agent,
to ``start_minutes``; then the agent decides every ``decision_minutes``
simulated minutes until ``end_minutes``.  The goal is to spread the plasmid:
the reward is the rise in the conjugation frequency Y = T/(R+T).

## Action space (``action_mode``)
| mode         | space                          | meaning                                          |
|--------------|--------------------------------|--------------------------------------------------|
| ``"mix"``    | ``Discrete(2)``                | 0: wait; 1: mix now (``Simulator.mix``)          |
| ``"flow"``   | ``Box(-1, 1, (1,), float32)``  | a: main-channel flow u = (a + 1) / 2 * max_flow  |
| ``"flow+mix"`` | ``Box(-1, 1, (2,), float32)`` | [a, m]: flow as above; mix now if m > 0         |

Flow modes need a scene with the ``flow`` effect.  The flow u (lattice units
per minute, mean inlet speed) is held for the whole decision interval.  A mix
happens at the decision instant, before the interval is simulated.

**Mix budget.**  At most ``mix_budget`` mixes per episode (default 1, as in
the paper).  A mix asked for once the budget is spent does nothing: no mix,
no cost; ``info["mix_refused"]`` is then True.  Mixes scheduled by the scene
itself (``mix_at``) still happen and do not count against the budget.

A bad action (outside the space, wrong shape or type, NaN) raises
``ValueError`` naming the action and the space; nothing is clipped.

## Observation space
Float32 in [0, 1] unless ``image_obs`` (see :mod:`conjugation_env.envs.observation`):

* default: ``Dict({"grid": Box(0, 1, (3, H, W)), "scalars": Box(0, 1, (8,))})``
  for SB3's ``MultiInputPolicy``: ``grid`` the area fraction covered by donors,
  recipients and transconjugants per bin of an ``H x W`` grid over the domain
  (row 0 = top of the domain), ``scalars`` = [progress, donors, recipients,
  transconjugants (each / capacity), Y, mixes left / budget, flow / max_flow,
  washed-out fraction].  The default ``grid_shape`` 36 x 36 is the smallest
  that SB3's NatureCNN takes (use ``policy_kwargs={"normalize_images": False}``
  to put a CNN on the float grid; otherwise SB3 flattens it into an MLP).
* ``flat_obs=True``: one ``Box(0, 1, (3*H*W + 8,))``, the grid raveled (C-order)
  then the scalars, for ``MlpPolicy``.
* ``image_obs=True``: the Dict form with ``grid`` as an image,
  ``Box(0, 255, (3, H, W), uint8)`` = ``rint(255 * area fraction)``, channel-first
  as SB3 takes images: ``MultiInputPolicy`` puts its NatureCNN on it (no
  ``normalize_images=False`` needed) and SB3's ``check_env`` passes without a
  warning.  Off by default: the committed policies were trained on the float grid.

``env.observation_layout`` (an
:class:`~conjugation_env.envs.observation.ObservationLayout`) names the parts of
either form: ``env.observation_layout.split(obs)["washed_out"]``.

## Rewards
Per decision: ``Y(now) - Y(previous decision)`` minus ``mix_cost`` for a mix
performed, minus the flow-energy cost ``flow_cost * (u / max_flow)**2 *
(interval / episode length)`` (lengths in iterations, so ``flow_cost`` is
exactly the price, in units of Y, of running at ``max_flow`` for a whole
episode).  Without costs the return is
Y(end) - Y(start).

## Starting state and the reset cache
The episode engine (:class:`~conjugation_env.envs.engine.EpisodeEngine`, shared
with ``strains_v0``) owns the time grid, pre-growth and this cache.
``reset(seed=s)`` seeds the env's generator, which draws the simulator seed
(from ``range(initial_states)`` if that is set, else from [0, 2**31 - 1));
``Simulator(scene, params, seed)`` is then run to ``start_minutes`` (flow, if
any, at the scene's ``flow_strength`` parameter; override it with
``parameters={"flow_strength": ...}``).  The pre-grown state is kept as an
in-memory state (:meth:`~conjugation_env.sim.Simulator.to_state`) in a
per-env LRU cache of ``cache_size`` entries (default 32) keyed by the
simulator seed; every episode, hit or miss, starts from
:meth:`~conjugation_env.sim.Simulator.from_state` of that state, so a
seed always gives the same trajectory, and a second reset with the same seed
costs only the restore (a few ms).  ``cache_hits`` / ``cache_misses`` count them.

## Episode end
Termination after ``n_decisions = ceil((end - start) / decision_minutes)``
decisions, or earlier when no cell is left (all washed out).  The end is the
task's own (Y is read at ``end_minutes``, and the time is observed as
``progress``), not a cut-off of a longer task, so it is ``terminated``: a
learner must not bootstrap a value beyond it (Stable-Baselines3 adds the value
of the last observation to the reward of a *truncated* episode; with the end
marked truncated, PPO's value of the unmixed final state, +0.38 against -0.36
for a mixed one, taught it never to mix).  ``gymnasium.make`` also wraps the
env in ``TimeLimit`` with ``max_episode_steps`` the default configuration's
count, which marks the same last step ``truncated`` as well (terminated takes
precedence).  If kwargs change the count, pass the new ``n_decisions`` as
``max_episode_steps`` too, or use :func:`conjugation_env.envs.make`, which does (a
shorter ``TimeLimit`` cuts the episode early, truncated only; a longer one never
fires).

## Info
``Y``; ``counts`` (living cells by role and total); ``washed_out`` (cells
washed out since time 0, by role and total); ``washed_out_step``; ``mixes_used``,
``mixes_left``, ``mixed``, ``mix_refused``; ``minutes`` (simulated), ``iteration``,
``decision``, ``step_minutes``; ``flow_strength`` (lattice units/min);
``reward_terms`` (``delta_Y``, ``mix_cost``, ``flow_cost``); ``sim_seed``;
at reset ``cache_hit``.  Wall-clock time is not deterministic, so it is in
info only with ``timing_info=True`` (``sim_seconds``: simulator seconds of the
step, mix included; ``stage_seconds``: by stage); it is always in
:attr:`ConjugationEnv.last_step_seconds`.

## Rendering
(:mod:`conjugation_env.envs.rendering`, shared with ``strains_v0``)
``"rgb_array"``: ``(H, W, 3)`` uint8 frames from
:func:`conjugation_env.sim.render.render_rgb` (``render_width`` pixels wide,
even sizes, time and counts written in the corner, flow arrows in flow
scenes).  ``"human"``: the same frame in a matplotlib window, refreshed at
every reset and step (no window with a non-interactive backend such as Agg).
One frame per decision; ``metadata["render_fps"]`` = 4.

## Pickling and vector envs
An env pickles (mid-episode too: the simulator travels as an in-memory
snapshot, which, by the snapshot's design, rebuilds the live simulator's
physics space, so original and copy then continue bit for bit alike); it runs
under ``gymnasium.vector.AsyncVectorEnv`` and SB3's ``SubprocVecEnv``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from os import PathLike
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..checks import boolean, integer, number
from ..sim.scene import Scene
from ..sim.simulator import Simulator
from .engine import CACHE_SIZE, EngineSettings, EpisodeEngine, decision_count
from .episodes import CONJUGATION
from .observation import (
    GRID_SHAPE,
    MAX_FLOW,
    ObservationLayout,
    check_grid_shape,
    role_grid,
    scalar_vector,
    washed_out_by_role,
)
from .rendering import RENDER_FPS, RENDER_MODES, RENDER_WIDTH, Renderer
from .spaces import box_action, discrete_action, observation_space

__all__ = ["ConjugationEnv", "ACTION_MODES", "decision_count"]

# --- constants ----------------------------------------------------------------
#: Accepted ``action_mode`` values.
ACTION_MODES = ("mix", "flow", "flow+mix")
#: Defaults of the general env (the mixing experiment).
SCENE = "mixing"
DECISION_MINUTES = CONJUGATION.decision_minutes
START_MINUTES = CONJUGATION.start_minutes
MIX_BUDGET = 1
#: Second action component above which a "flow+mix" action mixes.
MIX_THRESHOLD = 0.0
#: The other defaults come with their owners: MAX_FLOW (150 lattice units per minute,
#: traps:strong) and GRID_SHAPE (36 x 36) from .observation, CACHE_SIZE (32) from
#: .engine, RENDER_FPS (4) and RENDER_WIDTH (480) from .rendering.


def _action_space(action_mode: str) -> spaces.Space:
    """``Discrete(2)`` for "mix", else ``Box(-1, 1)`` of 1 ("flow") or 2 ("flow+mix")."""
    if action_mode == "mix":
        return spaces.Discrete(2)
    return spaces.Box(-1.0, 1.0, (1 if action_mode == "flow" else 2,), dtype=np.float32)


class ConjugationEnv(EngineSettings, gym.Env):
    """A conjugating colony in a scene; the agent mixes it and/or sets its flow.

    See the module docstring for the spaces, reward, reset cache and info.

    Parameters
    ----------
    scene:
        A shipped scene name (``"mixing"``, ``"traps:strong"``), a scene file
        path, or a :class:`~conjugation_env.sim.scene.Scene`.
    action_mode:
        ``"mix"``, ``"flow"`` or ``"flow+mix"`` (flow modes need a flow scene).
    decision_minutes:
        Simulated minutes between decisions (> 0, at least one iteration).
    start_minutes:
        Simulated minutes the colony grows before the first decision (>= 0).
    end_minutes:
        Simulated minute at which the episode ends (> start); default: the
        scene's ``minutes``.
    mix_budget:
        Mixes allowed per episode (integer >= 0).
    mix_cost:
        Reward subtracted per mix performed (units of Y, >= 0).
    max_flow:
        Flow at action +1 (lattice units per minute, > 0); also the scale of the
        ``flow`` scalar.
    flow_cost:
        Price (units of Y, >= 0) of running at ``max_flow`` for a whole episode;
        the cost grows with the square of the flow.
    grid_shape:
        Grid bins ``(rows, columns)`` or one integer for a square grid, each in
        [4, 512].
    flat_obs:
        One flat ``Box`` instead of the ``Dict`` observation.
    image_obs:
        The ``Dict`` observation's grid as a uint8 image in [0, 255] (not with
        ``flat_obs``).
    grid_obs:
        Observe the role grid (default); False: the scalars alone (time, counts,
        Y, mixes left, flow, washed out), ``Dict(scalars=Box(8,))`` or, with
        ``flat_obs``, ``Box(8,)`` (not with ``image_obs``).
    parameters:
        Model parameter overrides (see ``conjugation-env params``).
    cache_size:
        Pre-grown snapshots kept (integer >= 0; 0: no cache).
    initial_states:
        If set (integer >= 1), simulator seeds are drawn from
        ``range(initial_states)``: episodes start from that many distinct
        pre-grown colonies (all cache hits once seen, if <= ``cache_size``).
    timing_info:
        Add wall-clock timings to info (not deterministic).
    render_mode:
        ``None``, ``"rgb_array"`` or ``"human"``.
    render_width:
        Frame width in pixels (even, in [16, 2000]); height follows the domain.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": RENDER_FPS}

    def __init__(self, scene: str | PathLike | Scene = SCENE, action_mode: str = "mix", *,
                 decision_minutes: float = DECISION_MINUTES,
                 start_minutes: float = START_MINUTES, end_minutes: float | None = None,
                 mix_budget: int = MIX_BUDGET, mix_cost: float = 0.0,
                 max_flow: float = MAX_FLOW, flow_cost: float = 0.0,
                 grid_shape: int | tuple[int, int] = GRID_SHAPE, flat_obs: bool = False,
                 image_obs: bool = False, grid_obs: bool = True,
                 parameters: Mapping[str, Any] | None = None, cache_size: int = CACHE_SIZE,
                 initial_states: int | None = None, timing_info: bool = False,
                 render_mode: str | None = None, render_width: int = RENDER_WIDTH) -> None:
        # --- configuration, validated (errors name the kwarg and its range) ---
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode={action_mode!r}: expected one of "
                             f"{', '.join(repr(m) for m in ACTION_MODES)}")
        self.action_mode = action_mode
        #: The episode engine: time grid, pre-growth, reset cache, live simulator.
        self.engine = EpisodeEngine(
            scene, parameters, decision_minutes=decision_minutes, start_minutes=start_minutes,
            end_minutes=end_minutes, cache_size=cache_size, initial_states=initial_states)
        self.controls_flow = action_mode in ("flow", "flow+mix")
        self.controls_mix = action_mode in ("mix", "flow+mix")
        if self.controls_flow and "flow" not in self.scene.effects:
            raise ValueError(f"action_mode={action_mode!r} needs a scene with the 'flow' effect; "
                             f"scene {self.scene.name!r} has {sorted(self.scene.effects)} "
                             "(use action_mode='mix', or a flow scene such as 'traps')")
        budget = integer("mix_budget", mix_budget, lo=0)
        self.mix_budget = budget if self.controls_mix else 0  # no mixing in "flow" mode
        self.mix_cost = number("mix_cost", mix_cost, lo=0.0, unit="units of Y per mix")
        self.max_flow = number("max_flow", max_flow, lo=0.0, lo_open=True,
                               unit="lattice units per minute")
        self.flow_cost = number("flow_cost", flow_cost, lo=0.0,
                                unit="units of Y per episode at max_flow")
        self.grid_shape = check_grid_shape(grid_shape)
        self.flat_obs = bool(flat_obs)
        self.image_obs = boolean("image_obs", image_obs)
        self.grid_obs = boolean("grid_obs", grid_obs)
        self.timing_info = bool(timing_info)
        self._renderer = Renderer(render_mode, render_width, RENDER_FPS)
        self.render_mode, self.render_width = render_mode, self._renderer.render_width

        # --- spaces ---
        #: The named parts of an observation (:meth:`ObservationLayout.split`).
        self.observation_layout = ObservationLayout(self.grid_shape, flat=self.flat_obs,
                                                    image=self.image_obs, grid=self.grid_obs)
        self.action_space = _action_space(action_mode)
        self.observation_space = observation_space(self.observation_layout)

        # --- state ---
        #: Wall-clock seconds the simulator took in the last step (mix included).
        self.last_step_seconds = 0.0
        self._mixes_left = 0
        self._last_y = 0.0

    # ======================================================================
    # Gymnasium API
    # ======================================================================
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[Any, dict[str, Any]]:
        """Start an episode from the pre-grown colony of a drawn simulator seed.

        ``options`` is accepted for the API and must be empty (or None).
        """
        super().reset(seed=seed)
        if options:
            raise ValueError(f"options={options!r}: this env takes no reset options")
        hit = self.engine.reset(self.np_random)
        self._mixes_left = self.mix_budget
        self._last_y = self.engine.sim.Y
        self.last_step_seconds = 0.0
        info = self._info()
        info["cache_hit"] = hit
        self._renderer.refresh(self.engine.sim)
        return self._observation(), info

    def resume(self, sim: Simulator, decision: int, mixes_left: int | None = None
               ) -> tuple[Any, dict[str, Any]]:
        """Go on from simulator ``sim`` at decision ``decision`` instead of a reset:
        the steps after it run the rest of the episode from that colony, and the
        rewards count from ``sim``'s Y.  ``sim`` must be a colony of this env's scene
        and parameters at that decision's iteration, e.g. a copy
        (``Simulator.from_state(*episode_sim.to_state())``) of an earlier episode's
        simulator there, to run several continuations of one colony.  ``mixes_left``
        (0 to ``mix_budget``; default the whole budget) is what the rest may use.
        Returns the observation and info, as :meth:`reset` does."""
        left = self.mix_budget if mixes_left is None else integer(
            "mixes_left", mixes_left, lo=0, hi=self.mix_budget)
        self.engine.resume(sim, decision)
        self._mixes_left = left
        self._last_y = sim.Y
        self.last_step_seconds = 0.0
        self._renderer.refresh(sim)
        return self._observation(), self._info()

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply ``action`` at this decision, simulate ``decision_minutes``, observe."""
        sim = self.engine.sim
        if sim is None:
            raise RuntimeError("step() before reset(): call reset() first")
        if self.engine.over:
            raise RuntimeError(f"the episode is over ({self.n_decisions} decisions, "
                               f"{self.end_minutes:g} min): call reset()")
        want_mix, flow = self._parse_action(action)
        washed_before = washed_out_by_role(sim)["total"]
        stages_before = dict(sim.timings)
        minutes_before, iteration_before = sim.minutes, sim.iteration
        t0 = time.perf_counter()
        mixed = refused = False
        if want_mix:
            if self._mixes_left > 0:
                sim.mix()
                self._mixes_left -= 1
                mixed = True
            else:
                refused = True
        if flow is not None:
            sim.set_flow_strength(flow)
        self.engine.advance()
        self.last_step_seconds = time.perf_counter() - t0

        reward, terms = self._reward(mixed, sim.iteration - iteration_before)
        terminated = sim.cells.n == 0 or self.engine.over  # the task's end (see the docs)
        truncated = False
        info = self._info()
        washed = info["washed_out"]["total"]
        info.update(mixed=mixed, mix_refused=refused, washed_out_step=washed - washed_before,
                    step_minutes=float(sim.minutes - minutes_before), reward_terms=terms)
        if mixed and sim.last_mix is not None:
            info["mix_report"] = {k: float(v) for k, v in sim.last_mix.items()}
        if self.timing_info:
            info["sim_seconds"] = self.last_step_seconds
            info["stage_seconds"] = {s: sim.timings[s] - stages_before.get(s, 0.0)
                                     for s in sim.active_stages}
        self._renderer.refresh(sim)
        return self._observation(), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The current frame (``rgb_array``), or show it in a window (``human``)."""
        return self._renderer.render(self.engine.sim)

    def close(self) -> None:
        """Close the ``human`` window, if any (safe to call twice)."""
        self._renderer.close()

    # ======================================================================
    # Read-outs
    # ======================================================================
    @property
    def sim(self) -> Simulator | None:
        """The live simulator of the current episode (None before the first reset)."""
        return self.engine.sim

    @property
    def mixes_left(self) -> int:
        """Mixes left in this episode's budget."""
        return self._mixes_left

    @property
    def cache_hits(self) -> int:
        """Resets served from the reset cache."""
        return self.engine.cache_hits

    @property
    def cache_misses(self) -> int:
        """Resets that had to pre-grow a colony."""
        return self.engine.cache_misses

    def cache_info(self) -> dict[str, int]:
        """Reset cache statistics: hits, misses, entries, capacity."""
        return self.engine.cache_info()

    # ======================================================================
    # Internals
    # ======================================================================
    def _parse_action(self, action: Any) -> tuple[bool, float | None]:
        """``(mix now?, flow or None)`` from an action, or ValueError naming both."""
        note = f"action_mode={self.action_mode!r}"
        if self.action_mode == "mix":
            return discrete_action(action, self.action_space, note=note,
                                   meaning="0 (wait) or 1 (mix)") == 1, None
        a = box_action(action, self.action_space, note=note)
        flow = float((a[0] + 1.0) * 0.5 * self.max_flow)
        mix = self.action_mode == "flow+mix" and bool(a[1] > MIX_THRESHOLD)
        return mix, flow

    def _reward(self, mixed: bool, iterations: int) -> tuple[float, dict[str, float]]:
        """The step's reward and its terms, after ``iterations`` simulated iterations."""
        sim = self.engine.sim
        y = sim.Y
        delta_y = y - self._last_y
        self._last_y = y
        mix_penalty = self.mix_cost if mixed else 0.0
        flow_penalty = 0.0
        if self.controls_flow and self.flow_cost:
            share = iterations / self.engine.grid.episode_iterations
            flow_penalty = self.flow_cost * (sim.flow_strength / self.max_flow) ** 2 * share
        terms = {"delta_Y": float(delta_y), "mix_cost": float(mix_penalty),
                 "flow_cost": float(flow_penalty)}
        return float(delta_y - mix_penalty - flow_penalty), terms

    def _observation(self) -> Any:
        sim = self.engine.sim
        scalars = scalar_vector(
            sim, progress=self.engine.progress,
            mixes_left=self._mixes_left, mix_budget=self.mix_budget,
            flow=sim.flow_strength, max_flow=self.max_flow, cell_capacity=self.engine.capacity)
        grid = role_grid(sim, self.grid_shape) if self.grid_obs else None
        return self.observation_layout.join(grid, scalars)

    def _info(self) -> dict[str, Any]:
        sim = self.engine.sim
        return {"Y": float(sim.Y), "counts": sim.counts(), "washed_out": washed_out_by_role(sim),
                "mixes_used": self.mix_budget - self._mixes_left, "mixes_left": self._mixes_left,
                "minutes": float(sim.minutes), "iteration": int(sim.iteration),
                "decision": self.engine.decision, "flow_strength": float(sim.flow_strength),
                "sim_seed": self.engine.sim_seed}
