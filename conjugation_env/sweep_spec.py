"""Sweep specs: scenes x parameter grids x protocols x seeds, checked into a list of runs.

A sweep spec is data (TOML or YAML, read by :mod:`conjugation_env.loader`);
:func:`spec_from_mapping` checks every key, value and combination before
anything runs and expands it into :class:`Run` s in spec order.
:mod:`conjugation_env.sweep` runs them.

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

A scene file path is read relative to the spec's folder.  A bad key or value
raises :class:`SweepError` naming the key (``grid.p_d[1]: ...``); numbers are
checked by :mod:`conjugation_env.checks`, parameters by
:class:`~conjugation_env.sim.params.Parameters`.

A run's **key** is a stable hash (SHA-256, 16 hex digits) of its inputs: the
scene name and the content of its scene file, the protocol, the seed, the
minutes, the mix times and the typed parameter overrides.  Changing any of
them (or editing the scene file) makes a new run; anything else (the order of
the spec, the backend, the worker count) does not.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .checks import integer, number
from .loader import load_mapping
from .runs import RunSpec
from .sim.params import ParameterError, Parameters
from .sim.scene import Scene, SceneError, load_scene

__all__ = ["SweepError", "SweepSpec", "Run", "load_spec", "spec_from_mapping",
           "INPUT_COLUMNS", "DEFAULT_PROTOCOL"]

#: Input columns every row starts with (then the parameters the spec sets).
INPUT_COLUMNS = ("key", "scene", "protocol", "seed", "minutes", "mix_at")
#: The protocol name used when the spec has no ``protocols`` table.
DEFAULT_PROTOCOL = "scene"
_TOP_KEYS = {"name", "description", "scenes", "seeds", "minutes", "parameters", "grid",
             "protocols"}
_PROTOCOL_KEYS = {"mix_at", "parameters"}

#: A protocol: its mixing times (simulated minutes) and its parameter overrides.
Protocol = tuple[tuple[float, ...], dict[str, Any]]


class SweepError(ValueError):
    """A sweep spec was refused; the message names the key and what is accepted."""


@dataclass(frozen=True)
class Run:
    """One simulation of a sweep (see :func:`conjugation_env.sweep.simulate`)."""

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

    def run_spec(self, run: Run) -> RunSpec:
        """``run`` as the run service simulates it (:class:`~conjugation_env.runs.RunSpec`)."""
        return RunSpec(self.scenes[run.scene], run.overrides, seed=run.seed,
                       minutes=run.minutes, mix_at=run.mix_at)


# --------------------------------------------------------------------------
# checks of single keys
def _err(label: str, where: str, msg: str) -> SweepError:
    return SweepError(f"sweep spec {label}: {where}: {msg}")


def _number(label: str, where: str, v: Any, **bounds: Any) -> float:
    """Key ``where`` as a finite number in ``bounds`` (:func:`conjugation_env.checks.number`)."""
    return number(where, v, context=f"sweep spec {label}", error=SweepError, **bounds)


def _seed(label: str, where: str, v: Any, lo: int = 0) -> int:
    """Key ``where`` as an integer >= ``lo``."""
    return integer(where, v, lo=lo, context=f"sweep spec {label}", error=SweepError)


def _seeds(label: str, v: Any) -> list[int]:
    """The seeds: a list of distinct integers >= 0, or a table ``{start, count}``."""
    if isinstance(v, Mapping):
        extra = set(v) - {"start", "count"}
        if extra or "count" not in v:
            raise _err(label, "seeds", "expected a list of integers or a table "
                       "{start = S, count = N}" + (f" (unknown key {sorted(extra)[0]!r})"
                                                   if extra else " (count missing)"))
        start = _seed(label, "seeds.start", v.get("start", 0))
        return list(range(start, start + _seed(label, "seeds.count", v["count"], lo=1)))
    if not isinstance(v, list) or not v:
        raise _err(label, "seeds", f"{v!r}: expected a non-empty list of integers >= 0 or a "
                   "table {start = S, count = N}")
    out = [_seed(label, f"seeds[{i}]", s) for i, s in enumerate(v)]
    if len(set(out)) != len(out):
        dup = next(s for s in out if out.count(s) > 1)
        raise _err(label, "seeds", f"seed {dup} is listed twice")
    return out


def _param_table(label: str, where: str, v: Any) -> dict[str, Any]:
    """A table of parameter overrides, each checked by :class:`Parameters`."""
    if not isinstance(v, Mapping):
        raise _err(label, where, f"expected a table of parameter = value, got {v!r}")
    for name, value in v.items():
        try:
            Parameters.from_mapping({name: value})
        except ParameterError as e:
            raise _err(label, f"{where}.{name}", str(e)) from None
    return dict(v)


# --------------------------------------------------------------------------
# the spec's tables, in the order they are checked
def _identity(label: str, data: Mapping[str, Any]) -> tuple[str, str]:
    """The sweep's name (usable as a folder) and description."""
    name = data.get("name", Path(label).stem if label != "<spec>" else "sweep")
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise _err(label, "name", f"{name!r}: expected a non-empty name usable as a folder")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise _err(label, "description", f"{description!r}: expected a string")
    return name, description


def _scenes(label: str, data: Mapping[str, Any], base_dir: str | Path | None
            ) -> dict[str, Scene]:
    """The scenes by the name the spec gives them (files relative to ``base_dir``)."""
    if "scenes" not in data:
        raise _err(label, "scenes", "missing: give a list of scenes, e.g. scenes = [\"plain\"]")
    raw = data["scenes"]
    if isinstance(raw, str):
        raw = [raw]
    if not isinstance(raw, list) or not raw:
        raise _err(label, "scenes", f"{raw!r}: expected a non-empty list of scene names "
                   "or files")
    base = Path(base_dir) if base_dir is not None else None
    scenes: dict[str, Scene] = {}
    for i, s in enumerate(raw):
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
    return scenes


def _grid(label: str, raw: Any, fixed: Mapping[str, Any]) -> dict[str, list[Any]]:
    """The grid: per parameter (not also fixed) a non-empty list of checked values."""
    if not isinstance(raw, Mapping):
        raise _err(label, "grid", f"expected a table of parameter = [values], got {raw!r}")
    grid: dict[str, list[Any]] = {}
    for pname, values in raw.items():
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
    return grid


def _protocol(label: str, where: str, proto: Any, fixed: Mapping[str, Any],
              grid: Mapping[str, Any]) -> Protocol:
    """One protocol: its sorted distinct mixing times and its own parameter overrides."""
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
    mix_at = tuple(sorted({_number(label, f"{where}.mix_at[{k}]", m, lo=0,
                                   unit="simulated minutes") for k, m in enumerate(mix)}))
    pp = _param_table(label, f"{where}.parameters", proto.get("parameters", {}))
    for q in pp:
        if q in fixed or q in grid:
            raise _err(label, f"{where}.parameters.{q}",
                       f"also set in [{'parameters' if q in fixed else 'grid'}]; "
                       "set it in one place")
    return mix_at, pp


def _protocols(label: str, raw: Any, fixed: Mapping[str, Any], grid: Mapping[str, Any]
               ) -> dict[str, Protocol]:
    """The named protocols (at least one)."""
    if not isinstance(raw, Mapping) or not raw:
        raise _err(label, "protocols", "expected a table of named protocols, e.g. "
                   "[protocols.mixed] mix_at = [420]")
    return {str(pname): _protocol(label, f"protocols.{pname}", proto, fixed, grid)
            for pname, proto in raw.items()}


# --------------------------------------------------------------------------
# the runs
def _scene_digest(scene: Scene) -> str:
    text = json.dumps(scene.source, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _run_key(scene: str, digest: str, protocol: str, seed: int, minutes: float,
             mix_at: Sequence[float], overrides: Mapping[str, Any]) -> str:
    text = json.dumps({"scene": scene, "scene_source": digest, "protocol": protocol,
                       "seed": seed, "minutes": minutes, "mix_at": list(mix_at),
                       "parameters": dict(overrides)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _run_parameters(label: str, scene_name: str, scene: Scene, proto_name: str,
                    point: Mapping[str, Any], over: Mapping[str, Any],
                    mix_at: Sequence[float], run_minutes: float) -> Parameters:
    """The parameters of one combination (the scene's, then ``over``); every mix
    before the end of the run."""
    try:
        params = scene.build_parameters(over)
    except (ParameterError, SceneError) as e:
        at = ", ".join(f"{k}={v!r}" for k, v in point.items()) or "no grid point"
        raise _err(label, f"scene {scene_name!r}, protocol {proto_name!r}, {at}",
                   str(e)) from None
    for m in mix_at:
        if params.minutes_to_iterations(m) >= params.minutes_to_iterations(run_minutes):
            raise _err(label, f"protocols.{proto_name}.mix_at",
                       f"{m:g} min is not before the end of the run "
                       f"({run_minutes:g} min, scene {scene_name!r})")
    return params


def _runs(label: str, scenes: Mapping[str, Scene], seeds: Sequence[int],
          minutes: float | None, fixed: Mapping[str, Any], grid: Mapping[str, list[Any]],
          protocols: Mapping[str, Protocol]) -> tuple[list[Run], dict[str, Parameters]]:
    """Every run in spec order (scene, grid point, protocol, seed) and its parameters
    by run key."""
    runs: list[Run] = []
    params_by_key: dict[str, Parameters] = {}
    names = list(grid)
    for scene_name, scene in scenes.items():
        run_minutes = scene.minutes if minutes is None else minutes
        digest = _scene_digest(scene)
        for combo in itertools.product(*(grid[n] for n in names)):
            point = dict(zip(names, combo, strict=True))
            for proto_name, (mix_at, pp) in protocols.items():
                over = {**fixed, **point, **pp}
                params = _run_parameters(label, scene_name, scene, proto_name, point, over,
                                         mix_at, run_minutes)
                # typed as Parameters holds them ("accuracy" names a preset, not a field)
                typed = {k: (v if k == "accuracy" else getattr(params, k))
                         for k, v in over.items()}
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
    return runs, params_by_key


def spec_from_mapping(data: Any, label: str = "<spec>", base_dir: str | Path | None = None
                      ) -> SweepSpec:
    """Validate a parsed sweep spec (see the module docstring); raise :class:`SweepError`."""
    if not isinstance(data, Mapping):
        raise _err(label, "top level", "expected a table")
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise _err(label, repr(sorted(unknown)[0]),
                   f"unknown key; accepted: {', '.join(sorted(_TOP_KEYS))}")
    name, description = _identity(label, data)
    scenes = _scenes(label, data, base_dir)
    if "seeds" not in data:
        raise _err(label, "seeds", "missing: give a list, e.g. seeds = [0, 1, 2], or "
                   "seeds = {start = 1000, count = 15}")
    seeds = _seeds(label, data["seeds"])
    minutes = (None if data.get("minutes") is None
               else _number(label, "minutes", data["minutes"], lo=0, lo_open=True,
                            unit="simulated minutes"))
    fixed = _param_table(label, "parameters", data.get("parameters", {}))
    grid = _grid(label, data.get("grid", {}), fixed)
    protocols = _protocols(label, data.get("protocols", {DEFAULT_PROTOCOL: {}}), fixed, grid)
    runs, params_by_key = _runs(label, scenes, seeds, minutes, fixed, grid, protocols)
    columns: dict[str, None] = dict.fromkeys(fixed)
    columns.update(dict.fromkeys(grid))
    for _, pp in protocols.values():
        columns.update(dict.fromkeys(pp))
    return SweepSpec(name=name, description=description, runs=tuple(runs), scenes=scenes,
                     parameters=params_by_key, source=dict(data),
                     parameter_columns=tuple(columns))


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a sweep spec file (``.toml``, ``.yaml`` or ``.yml``)."""
    path = Path(path)
    data = load_mapping(path, "sweep spec", SweepError)
    return spec_from_mapping(data, label=str(path), base_dir=path.parent)
