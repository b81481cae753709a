"""Experiments and their registry: where the validation suite finds what to run.

An experiment is one module that builds an :class:`Experiment` and hands it to
:func:`register` when it is imported (as Gymnasium's ``register`` or a pytest
plugin).  The suite (:mod:`conjugation_env.validation.suite`) runs every
experiment of :func:`registered`, in the order of their ``number``: adding an
experiment adds a module and edits nothing else.  The shipped experiments are
the modules of :mod:`conjugation_env.validation.experiments`, all imported the
first time the registry is read; another package registers its own by calling
:func:`register` before the suite runs.

What an experiment provides (see :class:`Experiment`):

* ``full`` and ``quick``: its sizes (a frozen dataclass: replicates,
  simulated minutes, sample intervals) for the full run and ``--quick``;
* ``tasks(sizes, seed_base)``: its simulations, as :class:`Task` objects
  (a module-level function and its keyword arguments, so that the process
  pool and Ray can pickle them, and a runtime estimate);
* ``evaluate(sizes, results, out)``: its criteria judged on the results
  (``{task key: value}``), its figure drawn under ``out``, as an
  :class:`Evaluation` (result rows and measurement notes);
* ``describe(sizes)``: its parameter choices and deviations, one paragraph.

Experiments import neither the suite nor each other.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..checks import integer

__all__ = ["Experiment", "Task", "Evaluation", "register", "unregister", "registered",
           "get", "seeds", "select", "run_seconds"]


@dataclass(frozen=True)
class Task:
    """One simulation: ``fn(**kwargs)`` returns its raw result (picklable).

    ``key``: its name within the experiment (the replicate's seed last);
    ``fn``: a module-level function; ``seconds``: the estimated wall time on
    an idle 2-core machine (for the printed estimate and to start the longest
    tasks first).
    """

    key: tuple[Any, ...]
    fn: Callable[..., Any]
    kwargs: Mapping[str, Any]
    seconds: float


@dataclass(frozen=True)
class Evaluation:
    """What an experiment's evaluation returns: its result rows (dicts with
    :data:`~conjugation_env.validation.report.ROW_KEYS`) and its paragraphs for
    the "Measurements" section of ``summary.md``."""

    rows: list[dict[str, Any]]
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Experiment:
    """One experiment of the validation suite (see the module docstring).

    ``name``: its key (``sizes=`` and ``experiments=`` of the suite, the first
    item of its results' keys in ``results.json``); ``number``: its section in
    the report (the experiments run and report in this order); ``ids``: the
    result rows it may produce; ``claims``: the paper's claims and the
    criteria, in words (its module docstring).
    """

    name: str
    number: int
    ids: tuple[str, ...]
    full: Any
    quick: Any
    tasks: Callable[[Any, int], list[Task]]
    evaluate: Callable[[Any, Mapping[tuple[Any, ...], Any], Path], Evaluation]
    describe: Callable[[Any], str]
    claims: str = ""

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and self.name.isidentifier()):
            raise ValueError(f"experiment name={self.name!r}: expected a Python identifier")
        integer(f"experiment {self.name!r}: number", self.number, lo=1)
        if not self.ids or not all(isinstance(i, str) and i for i in self.ids):
            raise ValueError(f"experiment {self.name!r}: ids={self.ids!r}: expected "
                             "non-empty row ids")
        for which in ("full", "quick"):
            sizes = getattr(self, which)
            if not (dataclasses.is_dataclass(sizes) and not isinstance(sizes, type)):
                raise ValueError(f"experiment {self.name!r}: {which}={sizes!r}: expected "
                                 "a dataclass instance (the run's sizes)")
        if type(self.full) is not type(self.quick):
            raise ValueError(f"experiment {self.name!r}: full and quick sizes must be of "
                             f"one type, got {type(self.full).__name__} and "
                             f"{type(self.quick).__name__}")

    def sizes(self, quick: bool = False, overrides: Mapping[str, Any] | None = None) -> Any:
        """The sizes of a run: ``quick`` or ``full``, with ``overrides`` (field name ->
        value) on top."""
        base = self.quick if quick else self.full
        if not overrides:
            return base
        names = [f.name for f in dataclasses.fields(base)]
        unknown = sorted(set(overrides) - set(names))
        if unknown:
            raise ValueError(f"sizes of experiment {self.name!r}: unknown "
                             f"{', '.join(map(repr, unknown))}; expected some of "
                             f"{', '.join(names)}")
        return dataclasses.replace(base, **overrides)


_REGISTRY: dict[str, Experiment] = {}
_shipped_loaded = False


def register(experiment: Experiment) -> Experiment:
    """Add ``experiment`` to the registry (its name must be new); return it."""
    if not isinstance(experiment, Experiment):
        raise TypeError(f"register: expected an Experiment, got {experiment!r}")
    if experiment.name in _REGISTRY and _REGISTRY[experiment.name] is not experiment:
        raise ValueError(f"experiment {experiment.name!r} is already registered")
    _REGISTRY[experiment.name] = experiment
    return experiment


def unregister(name: str) -> None:
    """Remove the experiment ``name`` from the registry (nothing if absent)."""
    _REGISTRY.pop(name, None)


def _load_shipped() -> None:
    """Import the shipped experiments once (each registers itself)."""
    global _shipped_loaded
    if not _shipped_loaded:
        _shipped_loaded = True
        importlib.import_module(f"{__package__}.experiments").load_all()


def registered() -> list[Experiment]:
    """Every registered experiment, shipped ones included, by ``number`` then name."""
    _load_shipped()
    return sorted(_REGISTRY.values(), key=lambda e: (e.number, e.name))


def get(name: str) -> Experiment:
    """The registered experiment ``name``."""
    _load_shipped()
    if name not in _REGISTRY:
        raise ValueError(f"experiment={name!r}: expected one of "
                         f"{', '.join(e.name for e in registered())}")
    return _REGISTRY[name]


# --------------------------------------------------------------------------
# helpers for experiment modules
# --------------------------------------------------------------------------
def seeds(seed_base: int, replicates: int) -> list[int]:
    """The seeds of replicates 0, 1, ...: ``seed_base + k`` (the same in every
    condition of an experiment: common random numbers)."""
    return [seed_base + k for k in range(replicates)]


def select(results: Mapping[tuple[Any, ...], Any], *prefix: Any) -> list[Any]:
    """The results whose key starts with ``prefix``, in seed order (the key's last item)."""
    keys = [k for k in results if k[:len(prefix)] == prefix]
    return [results[k] for k in sorted(keys, key=lambda k: k[-1])]


def run_seconds(reference: Sequence[float], minutes: float) -> float:
    """Estimated seconds of a run of ``minutes`` simulated minutes, from a
    ``(seconds, minutes)`` reference measured on an idle 2-core machine."""
    seconds, reference_minutes = reference
    return seconds * minutes / reference_minutes
