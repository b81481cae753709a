"""``conjugation_env/Conjugation-v0``: any scene, with mixing and/or flow as the actions.

## Description
A population of rod-shaped bacteria (donors, recipients, transconjugants) in a
shipped scene or a scene file, simulated by :class:`conjugation_env.sim.Simulator`
(the DiSCUS model, see MODEL.md).  The colony is first grown, with no agent,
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
All float32 in [0, 1] (see :mod:`conjugation_env.envs.observation`):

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

## Rewards
Per decision: ``Y(now) - Y(previous decision)`` minus ``mix_cost`` for a mix
performed, minus the flow-energy cost ``flow_cost * (u / max_flow)**2 *
(interval / episode length)`` (lengths in iterations, so ``flow_cost`` is
exactly the price, in units of Y, of running at ``max_flow`` for a whole
episode).  Without costs the return is
Y(end) - Y(start).

## Starting state and the reset cache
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
Truncation after ``n_decisions = ceil((end - start) / decision_minutes)``
decisions: by ``TimeLimit`` (``gymnasium.make`` sets ``max_episode_steps`` to
the default configuration's count) and by the env itself.  If kwargs change
the count, pass the new ``n_decisions`` as ``max_episode_steps`` too, or use
:func:`conjugation_env.envs.make`, which does (a shorter ``TimeLimit`` cuts the
episode early; a longer one never fires).  Termination when no cell is left
(all washed out).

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

import math
import time
from collections import OrderedDict
from collections.abc import Mapping
from os import PathLike
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import logger, spaces

from ..sim.params import Parameters
from ..sim.scene import Scene, load_scene
from ..sim.simulator import Simulator
from .observation import (
    CHANNELS,
    SCALAR_NAMES,
    capacity,
    occupancy_grid,
    scalar_vector,
    washed_out_by_role,
)

__all__ = ["ConjugationEnv", "ACTION_MODES", "decision_count"]

# --- constants ----------------------------------------------------------------
#: Accepted ``action_mode`` values.
ACTION_MODES = ("mix", "flow", "flow+mix")
#: Defaults of the general env (the mixing experiment).
SCENE = "mixing"
DECISION_MINUTES = 20.0
START_MINUTES = 120.0
MIX_BUDGET = 1
#: Default largest flow (lattice units per minute; the traps:strong condition).
MAX_FLOW = 150.0
#: Default grid (rows, columns): the smallest that SB3's NatureCNN accepts.
GRID_SHAPE = (36, 36)
GRID_MIN, GRID_MAX = 4, 512
#: Reset cache entries (pre-grown snapshots) kept per env.
CACHE_SIZE = 32
#: Frames per second of rendered videos (one frame per decision).
RENDER_FPS = 4
RENDER_WIDTH = 480
#: Second action component above which a "flow+mix" action mixes.
MIX_THRESHOLD = 0.0
#: Simulator seeds are drawn from [0, SEED_LIMIT).
SEED_LIMIT = 2**31 - 1
_NON_INTERACTIVE = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}


def decision_count(start_minutes: float, end_minutes: float, decision_minutes: float) -> int:
    """Decisions in an episode from ``start_minutes`` to ``end_minutes`` (the last
    interval may be shorter than ``decision_minutes``)."""
    return max(1, math.ceil((end_minutes - start_minutes) / decision_minutes - 1e-9))


def _real(name: str, value: Any, *, lo: float | None = None, lo_open: bool = False,
          what: str = "") -> float:
    """``value`` as a finite float >= lo (> lo if ``lo_open``), else ValueError naming it."""
    bound = "" if lo is None else f" {'>' if lo_open else '>='} {lo:g}"
    unit = f" ({what})" if what else ""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ValueError(f"{name}={value!r}: expected a finite number{bound}{unit}")
    v = float(value)
    if not math.isfinite(v) or (lo is not None and (v <= lo if lo_open else v < lo)):
        raise ValueError(f"{name}={value!r}: expected a finite number{bound}{unit}")
    return v


def _integer(name: str, value: Any, lo: int, hi: int | None = None) -> int:
    rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
    if (isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer))
            or value < lo or (hi is not None and value > hi)):
        raise ValueError(f"{name}={value!r}: expected an integer {rng}")
    return int(value)


def _grid_shape(value: Any) -> tuple[int, int]:
    msg = (f"grid_shape={value!r}: expected an integer or a pair (rows, columns) of integers "
           f"in [{GRID_MIN}, {GRID_MAX}]")
    if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
        value = (value, value)
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise ValueError(msg)
    try:
        rows, cols = (_integer("grid_shape", v, GRID_MIN, GRID_MAX) for v in value)
    except ValueError:
        raise ValueError(msg) from None
    return rows, cols


class ConjugationEnv(gym.Env):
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

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": RENDER_FPS}

    def __init__(self, scene: str | PathLike | Scene = SCENE, action_mode: str = "mix", *,
                 decision_minutes: float = DECISION_MINUTES,
                 start_minutes: float = START_MINUTES, end_minutes: float | None = None,
                 mix_budget: int = MIX_BUDGET, mix_cost: float = 0.0,
                 max_flow: float = MAX_FLOW, flow_cost: float = 0.0,
                 grid_shape: int | tuple[int, int] = GRID_SHAPE, flat_obs: bool = False,
                 parameters: Mapping[str, Any] | None = None, cache_size: int = CACHE_SIZE,
                 initial_states: int | None = None, timing_info: bool = False,
                 render_mode: str | None = None, render_width: int = RENDER_WIDTH) -> None:
        # --- configuration, validated (errors name the kwarg and its range) ---
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode={action_mode!r}: expected one of "
                             f"{', '.join(repr(m) for m in ACTION_MODES)}")
        self.action_mode = action_mode
        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        if parameters is not None and not isinstance(parameters, Mapping):
            raise ValueError(f"parameters={parameters!r}: expected a mapping of parameter "
                             "overrides (name -> value)")
        self.params: Parameters = self.scene.build_parameters(parameters)
        self.controls_flow = action_mode in ("flow", "flow+mix")
        self.controls_mix = action_mode in ("mix", "flow+mix")
        if self.controls_flow and "flow" not in self.scene.effects:
            raise ValueError(f"action_mode={action_mode!r} needs a scene with the 'flow' effect; "
                             f"scene {self.scene.name!r} has {sorted(self.scene.effects)} "
                             "(use action_mode='mix', or a flow scene such as 'traps')")
        ipm = self.params.iterations_per_minute
        self.decision_minutes = _real("decision_minutes", decision_minutes, lo=0.0,
                                      lo_open=True, what="simulated minutes")
        if self.decision_minutes * ipm < 1.0:
            raise ValueError(f"decision_minutes={decision_minutes!r}: expected at least one "
                             f"iteration ({1.0 / ipm:.4g} simulated minutes)")
        self.start_minutes = _real("start_minutes", start_minutes, lo=0.0,
                                   what="simulated minutes")
        end = self.scene.minutes if end_minutes is None else end_minutes
        self.end_minutes = _real("end_minutes", end, lo=self.start_minutes, lo_open=True,
                                 what="simulated minutes, after start_minutes")
        budget = _integer("mix_budget", mix_budget, 0)
        self.mix_budget = budget if self.controls_mix else 0  # no mixing in "flow" mode
        self.mix_cost = _real("mix_cost", mix_cost, lo=0.0, what="units of Y per mix")
        self.max_flow = _real("max_flow", max_flow, lo=0.0, lo_open=True,
                              what="lattice units per minute")
        self.flow_cost = _real("flow_cost", flow_cost, lo=0.0,
                               what="units of Y per episode at max_flow")
        self.grid_shape = _grid_shape(grid_shape)
        self.flat_obs = bool(flat_obs)
        self.cache_size = _integer("cache_size", cache_size, 0)
        self.initial_states = (None if initial_states is None
                               else _integer("initial_states", initial_states, 1))
        self.timing_info = bool(timing_info)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}: expected None or one of "
                             f"{self.metadata['render_modes']}")
        self.render_mode = render_mode
        self.render_width = _integer("render_width", render_width, 16, 2000)
        if self.render_width % 2:
            raise ValueError(f"render_width={render_width!r}: expected an even number of "
                             "pixels (video encoders need even sizes)")

        # --- the episode's time grid (iterations) ---
        self.n_decisions = decision_count(self.start_minutes, self.end_minutes,
                                          self.decision_minutes)
        m2i = self.params.minutes_to_iterations
        self._start_iteration = m2i(self.start_minutes)
        self._targets = [m2i(min(self.start_minutes + (k + 1) * self.decision_minutes,
                                 self.end_minutes)) for k in range(self.n_decisions)]
        self._episode_iterations = max(1, self._targets[-1] - self._start_iteration)
        self._capacity = capacity(self.scene, self.params)

        # --- spaces ---
        if action_mode == "mix":
            self.action_space = spaces.Discrete(2)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, (1 if action_mode == "flow" else 2,),
                                           dtype=np.float32)
        rows, cols = self.grid_shape
        grid = spaces.Box(0.0, 1.0, (len(CHANNELS), rows, cols), dtype=np.float32)
        scalars = spaces.Box(0.0, 1.0, (len(SCALAR_NAMES),), dtype=np.float32)
        if self.flat_obs:
            self.observation_space = spaces.Box(
                0.0, 1.0, (int(np.prod(grid.shape)) + scalars.shape[0],), dtype=np.float32)
        else:
            self.observation_space = spaces.Dict({"grid": grid, "scalars": scalars})

        # --- state ---
        self._cache: OrderedDict[int, tuple[dict, dict]] = OrderedDict()
        #: Resets served from the cache / that had to pre-grow a colony.
        self.cache_hits = 0
        self.cache_misses = 0
        #: Wall-clock seconds the simulator took in the last step (mix included).
        self.last_step_seconds = 0.0
        self._sim: Simulator | None = None
        self._sim_seed = -1
        self._decision = 0
        self._mixes_left = 0
        self._last_y = 0.0
        self._figure = None
        self._image = None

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
        pool = self.initial_states if self.initial_states is not None else SEED_LIMIT
        self._sim_seed = int(self.np_random.integers(pool))
        self._sim, hit = self._initial_state(self._sim_seed)
        self._decision = 0
        self._mixes_left = self.mix_budget
        self._last_y = self._sim.Y
        self.last_step_seconds = 0.0
        info = self._info()
        info["cache_hit"] = hit
        if self.render_mode == "human":
            self.render()
        return self._observation(), info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply ``action`` at this decision, simulate ``decision_minutes``, observe."""
        sim = self._sim
        if sim is None:
            raise RuntimeError("step() before reset(): call reset() first")
        if self._decision >= self.n_decisions:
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
        sim.run(self._targets[self._decision] - sim.iteration)
        self.last_step_seconds = time.perf_counter() - t0
        self._decision += 1

        y = sim.Y
        delta_y = y - self._last_y
        self._last_y = y
        step_minutes = sim.minutes - minutes_before
        mix_penalty = self.mix_cost if mixed else 0.0
        flow_penalty = 0.0
        if self.controls_flow and self.flow_cost:
            share = (sim.iteration - iteration_before) / self._episode_iterations
            flow_penalty = self.flow_cost * (sim.flow_strength / self.max_flow) ** 2 * share
        reward = float(delta_y - mix_penalty - flow_penalty)
        terminated = sim.cells.n == 0
        truncated = not terminated and self._decision >= self.n_decisions

        info = self._info()
        washed = info["washed_out"]["total"]
        info.update(mixed=mixed, mix_refused=refused, washed_out_step=washed - washed_before,
                    step_minutes=float(step_minutes),
                    reward_terms={"delta_Y": float(delta_y), "mix_cost": float(mix_penalty),
                                  "flow_cost": float(flow_penalty)})
        if mixed and sim.last_mix is not None:
            info["mix_report"] = {k: float(v) for k, v in sim.last_mix.items()}
        if self.timing_info:
            info["sim_seconds"] = self.last_step_seconds
            info["stage_seconds"] = {s: sim.timings[s] - stages_before.get(s, 0.0)
                                     for s in sim.active_stages}
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The current frame (``rgb_array``), or show it in a window (``human``)."""
        if self.render_mode is None:
            logger.warn("render() called without a render_mode; pass render_mode='rgb_array' "
                        "or 'human' when making the env")
            return None
        if self._sim is None:
            raise RuntimeError("render() before reset(): call reset() first")
        frame = self._frame()
        if self.render_mode == "rgb_array":
            return frame
        self._show(frame)
        return None

    def close(self) -> None:
        """Close the ``human`` window, if any (safe to call twice)."""
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = self._image = None

    # ======================================================================
    # Read-outs
    # ======================================================================
    @property
    def sim(self) -> Simulator | None:
        """The live simulator of the current episode (None before the first reset)."""
        return self._sim

    @property
    def mixes_left(self) -> int:
        """Mixes left in this episode's budget."""
        return self._mixes_left

    def cache_info(self) -> dict[str, int]:
        """Reset cache statistics: hits, misses, entries, capacity."""
        return {"hits": self.cache_hits, "misses": self.cache_misses,
                "entries": len(self._cache), "capacity": self.cache_size}

    # ======================================================================
    # Internals
    # ======================================================================
    def _initial_state(self, sim_seed: int) -> tuple[Simulator, bool]:
        """The episode's simulator, restored from the (cached) pre-grown snapshot."""
        entry = self._cache.get(sim_seed)
        hit = entry is not None
        if hit:
            self._cache.move_to_end(sim_seed)
            self.cache_hits += 1
        else:
            self.cache_misses += 1
            sim = Simulator(self.scene, self.params, seed=sim_seed)
            sim.run(self._start_iteration)
            entry = sim.to_state()
            if self.cache_size:
                self._cache[sim_seed] = entry
                while len(self._cache) > self.cache_size:
                    self._cache.popitem(last=False)
        meta, arrays = entry
        # fresh copies: the restored simulator must never write into the cached arrays
        return Simulator.from_state(meta, {k: v.copy() for k, v in arrays.items()}), hit

    def _parse_action(self, action: Any) -> tuple[bool, float | None]:
        """``(mix now?, flow or None)`` from an action, or ValueError naming both."""
        if self.action_mode == "mix":
            return self._discrete(action) == 1, None
        a = self._box(action)
        flow = float((a[0] + 1.0) * 0.5 * self.max_flow)
        mix = self.action_mode == "flow+mix" and bool(a[1] > MIX_THRESHOLD)
        return mix, flow

    def _bad_action(self, action: Any, why: str) -> ValueError:
        return ValueError(f"action={action!r} is not in the action space {self.action_space} "
                          f"(action_mode={self.action_mode!r}): {why}")

    def _discrete(self, action: Any) -> int:
        value = action
        if isinstance(action, np.ndarray):
            if action.size != 1 or action.ndim > 1:
                raise self._bad_action(action, "expected one integer, 0 or 1")
            value = action.reshape(()).item()
        if isinstance(value, (bool, np.bool_)):
            raise self._bad_action(action, "expected an integer 0 or 1, not a bool")
        if isinstance(value, (float, np.floating)) and math.isnan(value):
            raise self._bad_action(action, "NaN is not an action")
        if not isinstance(value, (int, np.integer)):
            raise self._bad_action(action, f"expected an integer 0 or 1, got "
                                           f"{type(value).__name__}")
        if not 0 <= value < self.action_space.n:
            raise self._bad_action(action, "expected 0 (wait) or 1 (mix)")
        return int(value)

    def _box(self, action: Any) -> np.ndarray:
        shape = self.action_space.shape
        try:
            raw = np.asarray(action)
            if raw.dtype.kind not in "iuf":
                raise TypeError(raw.dtype)
            a = raw.astype(np.float64)
        except (TypeError, ValueError):
            raise self._bad_action(action, f"expected {shape[0]} real number(s)") from None
        if a.shape != shape:
            if a.size == shape[0] and a.ndim <= 1:
                a = a.reshape(shape)
            else:
                raise self._bad_action(action, f"expected shape {shape}, got {a.shape}")
        if np.isnan(a).any():
            raise self._bad_action(action, "NaN is not an action")
        if (a < -1.0).any() or (a > 1.0).any():
            raise self._bad_action(action, "each component must lie in [-1, 1]")
        return a

    def _observation(self) -> Any:
        sim = self._sim
        grid = occupancy_grid(sim, self.grid_shape)
        progress = (sim.iteration - self._start_iteration) / self._episode_iterations
        scalars = scalar_vector(
            sim, progress=progress,
            mixes_left=self._mixes_left, mix_budget=self.mix_budget,
            flow=sim.flow_strength, max_flow=self.max_flow, cell_capacity=self._capacity)
        if self.flat_obs:
            return np.concatenate([grid.ravel(), scalars])
        return {"grid": grid, "scalars": scalars}

    def _info(self) -> dict[str, Any]:
        sim = self._sim
        return {"Y": float(sim.Y), "counts": sim.counts(), "washed_out": washed_out_by_role(sim),
                "mixes_used": self.mix_budget - self._mixes_left, "mixes_left": self._mixes_left,
                "minutes": float(sim.minutes), "iteration": int(sim.iteration),
                "decision": self._decision, "flow_strength": float(sim.flow_strength),
                "sim_seed": self._sim_seed}

    # --- rendering ---------------------------------------------------------------
    def _frame(self) -> np.ndarray:
        from ..sim.render import render_rgb

        sim = self._sim
        aspect = float(self.scene.height) / float(self.scene.width)
        height = max(16, 2 * round(self.render_width * aspect / 2))
        return render_rgb(sim, self.render_width, height, label=True,
                          flow_arrows=sim.flow_field is not None)

    def _show(self, frame: np.ndarray) -> None:
        import matplotlib
        import matplotlib.pyplot as plt

        if self._figure is None or not plt.fignum_exists(self._figure.number):
            h, w = frame.shape[:2]
            self._figure = plt.figure(figsize=(w / 100, h / 100), dpi=100)
            ax = self._figure.add_axes((0.0, 0.0, 1.0, 1.0))
            ax.set_axis_off()
            self._image = ax.imshow(frame)
        else:
            self._image.set_data(frame)
        self._figure.canvas.draw_idle()
        if matplotlib.get_backend().lower() not in _NON_INTERACTIVE:
            plt.pause(1.0 / self.metadata["render_fps"])

    # --- pickling ------------------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_figure"] = state["_image"] = None
        sim = state.pop("_sim")
        state["_sim_state"] = None if sim is None else sim.to_state()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        sim_state = state.pop("_sim_state")
        self.__dict__.update(state)
        self._sim = None
        if sim_state is not None:
            meta, arrays = sim_state
            self._sim = Simulator.from_state(meta, {k: v.copy() for k, v in arrays.items()})
