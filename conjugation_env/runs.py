"""The run service: one way to say what to simulate, and one loop that runs and watches it.

A :class:`RunSpec` names a run: the scene (a shipped name, ``NAME:VARIANT``, a
scene file or a :class:`~conjugation_env.sim.scene.Scene`), parameter
overrides, the seed, the duration in simulated minutes (default: the scene's)
and extra mixing times.  :func:`run` steps a simulator to the end of the run
and calls each :class:`Observer` on its own time grid.  The command line, the
sweeps, the validation experiments, the benchmarks and the gallery all run
simulations through it, so they share one rule for *when* a sample is taken:

    the sample at simulated minute t is taken after the physics step of
    iteration ``ceil(t * iterations_per_minute)``

(:func:`sample_iteration`; the first iteration at or after t, as the reference
code samples).  Observers only read the simulation: a run with observers
follows the same trajectory as one without.

::

    spec = RunSpec("plain", {"p_d": 0.01}, seed=3, minutes=300)
    counts = []
    sim = run(spec, [Observer(lambda s: counts.append(s.counts()), minutes=10)])
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from typing import Any

from .checks import integer, number
from .sim.params import MAX_MINUTES, Parameters
from .sim.scene import Scene, load_scene
from .sim.simulator import Simulator

__all__ = ["RunSpec", "Observer", "run", "sample_iteration", "sample_iterations"]

#: Tolerance of the sample grid against float rounding (iterations).
_EPS = 1e-9


def sample_iteration(params: Parameters, minutes: float) -> int:
    """The iteration after whose physics step the sample at ``minutes`` is taken:
    the first iteration at or after that simulated time."""
    return math.ceil(minutes * params.iterations_per_minute - _EPS)


def sample_iterations(params: Parameters, minutes: float, interval: float) -> list[int]:
    """Sample iterations every ``interval`` minutes from 0 to ``minutes`` (inclusive)."""
    n = math.floor(minutes / interval + _EPS)
    return sorted({sample_iteration(params, k * interval) for k in range(n + 1)})


@dataclass(frozen=True)
class RunSpec:
    """What to simulate.

    ``scene``: a shipped scene name, ``NAME:VARIANT``, a scene file or a
    :class:`Scene`; ``overrides``: parameter overrides over the scene's own
    (``{"accuracy": "fast"}`` picks a preset, see
    :meth:`Parameters.from_mapping`); ``seed``: the simulator's seed;
    ``minutes``: simulated minutes to run (default: the scene's ``minutes``);
    ``mix_at``: mixing times (simulated minutes), on top of the scene's own.

    A bad value raises :class:`ValueError` naming it: ``minutes`` must be a finite
    number in (0, :data:`~conjugation_env.sim.params.MAX_MINUTES`] (1e6), each mix time
    in [0, MAX_MINUTES], ``seed`` an integer >= 0; and the run at most
    :data:`~conjugation_env.sim.params.MAX_ITERATIONS` iterations
    (:meth:`end_iteration`).
    """

    scene: str | PathLike | Scene
    overrides: Mapping[str, Any] = field(default_factory=dict)
    seed: int = 0
    minutes: float | None = None
    mix_at: Sequence[float] = ()

    def __post_init__(self) -> None:
        integer("seed", self.seed, lo=0)
        if self.minutes is not None:
            number("minutes", self.minutes, lo=0.0, lo_open=True, hi=MAX_MINUTES,
                   unit="simulated minutes", interval=True)
        if isinstance(self.mix_at, (str, bytes)) or not isinstance(self.mix_at, Iterable):
            raise ValueError(f"mix_at={self.mix_at!r}: expected a list of simulated minutes")
        for k, m in enumerate(self.mix_at):
            number(f"mix_at[{k}]", m, lo=0.0, hi=MAX_MINUTES, unit="simulated minutes",
                   interval=True)

    def load_scene(self) -> Scene:
        """The scene (loaded if named)."""
        return self.scene if isinstance(self.scene, Scene) else load_scene(self.scene)

    def simulator(self, scene: Scene | None = None) -> Simulator:
        """A fresh simulator at iteration 0, its extra mixes scheduled (a
        :class:`ValueError` if the run would be too long, see :meth:`end_iteration`)."""
        scene = scene if scene is not None else self.load_scene()
        sim = Simulator(scene, scene.build_parameters(self.overrides), seed=self.seed)
        self.end_iteration(sim)
        for m in self.mix_at:
            sim.schedule_mix(m)
        return sim

    def end_iteration(self, sim: Simulator) -> int:
        """The iteration at which the run ends (a
        :class:`~conjugation_env.sim.params.ParameterError` if that is more than
        :data:`~conjugation_env.sim.params.MAX_ITERATIONS`)."""
        minutes = sim.scene.minutes if self.minutes is None else self.minutes
        return sim.params.minutes_to_iterations(minutes, name="minutes")


@dataclass
class Observer:
    """A read-only callback ``fn(sim)`` on a time grid of the run.

    The grid: every ``minutes`` simulated minutes (the sample at ``k * minutes``
    after iteration :func:`sample_iteration`), or every ``iterations``
    iterations; exactly one of the two.  ``at_start``: also at the run's first
    iteration when it lies on the grid (iteration 0 always does); ``at_end``:
    also after the last iteration if the grid does not hit it.
    """

    fn: Callable[[Simulator], Any]
    minutes: float | None = None
    iterations: int | None = None
    at_start: bool = True
    at_end: bool = False

    def __post_init__(self) -> None:
        if (self.minutes is None) == (self.iterations is None):
            raise ValueError("Observer: give exactly one of minutes= and iterations=")
        if self.minutes is not None and not (math.isfinite(self.minutes)
                                             and self.minutes > 0):
            raise ValueError(f"Observer minutes={self.minutes!r}: expected a finite "
                             "number > 0 (simulated minutes)")
        if self.iterations is not None and (isinstance(self.iterations, bool) or not (
                isinstance(self.iterations, int) and self.iterations >= 1)):
            raise ValueError(f"Observer iterations={self.iterations!r}: expected an "
                             "integer >= 1")

    def due_at_or_after(self, iteration: int, params: Parameters) -> int:
        """The first grid iteration at or after ``iteration``."""
        if self.iterations is not None:
            return -(-iteration // self.iterations) * self.iterations
        per = self.minutes * params.iterations_per_minute
        k = max(0, math.floor((iteration - 1) / per))
        while math.ceil(k * per - _EPS) < iteration:
            k += 1
        return math.ceil(k * per - _EPS)


def run(target: RunSpec | Simulator, observers: Iterable[Observer] = (), *,
        until: int | None = None) -> Simulator:
    """Run ``target`` (a :class:`RunSpec`, or a simulator to continue) to its end and
    return the simulator.

    The end is iteration ``until`` if given, else the spec's
    :meth:`RunSpec.end_iteration` (a bare simulator needs ``until``).  Each
    observer is called after every iteration of its grid, in the order given.
    """
    if isinstance(target, RunSpec):
        sim = target.simulator()
        end = target.end_iteration(sim) if until is None else until
    else:
        if until is None:
            raise ValueError("run(simulator): give until= (the last iteration)")
        sim, end = target, until
    params = sim.params
    watch = list(observers)
    start = sim.iteration
    due = [o.due_at_or_after(start, params) for o in watch]
    called_at = [-1] * len(watch)
    for k, o in enumerate(watch):
        if due[k] == start:
            if o.at_start:
                o.fn(sim)
                called_at[k] = start
            due[k] = o.due_at_or_after(start + 1, params)
    while sim.iteration < end:
        sim.run(min([end, *due]) - sim.iteration)
        it = sim.iteration
        for k, o in enumerate(watch):
            if due[k] == it:
                o.fn(sim)
                called_at[k] = it
                due[k] = o.due_at_or_after(it + 1, params)
    for k, o in enumerate(watch):
        if o.at_end and called_at[k] != sim.iteration:
            o.fn(sim)
    return sim
