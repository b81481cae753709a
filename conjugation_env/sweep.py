"""Sweeps: scenes x parameter grids x protocols x seeds, one results table.

``conjugation-env sweep SPEC [--out DIR] [--backend process|ray] [--workers N]
[--address ADDR]`` reads a sweep spec (TOML or YAML, data only), runs every
combination as one simulation (:func:`simulate`) on a process pool or on Ray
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

A run's **key** is a stable hash (SHA-256, 16 hex digits) of its inputs: the
scene name and the content of its scene file, the protocol, the seed, the
minutes, the mix times and the typed parameter overrides.  Changing any of
them (or editing the scene file) makes a new run; anything else (the order of
the spec, the backend, the worker count) does not.  The same inputs give the
same metrics on any backend (the simulator is deterministic per seed); only
``wall_seconds`` and ``host`` differ.

Spec format (TOML shown; YAML takes the same keys)::

    name = "mixing_protocols"          # default: the file's stem
    description = "..."                # optional
    scenes = ["mixing:1x3", "mixing:1x2"]   # shipped names, NAME:VARIANT or files
    seeds = { start = 1000, count = 15 }    # or a list: [0, 1, 2]
    minutes = 560                      # simulated minutes (default: each scene's own)

    [parameters]                       # fixed overrides for every run
    c_time = 10

    [grid]                             # one run per combination of these lists
    p_d = [0.001, 0.002]

    [protocols.untouched]              # named protocols (default: one, "scene")
    [protocols.mixed]
    mix_at = [420]                     # mixing events (minutes), added to the scene's
    parameters = { flow_strength = 20 }   # optional overrides for this protocol

A scene file path is read relative to the spec's folder.  Every key, value and
combination is checked before anything runs; a bad one raises
:class:`SweepError` naming the key (``grid.p_d[1]: ...``).
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import os
import sys
import time
import tomllib
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import yaml

from . import __version__
from .parallel import Outcome, run_tasks
from .sim.io import atomic_path, atomic_write_text
from .sim.params import ParameterError, Parameters
from .sim.scene import Scene, SceneError, load_scene

__all__ = ["SweepError", "SweepSpec", "Run", "SweepResult", "load_spec", "spec_from_mapping",
           "simulate", "run_sweep", "read_journal", "INPUT_COLUMNS", "FORMATS",
           "DEFAULT_PROTOCOL"]

#: Input columns every row starts with (then the parameters the spec sets).
INPUT_COLUMNS = ("key", "scene", "protocol", "seed", "minutes", "mix_at")
#: Table formats written by :func:`run_sweep`.
FORMATS = ("csv", "parquet", "both")
#: The protocol name used when the spec has no ``protocols`` table.
DEFAULT_PROTOCOL = "scene"
_TOP_KEYS = {"name", "description", "scenes", "seeds", "minutes", "parameters", "grid",
             "protocols"}
_PROTOCOL_KEYS = {"mix_at", "parameters"}


class SweepError(ValueError):
    """A sweep spec was refused; the message names the key and what is accepted."""


@dataclass(frozen=True)
class Run:
    """One simulation of a sweep (see :func:`simulate`)."""

    index: int
    key: str
    scene: str
    protocol: str
    seed: int
    minutes: float
    mix_at: tuple[float, ...]
    #: Every override (fixed, grid, protocol), typed as :class:`Parameters` holds them.
    overrides: Mapping[str, Any]

    def inputs(self) -> dict[str, Any]:
        """The run's input columns."""
        return {"key": self.key, "scene": self.scene, "protocol": self.protocol,
                "seed": self.seed, "minutes": self.minutes,
                "mix_at": ";".join(f"{m:g}" for m in self.mix_at), **self.overrides}


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: its runs in spec order and the scenes they use."""

    name: str
    description: str
    runs: tuple[Run, ...]
    scenes: Mapping[str, Scene] = field(repr=False)
    parameters: Mapping[str, Parameters] = field(repr=False)  # by run key
    source: Mapping[str, Any] = field(repr=False, default_factory=dict)
    parameter_columns: tuple[str, ...] = ()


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
# The spec
# ==========================================================================
def _err(label: str, where: str, msg: str) -> SweepError:
    return SweepError(f"sweep spec {label}: {where}: {msg}")


def _finite(label: str, where: str, v: Any, *, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (
            v <= 0 if positive else v < 0):
        raise _err(label, where, f"{v!r}: expected a finite number {'>' if positive else '>='} 0")
    return float(v)


def _seeds(label: str, v: Any) -> list[int]:
    def seed(where: str, s: Any) -> int:
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise _err(label, where, f"{s!r}: expected an integer >= 0")
        return s

    if isinstance(v, Mapping):
        extra = set(v) - {"start", "count"}
        if extra or "count" not in v:
            raise _err(label, "seeds", "expected a list of integers or a table "
                       "{start = S, count = N}" + (f" (unknown key {sorted(extra)[0]!r})"
                                                   if extra else " (count missing)"))
        start = seed("seeds.start", v.get("start", 0))
        count = v["count"]
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise _err(label, "seeds.count", f"{count!r}: expected an integer >= 1")
        return list(range(start, start + count))
    if not isinstance(v, list) or not v:
        raise _err(label, "seeds", f"{v!r}: expected a non-empty list of integers >= 0 or a "
                   "table {start = S, count = N}")
    out = [seed(f"seeds[{i}]", s) for i, s in enumerate(v)]
    if len(set(out)) != len(out):
        dup = next(s for s in out if out.count(s) > 1)
        raise _err(label, "seeds", f"seed {dup} is listed twice")
    return out


def _param_table(label: str, where: str, v: Any) -> dict[str, Any]:
    if not isinstance(v, Mapping):
        raise _err(label, where, f"expected a table of parameter = value, got {v!r}")
    for name, value in v.items():
        try:
            Parameters.from_mapping({name: value})
        except ParameterError as e:
            raise _err(label, f"{where}.{name}", str(e)) from None
    return dict(v)


def _scene_digest(scene: Scene) -> str:
    text = json.dumps(scene.source, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _run_key(scene: str, digest: str, protocol: str, seed: int, minutes: float,
             mix_at: Sequence[float], overrides: Mapping[str, Any]) -> str:
    text = json.dumps({"scene": scene, "scene_source": digest, "protocol": protocol,
                       "seed": seed, "minutes": minutes, "mix_at": list(mix_at),
                       "parameters": dict(overrides)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def spec_from_mapping(data: Any, label: str = "<spec>", base_dir: str | Path | None = None
                      ) -> SweepSpec:
    """Validate a parsed sweep spec (see the module docstring); raise :class:`SweepError`."""
    if not isinstance(data, Mapping):
        raise _err(label, "top level", "expected a table")
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise _err(label, repr(sorted(unknown)[0]),
                   f"unknown key; accepted: {', '.join(sorted(_TOP_KEYS))}")
    name = data.get("name", Path(label).stem if label != "<spec>" else "sweep")
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise _err(label, "name", f"{name!r}: expected a non-empty name usable as a folder")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise _err(label, "description", f"{description!r}: expected a string")

    if "scenes" not in data:
        raise _err(label, "scenes", "missing: give a list of scenes, e.g. scenes = [\"plain\"]")
    raw_scenes = data["scenes"]
    if isinstance(raw_scenes, str):
        raw_scenes = [raw_scenes]
    if not isinstance(raw_scenes, list) or not raw_scenes:
        raise _err(label, "scenes", f"{raw_scenes!r}: expected a non-empty list of scene names "
                   "or files")
    base = Path(base_dir) if base_dir is not None else None
    scenes: dict[str, Scene] = {}
    for i, s in enumerate(raw_scenes):
        if not isinstance(s, str) or not s:
            raise _err(label, f"scenes[{i}]", f"{s!r}: expected a scene name or file")
        if s in scenes:
            raise _err(label, f"scenes[{i}]", f"{s!r} is listed twice")
        spec = s  # a shipped name, NAME:VARIANT, or a file (relative to the spec's folder)
        if base is not None and not Path(s).is_absolute() and (
                (base / s).exists() or (base / s.rsplit(":", 1)[0]).exists()):
            spec = str(base / s)
        try:
            scenes[s] = load_scene(spec)
        except SceneError as e:
            raise _err(label, f"scenes[{i}]", str(e)) from None

    if "seeds" not in data:
        raise _err(label, "seeds", "missing: give a list, e.g. seeds = [0, 1, 2], or "
                   "seeds = {start = 1000, count = 15}")
    seeds = _seeds(label, data["seeds"])
    minutes = (None if data.get("minutes") is None
               else _finite(label, "minutes", data["minutes"], positive=True))
    fixed = _param_table(label, "parameters", data.get("parameters", {}))

    grid_raw = data.get("grid", {})
    if not isinstance(grid_raw, Mapping):
        raise _err(label, "grid", f"expected a table of parameter = [values], got {grid_raw!r}")
    grid: dict[str, list[Any]] = {}
    for pname, values in grid_raw.items():
        where = f"grid.{pname}"
        if pname in fixed:
            raise _err(label, where, "also set in [parameters]; set it in one place")
        if not isinstance(values, list) or not values:
            raise _err(label, where, f"{values!r}: expected a non-empty list of values")
        for j, v in enumerate(values):
            try:
                Parameters.from_mapping({pname: v})
            except ParameterError as e:
                raise _err(label, f"{where}[{j}]", str(e)) from None
        grid[pname] = values

    protocols_raw = data.get("protocols", {DEFAULT_PROTOCOL: {}})
    if not isinstance(protocols_raw, Mapping) or not protocols_raw:
        raise _err(label, "protocols", "expected a table of named protocols, e.g. "
                   "[protocols.mixed] mix_at = [420]")
    protocols: dict[str, tuple[tuple[float, ...], dict[str, Any]]] = {}
    for pname, proto in protocols_raw.items():
        where = f"protocols.{pname}"
        if proto is None:
            proto = {}
        if not isinstance(proto, Mapping):
            raise _err(label, where, f"expected a table with keys "
                       f"{', '.join(sorted(_PROTOCOL_KEYS))}, got {proto!r}")
        extra = set(proto) - _PROTOCOL_KEYS
        if extra:
            raise _err(label, f"{where}.{sorted(extra)[0]}",
                       f"unknown key; accepted: {', '.join(sorted(_PROTOCOL_KEYS))}")
        mix = proto.get("mix_at", [])
        if not isinstance(mix, list):
            mix = [mix]
        mix_at = tuple(sorted({_finite(label, f"{where}.mix_at[{k}]", m)
                               for k, m in enumerate(mix)}))
        pp = _param_table(label, f"{where}.parameters", proto.get("parameters", {}))
        for q in pp:
            if q in fixed or q in grid:
                raise _err(label, f"{where}.parameters.{q}",
                           f"also set in [{'parameters' if q in fixed else 'grid'}]; "
                           "set it in one place")
        protocols[str(pname)] = (mix_at, pp)

    runs: list[Run] = []
    params_by_key: dict[str, Parameters] = {}
    columns: dict[str, None] = dict.fromkeys(fixed)
    columns.update(dict.fromkeys(grid))
    for _, (_, pp) in protocols.items():
        columns.update(dict.fromkeys(pp))
    names = list(grid)
    for scene_name, scene in scenes.items():
        run_minutes = scene.minutes if minutes is None else minutes
        digest = _scene_digest(scene)
        for combo in itertools.product(*(grid[n] for n in names)):
            point = dict(zip(names, combo, strict=True))
            for proto_name, (mix_at, pp) in protocols.items():
                over = {**fixed, **point, **pp}
                try:
                    params = scene.build_parameters(over)
                except (ParameterError, SceneError) as e:
                    at = ", ".join(f"{k}={v!r}" for k, v in point.items()) or "no grid point"
                    raise _err(label, f"scene {scene_name!r}, protocol {proto_name!r}, {at}",
                               str(e)) from None
                for m in mix_at:
                    if params.minutes_to_iterations(m) >= params.minutes_to_iterations(
                            run_minutes):
                        raise _err(label, f"protocols.{proto_name}.mix_at",
                                   f"{m:g} min is not before the end of the run "
                                   f"({run_minutes:g} min, scene {scene_name!r})")
                typed = {k: getattr(params, k) for k in over}
                for seed in seeds:
                    key = _run_key(scene_name, digest, proto_name, seed, run_minutes, mix_at,
                                   typed)
                    runs.append(Run(index=len(runs), key=key, scene=scene_name,
                                    protocol=proto_name, seed=seed, minutes=run_minutes,
                                    mix_at=mix_at, overrides=typed))
                    params_by_key[key] = params
    keys = [r.key for r in runs]
    if len(set(keys)) != len(keys):  # pragma: no cover - distinct inputs, distinct keys
        raise _err(label, "runs", "two runs have the same inputs")
    return SweepSpec(name=name, description=description, runs=tuple(runs), scenes=scenes,
                     parameters=params_by_key, source=dict(data),
                     parameter_columns=tuple(columns))


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a sweep spec file (``.toml``, ``.yaml`` or ``.yml``)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise SweepError(f"sweep spec {path}: cannot be read: {e}") from None
    suffix = path.suffix.lower()
    try:
        if suffix == ".toml":
            data = tomllib.loads(text)
        elif suffix in (".yaml", ".yml"):
            data = yaml.safe_load(text)
        else:
            raise SweepError(f"sweep spec {path}: unknown format {suffix!r} "
                             "(use .toml, .yaml or .yml)")
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as e:
        raise SweepError(f"sweep spec {path}: malformed {suffix[1:].upper()}: {e}") from None
    return spec_from_mapping(data, label=str(path), base_dir=path.parent)


# ==========================================================================
# One run
# ==========================================================================
def _py(v: Any) -> Any:
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):
        return v.item()
    return v


def simulate(scene: Scene, params: Parameters, seed: int, minutes: float,
             mix_at: Sequence[float] = ()) -> dict[str, Any]:
    """Run ``scene`` with ``params`` and ``seed`` for ``minutes`` simulated minutes (mixing
    at each of ``mix_at``, on top of the scene's own), and return its final metrics:
    :func:`~conjugation_env.sim.metrics.sample_metrics` of the last state (``minutes``
    renamed ``sim_minutes``), ``mixes``, the ledger counts (``ledger_created``,
    ``ledger_alive``, ``ledger_divided``, ``ledger_washed_out``) and ``substeps``."""
    from .sim.metrics import sample_metrics
    from .sim.simulator import Simulator

    sim = Simulator(scene, params, seed=seed)
    for m in mix_at:
        sim.schedule_mix(m)
    sim.run(params.minutes_to_iterations(minutes))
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
    if fmt not in FORMATS:
        raise SweepError(f"format={fmt!r}: expected one of {', '.join(FORMATS)}")
    if fmt != "csv":
        try:
            import pyarrow.parquet  # noqa: F401
        except ImportError:
            raise SweepError(f"format={fmt!r} needs pyarrow (pip install pyarrow); "
                             "or use --format csv") from None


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
    atomic_write_text(out / "spec.json", json.dumps(
        {"name": spec.name, "description": spec.description, "runs": len(spec.runs),
         "version": __version__, "spec": spec.source}, indent=2, default=str) + "\n")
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

    def table() -> list[Path]:
        rows = [_row(r, done.get(r.key)) for r in spec.runs]
        return _write_tables(spec, rows, out, fmt)

    t0 = time.perf_counter()
    tasks = [{"scene": spec.scenes[r.scene], "params": spec.parameters[r.key], "seed": r.seed,
              "minutes": r.minutes, "mix_at": r.mix_at} for r in todo]
    from tqdm import tqdm

    bar = tqdm(total=len(spec.runs), initial=skipped, unit="run", desc=spec.name,
               disable=not progress, file=sys.stderr)
    journal = _Journal(journal_path)
    failed_now = 0
    last_table = time.monotonic()
    try:
        outcomes: Iterator[Outcome] = run_tasks(simulate, tasks, backend=backend,
                                                workers=workers, address=address)
        for oc in outcomes:
            run = todo[oc.index]
            rec = {"key": run.key, "status": "ok" if oc.ok else "failed",
                   "inputs": run.inputs(), "metrics": oc.value if oc.ok else None,
                   "error": oc.error, "traceback": oc.traceback,
                   "wall_seconds": round(oc.seconds, 4), "host": oc.host,
                   "version": __version__,
                   "finished_at": datetime.now(UTC).isoformat(timespec="seconds")}
            journal.append(rec)
            done[run.key] = rec
            if not oc.ok:
                failed_now += 1
                bar.write(f"run {run.key} ({run.scene}, {run.protocol}, seed {run.seed}) "
                          f"failed: {oc.error}")
            bar.update(1)
            bar.set_postfix(failed=failed_now, refresh=False)
            if time.monotonic() - last_table > table_every:
                table()
                last_table = time.monotonic()
    finally:
        journal.close()
        bar.close()
        tables = table()
    rows = [_row(r, done.get(r.key)) for r in spec.runs]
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
