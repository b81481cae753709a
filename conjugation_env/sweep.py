"""Sweeps: scenes x parameter grids x protocols x seeds, one results table.

``conjugation-env sweep SPEC [--out DIR] [--backend process|ray] [--workers N]
[--address ADDR]`` reads a sweep spec (TOML or YAML, data only; the format
and its checks are in :mod:`conjugation_env.sweep_spec`), runs every
combination as one simulation (:func:`simulate`, through the run service
:mod:`conjugation_env.runs`) on a process pool or on Ray
(:mod:`conjugation_env.parallel`), and writes, under ``DIR`` (default
``runs/sweep/NAME``):

``runs.jsonl``
    The journal: one JSON line per finished run (``ok`` or ``failed``), appended
    and flushed to disk as each run finishes.  It is the record of what is
    done: an interrupted sweep loses no finished run, and the same command
    again runs only what is missing (and, by default, what failed).
``results.csv`` (and/or ``results.parquet``, which needs pyarrow)
    One row per run of the spec, in spec order: the run's inputs (``key``,
    ``scene``, ``protocol``, ``seed``, ``minutes``, ``mix_at``, every
    parameter the spec sets), ``status``, its final metrics (counts by role
    and strain, ``Y``, conjugations, washed out, density, ordering, overlap,
    mixing indices: :func:`conjugation_env.sim.metrics.sample_metrics` at the
    end, plus the ledger counts and the number of mixes), ``wall_seconds``,
    ``host`` and ``error`` (empty unless the run failed).  Rewritten
    atomically from the journal as runs finish.
``spec.json``
    The spec as read, and the run count.

A run is known by its **key**, a stable hash of its inputs (see
:mod:`conjugation_env.sweep_spec`).  The same inputs give the same metrics on
any backend (the simulator is deterministic per seed); only ``wall_seconds``
and ``host`` differ.
"""

from __future__ import annotations

import csv
import io
import json
import os
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from . import __version__
from .checks import choice
from .parallel import Outcome, run_tasks
from .runs import RunSpec
from .runs import run as run_simulation
from .sim.io import atomic_path, atomic_write_text
from .sweep_spec import (
    DEFAULT_PROTOCOL,
    INPUT_COLUMNS,
    Run,
    SweepError,
    SweepSpec,
    load_spec,
    spec_from_mapping,
)

__all__ = ["SweepError", "SweepSpec", "Run", "SweepResult", "load_spec", "spec_from_mapping",
           "simulate", "run_sweep", "read_journal", "INPUT_COLUMNS", "FORMATS",
           "DEFAULT_PROTOCOL"]

#: Table formats written by :func:`run_sweep`.
FORMATS = ("csv", "parquet", "both")


@dataclass
class SweepResult:
    """What :func:`run_sweep` did: rows of the table (spec order), run counts, paths."""

    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    failed: list[dict[str, Any]]
    out: Path
    tables: list[Path]
    wall_seconds: float


# ==========================================================================
# One run
# ==========================================================================
def _py(v: Any) -> Any:
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):
        return v.item()
    return v


def simulate(run_spec: RunSpec) -> dict[str, Any]:
    """Run ``run_spec`` (:meth:`SweepSpec.run_spec` of a sweep's run) through the run
    service and return its final metrics:
    :func:`~conjugation_env.sim.metrics.sample_metrics` of the last state (``minutes``
    renamed ``sim_minutes``), ``mixes``, the ledger counts (``ledger_created``,
    ``ledger_alive``, ``ledger_divided``, ``ledger_washed_out``) and ``substeps``."""
    from .sim.metrics import sample_metrics

    sim = run_simulation(run_spec)
    row = {("sim_minutes" if k == "minutes" else k): _py(v)
           for k, v in sample_metrics(sim).items()}
    row["mixes"] = int(sim.mixes)
    row.update({f"ledger_{k}": int(v) for k, v in sim.ledger.counts().items()})
    row["substeps"] = int(sim.substeps_taken)
    return row


# ==========================================================================
# Journal and table
# ==========================================================================
def read_journal(path: str | Path) -> dict[str, dict[str, Any]]:
    """The latest record per run key in a ``runs.jsonl`` journal ({} if absent).

    A torn last line (the process died while writing it) is ignored; a
    malformed line elsewhere raises :class:`SweepError`.
    """
    path = Path(path)
    if not path.exists():
        return {}
    records: dict[str, dict[str, Any]] = {}
    lines = path.read_text(encoding="utf-8").split("\n")
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            key = rec["key"]
        except (json.JSONDecodeError, KeyError, TypeError):
            if i == len(lines) - 1:  # no newline after it: an interrupted write
                continue
            raise SweepError(f"{path}: line {i + 1} is not a run record; "
                             "move the file away to start afresh") from None
        records[key] = rec
    return records


class _Journal:
    """Append-only ``runs.jsonl``: each record is one line, flushed and fsynced."""

    def __init__(self, path: Path) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.exists() and path.stat().st_size:  # drop a torn last line before appending
            with open(path, "rb+") as f:
                data = f.read()
                if not data.endswith(b"\n"):
                    f.truncate(data.rfind(b"\n") + 1)
        self._f = open(path, "a", encoding="utf-8")  # noqa: SIM115 - closed in close()

    def append(self, record: Mapping[str, Any]) -> None:
        self._f.write(json.dumps(record, sort_keys=False) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()


def _row(run: Run, rec: Mapping[str, Any] | None) -> dict[str, Any]:
    row = run.inputs()
    if rec is None:
        row["status"] = "pending"
        return row
    row["status"] = rec["status"]
    row.update(rec.get("metrics") or {})
    row["wall_seconds"] = rec.get("wall_seconds")
    row["host"] = rec.get("host")
    row["error"] = rec.get("error")
    return row


def _columns(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> list[str]:
    head = [*INPUT_COLUMNS, *spec.parameter_columns, "status"]
    tail = ["wall_seconds", "host", "error"]
    cols = dict.fromkeys(head)
    for r in rows:
        cols.update(dict.fromkeys(k for k in r if k not in cols and k not in tail))
    return [*cols, *tail]


def _write_tables(spec: SweepSpec, rows: list[dict[str, Any]], out: Path, fmt: str
                  ) -> list[Path]:
    cols = _columns(spec, rows)
    paths = []
    if fmt in ("csv", "both"):
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=cols, restval="", lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})
        paths.append(atomic_write_text(out / "results.csv", buf.getvalue()))
    if fmt in ("parquet", "both"):
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist([{k: r.get(k) for k in cols} for r in rows])
        with atomic_path(out / "results.parquet") as tmp:
            pq.write_table(table, tmp)
        paths.append(out / "results.parquet")
    return paths


# ==========================================================================
# The sweep
# ==========================================================================
def _check_format(fmt: str) -> None:
    choice("format", fmt, FORMATS, error=SweepError)
    if fmt != "csv":
        try:
            import pyarrow.parquet  # noqa: F401
        except ImportError:
            raise SweepError(f"format={fmt!r} needs pyarrow (pip install pyarrow); "
                             "or use --format csv") from None


def _write_spec_json(spec: SweepSpec, out: Path) -> None:
    atomic_write_text(out / "spec.json", json.dumps(
        {"name": spec.name, "description": spec.description, "runs": len(spec.runs),
         "version": __version__, "spec": spec.source}, indent=2, default=str) + "\n")


def _table(spec: SweepSpec, done: Mapping[str, Mapping[str, Any]], out: Path, fmt: str
           ) -> tuple[list[dict[str, Any]], list[Path]]:
    """Write the table of every run of ``spec`` from the journal records ``done``;
    return its rows and the paths written."""
    rows = [_row(r, done.get(r.key)) for r in spec.runs]
    return rows, _write_tables(spec, rows, out, fmt)


def _record(run: Run, oc: Outcome) -> dict[str, Any]:
    """The journal record of a finished run."""
    return {"key": run.key, "status": "ok" if oc.ok else "failed",
            "inputs": run.inputs(), "metrics": oc.value if oc.ok else None,
            "error": oc.error, "traceback": oc.traceback,
            "wall_seconds": round(oc.seconds, 4), "host": oc.host,
            "version": __version__,
            "finished_at": datetime.now(UTC).isoformat(timespec="seconds")}


def _run_missing(spec: SweepSpec, todo: Sequence[Run], done: dict[str, dict[str, Any]],
                 out: Path, fmt: str, *, backend: str, workers: int | None,
                 address: str | None, progress: bool, table_every: float
                 ) -> tuple[list[dict[str, Any]], list[Path]]:
    """Run ``todo``, journal each run as it finishes (and add it to ``done``), rewrite
    the table every ``table_every`` seconds and at the end (also when interrupted);
    return the final table's rows and paths."""
    from tqdm import tqdm

    tasks = [{"run_spec": spec.run_spec(r)} for r in todo]
    bar = tqdm(total=len(spec.runs), initial=len(spec.runs) - len(todo), unit="run",
               desc=spec.name, disable=not progress, file=sys.stderr)
    journal = _Journal(out / "runs.jsonl")
    failed_now = 0
    last_table = time.monotonic()
    try:
        outcomes: Iterator[Outcome] = run_tasks(simulate, tasks, backend=backend,
                                                workers=workers, address=address)
        for oc in outcomes:
            run = todo[oc.index]
            rec = _record(run, oc)
            journal.append(rec)
            done[run.key] = rec
            if not oc.ok:
                failed_now += 1
                bar.write(f"run {run.key} ({run.scene}, {run.protocol}, seed {run.seed}) "
                          f"failed: {oc.error}")
            bar.update(1)
            bar.set_postfix(failed=failed_now, refresh=False)
            if time.monotonic() - last_table > table_every:
                _table(spec, done, out, fmt)
                last_table = time.monotonic()
    finally:
        journal.close()
        bar.close()
        rows, tables = _table(spec, done, out, fmt)
    return rows, tables


def run_sweep(spec: SweepSpec | str | Path, out: str | Path | None = None, *,
              backend: str = "process", workers: int | None = None,
              address: str | None = None, fmt: str = "csv", retry_failed: bool = True,
              progress: bool = True, table_every: float = 10.0,
              echo: Callable[[str], Any] | None = print) -> SweepResult:
    """Run every run of ``spec`` not already in ``out/runs.jsonl`` and write the table.

    ``retry_failed``: run again the runs whose last record failed (default);
    otherwise keep their failure.  ``table_every``: seconds between rewrites
    of the table while running (it is always written at the end, also when
    interrupted).  Returns a :class:`SweepResult`; failures are in
    ``result.failed`` (each row has its ``error``), never raised.
    """
    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    _check_format(fmt)
    out = Path(out) if out is not None else Path("runs") / "sweep" / spec.name
    out.mkdir(parents=True, exist_ok=True)
    _write_spec_json(spec, out)
    journal_path = out / "runs.jsonl"
    done = read_journal(journal_path)
    todo = [r for r in spec.runs
            if r.key not in done or (retry_failed and done[r.key]["status"] != "ok")]
    skipped = len(spec.runs) - len(todo)
    stale = len(set(done) - {r.key for r in spec.runs})
    if echo is not None:
        echo(f"sweep {spec.name}: {len(spec.runs)} runs, {skipped} already done, "
             f"{len(todo)} to run on {backend}"
             + (f" ({workers} workers)" if workers else "")
             + (f"; {stale} other records in {journal_path} left out of the table"
                if stale else ""))
    t0 = time.perf_counter()
    rows, tables = _run_missing(spec, todo, done, out, fmt, backend=backend,
                                workers=workers, address=address, progress=progress,
                                table_every=table_every)
    failed = [r for r in rows if r["status"] == "failed"]
    wall = time.perf_counter() - t0
    if echo is not None:
        echo(f"{len(todo)} runs in {wall:.1f} s, {len(failed)} failed; "
             f"table: {', '.join(str(p) for p in tables)}")
        for r in failed[:10]:
            echo(f"  failed: {r['key']} {r['scene']} {r['protocol']} seed {r['seed']}: "
                 f"{r['error']}")
    return SweepResult(rows=rows, ran=len(todo), skipped=skipped, failed=failed, out=out,
                       tables=tables, wall_seconds=wall)
