"""The validation runner: every registered experiment, its simulations, its report.

:func:`run_validation` makes a :class:`Plan` (the registered experiments, in
the order of their ``number``, each with its full or quick sizes and any
overrides), runs every simulation of the plan through
:func:`conjugation_env.parallel.run_tasks` (the longest first, progress
echoed), hands each experiment its own results to evaluate, and writes the
report (:mod:`conjugation_env.validation.report`).  It knows no experiment by
name: a module that registers an :class:`~.registry.Experiment` is run
without any edit here.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .registry import Experiment, Task, get, registered
from .report import ROW_KEYS, echo_table, write_results, write_summary

__all__ = ["Plan", "make_plan", "run_validation", "DEFAULT_WORKERS"]

#: Simulations at a time unless told otherwise (the machine the estimates assume).
DEFAULT_WORKERS = 2


@dataclass(frozen=True)
class Plan:
    """What one validation run does: ``sizes`` maps each experiment's name to its
    sizes, in run order; ``name``: ``"full"``, ``"quick"`` or ``"custom"`` (sizes
    overridden)."""

    name: str
    sizes: Mapping[str, Any]

    def experiments(self) -> list[Experiment]:
        """The plan's experiments, in run order."""
        return [get(name) for name in self.sizes]

    def tasks(self, seed_base: int) -> list[tuple[str, Task]]:
        """Every simulation of the plan, with its experiment's name."""
        return [(e.name, t) for e in self.experiments()
                for t in e.tasks(self.sizes[e.name], seed_base)]

    def estimate_seconds(self, workers: int = DEFAULT_WORKERS, seed_base: int = 0) -> float:
        """Rough wall-clock estimate (s) of the plan with ``workers`` simulations at a
        time on an idle 2-core machine."""
        tasks = self.tasks(seed_base)
        return sum(t.seconds for _, t in tasks) / max(1, min(workers, len(tasks) or 1)) + 5.0


def make_plan(quick: bool = False, experiments: Iterable[str] | None = None,
              sizes: Mapping[str, Mapping[str, Any]] | None = None) -> Plan:
    """The plan of a run: ``experiments`` (names; default: every registered one),
    each at its ``quick`` or full sizes, with ``sizes`` (experiment name -> field
    overrides, e.g. ``{"mixing": {"replicates": 2}}``) on top."""
    known = [e.name for e in registered()]
    chosen = known if experiments is None else list(experiments)
    sizes = dict(sizes or {})
    for name in [*chosen, *sizes]:
        if name not in known:
            raise ValueError(f"experiment={name!r}: expected one of {', '.join(known)}")
    unused = sorted(set(sizes) - set(chosen))
    if unused:
        raise ValueError(f"sizes for {', '.join(map(repr, unused))}: not among the "
                         f"experiments run ({', '.join(chosen)})")
    run_sizes = {name: get(name).sizes(quick, sizes.get(name))
                 for name in known if name in chosen}
    return Plan("custom" if sizes else ("quick" if quick else "full"), run_sizes)


def _call(fn: Callable[..., Any], kwargs: Mapping[str, Any]) -> Any:
    return fn(**kwargs)


def _run_tasks(tasks: list[tuple[str, Task]], workers: int | None, echo: Callable[[str], Any],
               backend: str, address: str | None) -> dict[tuple[Any, ...], Any]:
    """Run every task (longest first) through :func:`conjugation_env.parallel.run_tasks`
    (``workers`` at a time, on ``backend``); return ``{(experiment, *key): result}``;
    raise ``RuntimeError`` naming the first simulation that failed (after the others
    have finished)."""
    from ..parallel import run_tasks

    order = sorted(tasks, key=lambda t: -t[1].seconds)
    results: dict[tuple[Any, ...], Any] = {}
    errors: list[str] = []
    total, done, step = len(order), 0, max(1, len(order) // 10)
    t0 = time.perf_counter()
    for oc in run_tasks(_call, [{"fn": t.fn, "kwargs": dict(t.kwargs)} for _, t in order],
                        backend=backend, workers=workers, address=address):
        name, task = order[oc.index]
        key = (name, *task.key)
        if oc.ok:
            results[key] = oc.value
        else:
            errors.append(f"simulation {key} failed: {oc.error}\n{oc.traceback}")
        done += 1
        if done % step == 0 or done == total:
            echo(f"  {done}/{total} simulations ({time.perf_counter() - t0:.0f} s)")
    if errors:
        raise RuntimeError(f"{len(errors)} of {total} validation simulations failed; "
                           f"the first: {errors[0]}")
    return results


def _evaluate(plan: Plan, results: Mapping[tuple[Any, ...], Any], out: Path
              ) -> tuple[list[dict[str, Any]], list[str]]:
    """Every experiment's rows and measurement notes, in run order; an experiment
    whose rows lack :data:`ROW_KEYS` or carry an id it did not declare is an error."""
    rows: list[dict[str, Any]] = []
    notes: list[str] = []
    with warnings.catch_warnings():  # empty slices in degenerate (tiny) runs give NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        for e in plan.experiments():
            own = {k[1:]: v for k, v in results.items() if k[0] == e.name}
            evaluation = e.evaluate(plan.sizes[e.name], own, out)
            for r in evaluation.rows:
                if tuple(r) != ROW_KEYS or r["id"] not in e.ids:
                    raise ValueError(f"experiment {e.name!r}: row {r.get('id')!r} with keys "
                                     f"{tuple(r)}: expected the keys {ROW_KEYS} and an id "
                                     f"among {e.ids}")
            rows += evaluation.rows
            notes += evaluation.notes
    return rows, notes


def _parameter_notes(plan: Plan, seed_base: int) -> list[str]:
    return [f"Run `{plan.name}`: seeds {seed_base} + k for replicate k (the same seeds in "
            "every condition of an experiment); one-sided tests at alpha = 0.05; every scene "
            "and its parameters as shipped unless stated.",
            *(e.describe(plan.sizes[e.name]) for e in plan.experiments())]


def run_validation(quick: bool, out: Path, seed_base: int = 1000,
                   echo: Callable[[str], Any] = print, *, workers: int | None = None,
                   backend: str = "process", address: str | None = None,
                   experiments: Iterable[str] | None = None,
                   sizes: Mapping[str, Mapping[str, Any]] | None = None
                   ) -> list[dict[str, Any]]:
    """Run the validation experiments; write figures, ``summary.csv``,
    ``summary.md`` and ``results.json`` under ``out``; print the table with
    ``echo``; return the result rows (dicts with :data:`ROW_KEYS`).

    ``quick``: every experiment's quick sizes instead of its full ones;
    ``experiments``: the names to run (default: all registered); ``sizes``:
    per-experiment overrides of its sizes (see :func:`make_plan`).
    ``workers``, ``backend``, ``address``: where the simulations run (see
    :func:`conjugation_env.parallel.run_tasks`; default: two local processes;
    on a Ray cluster without ``workers``, as many as it has CPUs); the results
    do not depend on them.
    """
    plan = make_plan(quick, experiments, sizes)
    n_workers = DEFAULT_WORKERS if workers is None else int(workers)  # run_tasks checks it
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    tasks = plan.tasks(seed_base)
    est = plan.estimate_seconds(n_workers, seed_base)
    echo(f"validation ({plan.name}): {len(tasks)} simulations on {n_workers} "
         f"{backend} worker(s), "
         f"estimated {est / 60:.1f} min on an idle 2-core machine; output in {out}")
    pool = None if (backend == "ray" and address and workers is None) else n_workers
    results = _run_tasks(tasks, pool, echo, backend, address)
    rows, notes = _evaluate(plan, results, out)
    elapsed = time.perf_counter() - t0
    write_summary(out, rows, plan.name, _parameter_notes(plan, seed_base), notes, elapsed)
    config = {"name": plan.name, "workers": n_workers, "experiments": list(plan.sizes),
              "sizes": {name: dataclasses.asdict(s) for name, s in plan.sizes.items()}}
    write_results(out, {"config": config, "seed_base": seed_base, "elapsed_s": elapsed,
                        "rows": rows, "results": [{"key": list(k), **v} for k, v in sorted(
                            results.items(), key=lambda kv: str(kv[0]))]})
    echo_table(rows, echo)
    echo(f"{sum(r['result'] == 'PASS' for r in rows)} PASS, "
         f"{sum(r['result'] == 'FAIL' for r in rows)} FAIL in {elapsed:.0f} s "
         f"(estimate was {est:.0f} s); summary in {out / 'summary.md'}")
    return rows
