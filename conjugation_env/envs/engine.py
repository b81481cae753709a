"""The episode engine under every env: time grid, pre-growth, reset cache, seeding.

No RL library is imported here (no gymnasium, no pettingzoo).
:class:`~conjugation_env.envs.conjugation.ConjugationEnv` (Gymnasium) and
:class:`~conjugation_env.envs.strains.StrainsParallelEnv` (PettingZoo) both wrap
one :class:`EpisodeEngine`, as PettingZoo's multiwalker wraps its physics base:
the env turns actions into simulator controls, the engine owns the episode.

An episode, in order (the model itself is described in ``docs/model.md``):

1. **Seed.**  The simulator seed is drawn from the env's numpy Generator, from
   ``range(initial_states)`` if that is set, else from ``[0, SEED_LIMIT)``
   (:meth:`EpisodeEngine.draw_seed`).  :func:`seeded_generator` is Gymnasium's
   ``reset(seed=)`` rule for envs without Gymnasium's base class.
2. **Pre-growth.**  ``Simulator(scene, params, seed)`` runs, with no agent, to
   ``start_minutes``; its state (:meth:`~conjugation_env.sim.Simulator.to_state`)
   is kept in an LRU reset cache of ``cache_size`` entries keyed by the seed.
   Every episode, hit or miss, starts from
   :meth:`~conjugation_env.sim.Simulator.from_state` of fresh copies of that
   state's arrays, so a seed always gives the same trajectory.
3. **Decisions.**  At each of the ``n_decisions`` decision instants the env
   applies its action to :attr:`EpisodeEngine.sim`, then
   :meth:`EpisodeEngine.advance` runs the simulator to the next decision target
   (:class:`TimeGrid`); the last interval may be shorter than
   ``decision_minutes``.

The engine pickles with its live simulator as an in-memory state (which
rebuilds the physics space, so original and copy then continue bit for bit
alike) and its cache.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass
from os import PathLike
from typing import Any

import numpy as np

from ..checks import integer, number
from ..sim.params import MAX_MINUTES, Parameters
from ..sim.scene import Scene, load_scene
from ..sim.simulator import Simulator
from .observation import capacity

__all__ = ["EpisodeEngine", "EngineSettings", "TimeGrid", "decision_count",
           "seeded_generator", "CACHE_SIZE", "SEED_LIMIT", "MAX_DECISIONS"]

#: Reset cache entries (pre-grown states) kept per env.
CACHE_SIZE = 32
#: Simulator seeds are drawn from [0, SEED_LIMIT).
SEED_LIMIT = 2**31 - 1
#: The most decisions an episode may have (its time grid holds one target each; the
#: shipped envs have 22 to 25).
MAX_DECISIONS = 100_000

_State = tuple[dict, dict]


def decision_count(start_minutes: float, end_minutes: float, decision_minutes: float) -> int:
    """Decisions in an episode from ``start_minutes`` to ``end_minutes`` (simulated
    minutes; the last interval may be shorter than ``decision_minutes``)."""
    return max(1, math.ceil((end_minutes - start_minutes) / decision_minutes - 1e-9))


def seeded_generator(seed: int | None, current: np.random.Generator | None
                     ) -> np.random.Generator:
    """The generator after Gymnasium's ``reset(seed=seed)``: ``current`` if ``seed`` is
    None and there is one, else ``Generator(PCG64(SeedSequence(seed)))`` (fresh
    entropy for ``seed=None``), as ``gymnasium.utils.seeding.np_random`` makes it."""
    if seed is None and current is not None:
        return current
    if seed is not None:
        integer("seed", seed, lo=0)
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))


@dataclass(frozen=True)
class TimeGrid:
    """An episode's decision instants, in iterations.

    ``start_iteration`` is the end of pre-growth (the first decision);
    ``targets[k]`` the iteration at which decision ``k``'s interval ends.
    """

    start_iteration: int
    targets: tuple[int, ...]

    @classmethod
    def from_minutes(cls, params: Parameters, start_minutes: float, end_minutes: float,
                     decision_minutes: float) -> TimeGrid:
        """Decisions every ``decision_minutes`` from ``start_minutes`` until
        ``end_minutes`` (simulated minutes), each rounded to the nearest iteration."""
        n = decision_count(start_minutes, end_minutes, decision_minutes)
        m2i = params.minutes_to_iterations
        targets = tuple(m2i(min(start_minutes + (k + 1) * decision_minutes, end_minutes))
                        for k in range(n))
        return cls(m2i(start_minutes), targets)

    @property
    def n_decisions(self) -> int:
        """Decisions per episode."""
        return len(self.targets)

    @property
    def end_iteration(self) -> int:
        """The iteration at which the episode ends."""
        return self.targets[-1]

    @property
    def episode_iterations(self) -> int:
        """Iterations from the first decision to the end (at least 1)."""
        return max(1, self.end_iteration - self.start_iteration)

    def progress(self, iteration: int) -> float:
        """Share of the episode done at ``iteration``: 0 at the first decision, 1 at the end."""
        return (iteration - self.start_iteration) / self.episode_iterations


def _episode_minutes(scene: Scene, params: Parameters, decision_minutes: Any,
                     start_minutes: Any, end_minutes: Any) -> tuple[float, float, float]:
    """``(decision, start, end)`` in simulated minutes, validated; errors name the kwarg.

    Start and end are at most :data:`~conjugation_env.sim.params.MAX_MINUTES`, the
    episode at most :data:`MAX_DECISIONS` decisions (checked before the grid is built)
    and :data:`~conjugation_env.sim.params.MAX_ITERATIONS` iterations long."""
    decision = number("decision_minutes", decision_minutes, lo=0.0, lo_open=True,
                      unit="simulated minutes")
    ipm = params.iterations_per_minute
    if decision * ipm < 1.0:
        raise ValueError(f"decision_minutes={decision_minutes!r}: expected at least one "
                         f"iteration ({1.0 / ipm:.4g} simulated minutes)")
    start = number("start_minutes", start_minutes, lo=0.0, hi=MAX_MINUTES,
                   unit="simulated minutes")
    end = number("end_minutes", scene.minutes if end_minutes is None else end_minutes,
                 lo=start, lo_open=True, hi=MAX_MINUTES,
                 unit="simulated minutes, after start_minutes")
    params.minutes_to_iterations(end, name="end_minutes")  # at most MAX_ITERATIONS
    n = decision_count(start, end, decision)
    if n > MAX_DECISIONS:
        raise ValueError(f"decision_minutes={decision_minutes!r} from start_minutes={start:g} "
                         f"to end_minutes={end:g} is {n} decisions: expected at most "
                         f"{MAX_DECISIONS} per episode")
    return decision, start, end


class EpisodeEngine:
    """One scene's episodes: the time grid, the pre-grown colonies and the live simulator.

    Parameters
    ----------
    scene:
        A shipped scene name, a scene file path, or a
        :class:`~conjugation_env.sim.scene.Scene`.
    parameters:
        Model parameter overrides (name -> value), or None.
    decision_minutes:
        Simulated minutes between decisions (> 0, at least one iteration).
    start_minutes:
        Simulated minutes of pre-growth before the first decision (>= 0).
    end_minutes:
        Simulated minute at which the episode ends (> start); None: the scene's ``minutes``.
    cache_size:
        Pre-grown states kept (integer >= 0; 0: no cache).
    initial_states:
        If set (integer >= 1), simulator seeds are drawn from ``range(initial_states)``.
    """

    def __init__(self, scene: str | PathLike | Scene, parameters: Mapping[str, Any] | None = None,
                 *, decision_minutes: float, start_minutes: float,
                 end_minutes: float | None = None, cache_size: int = CACHE_SIZE,
                 initial_states: int | None = None) -> None:
        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        if parameters is not None and not isinstance(parameters, Mapping):
            raise ValueError(f"parameters={parameters!r}: expected a mapping of parameter "
                             "overrides (name -> value)")
        self.params: Parameters = self.scene.build_parameters(parameters)
        self.decision_minutes, self.start_minutes, self.end_minutes = _episode_minutes(
            self.scene, self.params, decision_minutes, start_minutes, end_minutes)
        self.grid = TimeGrid.from_minutes(self.params, self.start_minutes, self.end_minutes,
                                          self.decision_minutes)
        self.cache_size = integer("cache_size", cache_size, lo=0)
        self.initial_states = (None if initial_states is None
                               else integer("initial_states", initial_states, lo=1))
        #: Cells of mean length that would tile the domain (the count scalars' scale).
        self.capacity = capacity(self.scene, self.params)
        self._cache: OrderedDict[int, _State] = OrderedDict()
        #: Resets served from the cache / that had to pre-grow a colony.
        self.cache_hits = 0
        self.cache_misses = 0
        #: The live simulator of the current episode (None before the first reset).
        self.sim: Simulator | None = None
        #: The current episode's simulator seed (-1 before the first reset).
        self.sim_seed = -1
        #: Decisions taken in the current episode.
        self.decision = 0

    # --- the episode ---------------------------------------------------------------
    @property
    def n_decisions(self) -> int:
        """Decisions per episode."""
        return self.grid.n_decisions

    @property
    def over(self) -> bool:
        """Whether every decision of the episode has been taken."""
        return self.decision >= self.grid.n_decisions

    @property
    def progress(self) -> float:
        """Share of the episode done (0 at the first decision, 1 at the end)."""
        return self.grid.progress(self.sim.iteration)

    def draw_seed(self, rng: np.random.Generator) -> int:
        """A simulator seed from ``rng``: in ``range(initial_states)`` if set, else
        in ``[0, SEED_LIMIT)``."""
        pool = self.initial_states if self.initial_states is not None else SEED_LIMIT
        return int(rng.integers(pool))

    def reset(self, rng: np.random.Generator) -> bool:
        """Start an episode from the pre-grown colony of a seed drawn from ``rng``;
        True if that colony came from the cache."""
        self.sim_seed = self.draw_seed(rng)
        self.sim, hit = self.pre_grown(self.sim_seed)
        self.decision = 0
        return hit

    def resume(self, sim: Simulator, decision: int) -> None:
        """Go on with the episode from ``sim`` at decision ``decision`` (0 to
        ``n_decisions - 1``): ``sim`` must be a colony of this engine's scene and
        parameters at that decision's iteration (e.g. a copy, by
        :meth:`Simulator.to_state`, of an earlier episode's simulator there).  The live
        simulator is ``sim`` itself, not a copy."""
        decision = integer("decision", decision, lo=0, hi=self.n_decisions - 1)
        if sim.scene.name != self.scene.name or sim.params != self.params:
            raise ValueError(f"sim: a colony of scene {sim.scene.name!r} with other "
                             f"parameters; expected scene {self.scene.name!r} with this env's "
                             "parameters")
        at = self.grid.start_iteration if decision == 0 else self.grid.targets[decision - 1]
        if sim.iteration != at:
            raise ValueError(f"sim is at iteration {sim.iteration}; decision {decision} is at "
                             f"iteration {at} ({sim.params.iterations_per_minute:.4g} per "
                             "minute)")
        self.sim, self.decision = sim, decision

    def advance(self) -> None:
        """Run the simulator to the end of the current decision's interval."""
        if self.sim is None:
            raise RuntimeError("advance() before reset(): call reset() first")
        if self.over:
            raise RuntimeError(f"the episode is over ({self.n_decisions} decisions)")
        self.sim.run(self.grid.targets[self.decision] - self.sim.iteration)
        self.decision += 1

    # --- the reset cache ----------------------------------------------------------
    def pre_grown(self, sim_seed: int) -> tuple[Simulator, bool]:
        """A simulator at ``start_minutes`` for ``sim_seed``, restored from the
        (cached) pre-grown state, and whether the cache had it."""
        entry = self._cache.get(sim_seed)
        hit = entry is not None
        if hit:
            self._cache.move_to_end(sim_seed)
            self.cache_hits += 1
        else:
            self.cache_misses += 1
            sim = Simulator(self.scene, self.params, seed=sim_seed)
            sim.run(self.grid.start_iteration)
            entry = sim.to_state()
            if self.cache_size:
                self._cache[sim_seed] = entry
                while len(self._cache) > self.cache_size:
                    self._cache.popitem(last=False)
        return _restore(entry), hit

    def cache_info(self) -> dict[str, int]:
        """Reset cache statistics: hits, misses, entries, capacity."""
        return {"hits": self.cache_hits, "misses": self.cache_misses,
                "entries": len(self._cache), "capacity": self.cache_size}

    # --- pickling -------------------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        sim = state.pop("sim")
        state["sim_state"] = None if sim is None else sim.to_state()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        sim_state = state.pop("sim_state")
        self.__dict__.update(state)
        self.sim = None if sim_state is None else _restore(sim_state)


def _restore(state: _State) -> Simulator:
    """A simulator from a state, on fresh copies of its arrays: the restored simulator
    never writes into the cached ones."""
    meta, arrays = state
    return Simulator.from_state(meta, {k: v.copy() for k, v in arrays.items()})


def _setting(name: str, doc: str) -> property:
    return property(lambda self: getattr(self.engine, name), doc=doc)


class EngineSettings:
    """The episode settings of an env that wraps an :class:`EpisodeEngine` as
    ``self.engine``, read through to it (one place holds them)."""

    engine: EpisodeEngine
    scene = _setting("scene", "The scene.")
    params = _setting("params", "The model parameters.")
    decision_minutes = _setting("decision_minutes", "Simulated minutes between decisions.")
    start_minutes = _setting("start_minutes", "Simulated minutes of pre-growth.")
    end_minutes = _setting("end_minutes", "Simulated minute at which the episode ends.")
    n_decisions = _setting("n_decisions", "Decisions per episode.")
    cache_size = _setting("cache_size", "Pre-grown states kept by the reset cache.")
    initial_states = _setting("initial_states", "Distinct simulator seeds drawn (or None).")
