"""Declarative scenes: geometry, initial populations, effects, parameters, outputs.

A scene file is TOML (``.toml``) or YAML (``.yaml``/``.yml``, read with
``yaml.safe_load``): data only, never code.  Top-level keys:

``name``, ``description``
    Identification (``name`` defaults to the file stem).
``minutes``
    Default duration of a run (simulated minutes).
``effects``
    The effects the scene uses, from :data:`EFFECTS`.  Only those are built
    and stepped.
``domain``
    ``width``, ``height`` (lattice units; the window is ``[0, width] x [0,
    height]``), ``open``: open boundaries where cells wash out, each a side
    name (``"left"``, ``"right"``, ``"bottom"``, ``"top"``) or a table
    ``{side = "left", from = 20, to = 55}`` limiting it to a stretch of that
    side; ``axis``: the channel axis in degrees (0 = along x) for the
    ordering metrics.
``walls``
    A list of walls, each ``{a = [x, y], b = [x, y]}`` or a polyline
    ``{points = [[x, y], ...]}``, with optional ``radius`` (default 1).
``obstacles``
    A list of round columns ``{center = [x, y], radius = r}``.
``populations``
    A list of initial populations, each ``{strain, role, count, region =
    [x0, y0, x1, y1], orientation, placement, elongation}``: ``role`` is
    ``donor``/``recipient``/``transconjugant``; ``count`` defaults to the
    parameter ``number_donors`` or ``number_recipients``; ``orientation`` is
    ``"random"`` or an angle in degrees; ``placement`` is ``"random"``
    (non-overlapping random centres), ``"lattice"`` (packed rows) or
    ``"even"`` (one row through the region's centre, evenly spaced);
    ``elongation`` is ``"birth"`` or ``"random"`` (uniform over the cycle).
``parameters``
    Overrides of :class:`~conjugation_env.sim.params.Parameters`.
``monitor``
    ``region = [x0, y0, x1, y1]`` where density is measured (default: all).
``regions``
    Named rectangles ``name = [x0, y0, x1, y1]`` that analyses refer to by
    name (e.g. the traps of ``traps``); they change nothing in the model.
``program``
    Name of the intracellular program (see :mod:`programs`), needed by the
    ``program`` effect.
``flow``
    ``inlets`` and ``outlets``: stretches of sides (as in ``domain.open``)
    where fluid enters (parabolic profile, mean speed ``flow_strength``) and
    leaves; needed by the ``flow`` effect.
``mix_at``
    Simulated minutes at which the population is mixed (``Simulator.mix``).
``outputs``
    ``metrics_interval`` (simulated minutes, default 1).
``variants``
    Named partial scenes that replace top-level keys, selected as
    ``NAME:VARIANT`` (e.g. ``channel:test2``).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from .cells import DONOR, RECIPIENT, ROLE_NAMES, TRANSCONJUGANT
from .params import ParameterError, Parameters

__all__ = ["EFFECTS", "SceneError", "Wall", "Obstacle", "OpenBoundary", "FlowSpec", "Population",
           "Scene", "load_scene", "shipped_scenes", "scene_from_mapping"]

#: Effects a scene may ask for; absent ones are never built or stepped.
EFFECTS = ("growth", "division", "conjugation", "program", "washout", "flow")
SIDES = ("left", "right", "bottom", "top")
_TOP_KEYS = {"name", "description", "minutes", "effects", "domain", "walls", "obstacles", "flow",
             "mix_at",
             "populations", "parameters", "monitor", "regions", "program", "outputs",
             "variants"}


class SceneError(ValueError):
    """A scene file or mapping was refused; the message names the key and why."""


@dataclass(frozen=True)
class Wall:
    """A straight wall segment from ``a`` to ``b`` with a ``radius`` (lattice units)."""

    a: tuple[float, float]
    b: tuple[float, float]
    radius: float = 1.0


@dataclass(frozen=True)
class Obstacle:
    """A round column centred at ``center`` with ``radius`` (lattice units)."""

    center: tuple[float, float]
    radius: float


@dataclass(frozen=True)
class OpenBoundary:
    """An open stretch of one side of the window, ``[lo, hi]`` along that side."""

    side: str
    lo: float
    hi: float


@dataclass(frozen=True)
class FlowSpec:
    """Where fluid enters and leaves the domain (for the ``flow`` effect).

    ``inlets`` and ``outlets`` are stretches of the window's sides.  Fluid
    enters through the inlets with a parabolic profile whose mean speed is the
    flow strength (parameter ``flow_strength``) and leaves through the outlets
    (zero pressure); every wall, column and closed side is no-slip.
    """

    inlets: tuple[OpenBoundary, ...]
    outlets: tuple[OpenBoundary, ...]


@dataclass(frozen=True)
class Population:
    """An initial population of one strain and role."""

    strain: str
    role: int
    count: int | None
    region: tuple[float, float, float, float]
    orientation: float | None = None  # degrees; None = random
    placement: str = "random"
    elongation: str = "birth"


@dataclass(frozen=True)
class Scene:
    """A validated scene (see the module docstring for the file format)."""

    name: str
    description: str
    minutes: float
    effects: frozenset[str]
    width: float
    height: float
    open_boundaries: tuple[OpenBoundary, ...]
    axis: float
    walls: tuple[Wall, ...]
    obstacles: tuple[Obstacle, ...]
    populations: tuple[Population, ...]
    parameters: Mapping[str, Any]
    monitor_region: tuple[float, float, float, float]
    program: str | None
    metrics_interval: float
    flow: FlowSpec | None = None
    mix_at: tuple[float, ...] = ()
    #: Named rectangles (x0, y0, x1, y1) for analyses (key ``regions``).
    regions: Mapping[str, tuple[float, float, float, float]] = field(default_factory=dict)
    source: Mapping[str, Any] = field(repr=False, compare=False, default_factory=dict)

    @property
    def strains(self) -> tuple[str, ...]:
        """Strain names in order of first appearance (index = strain id)."""
        seen: dict[str, None] = {}
        for p in self.populations:
            seen.setdefault(p.strain, None)
        return tuple(seen)

    def build_parameters(self, overrides: Mapping[str, Any] | None = None) -> Parameters:
        """The scene's parameters with ``overrides`` applied on top."""
        try:
            params = Parameters.from_mapping(self.parameters)
        except ParameterError as e:
            raise SceneError(f"scene {self.name!r}: parameters: {e}") from None
        return Parameters.from_mapping(overrides or {}, base=params)


# --------------------------------------------------------------------------
def _err(scene: str, where: str, msg: str) -> SceneError:
    return SceneError(f"scene {scene!r}: {where}: {msg}")


def _number(scene: str, where: str, v: Any, *, positive: bool = False,
            nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _err(scene, where, f"expected a finite number, got {v!r}")
    if positive and v <= 0:
        raise _err(scene, where, f"expected a number > 0, got {v!r}")
    if nonneg and v < 0:
        raise _err(scene, where, f"expected a number >= 0, got {v!r}")
    return float(v)


def _point(scene: str, where: str, v: Any) -> tuple[float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise _err(scene, where, f"expected a point [x, y], got {v!r}")
    return (_number(scene, where, v[0]), _number(scene, where, v[1]))


def _table(scene: str, where: str, v: Any, allowed: set[str]) -> Mapping[str, Any]:
    if not isinstance(v, Mapping):
        raise _err(scene, where, f"expected a table, got {type(v).__name__}")
    unknown = set(v) - allowed
    if unknown:
        raise _err(scene, where, f"unknown key(s) {sorted(unknown)}; accepted: {sorted(allowed)}")
    return v


def _region(scene: str, where: str, v: Any, width: float, height: float
            ) -> tuple[float, float, float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 4:
        raise _err(scene, where, f"expected [x0, y0, x1, y1], got {v!r}")
    x0, y0, x1, y1 = (_number(scene, where, c) for c in v)
    if not (x0 < x1 and y0 < y1):
        raise _err(scene, where, f"expected x0 < x1 and y0 < y1, got {list(v)}")
    if x0 < 0 or y0 < 0 or x1 > width or y1 > height:
        raise _err(scene, where, f"region {list(v)} lies outside the domain "
                   f"[0, {width:g}] x [0, {height:g}]")
    return (x0, y0, x1, y1)


def scene_from_mapping(data: Mapping[str, Any], name: str = "scene",
                       variant: str | None = None) -> Scene:
    """Validate a parsed scene mapping (optionally applying a variant)."""
    if not isinstance(data, Mapping):
        raise SceneError(f"scene {name!r}: expected a table at the top level")
    name = str(data.get("name", name))
    _table(name, "top level", data, _TOP_KEYS)
    source = dict(data)
    if variant is not None:
        variants = data.get("variants", {})
        if not isinstance(variants, Mapping) or variant not in variants:
            known = sorted(variants) if isinstance(variants, Mapping) else []
            raise _err(name, "variants", f"no variant {variant!r}; known: {known}")
        patch = _table(name, f"variants.{variant}", variants[variant], _TOP_KEYS - {"variants"})
        source.update(patch)
        name = f"{name}:{variant}"
    data = source

    description = str(data.get("description", ""))
    minutes = _number(name, "minutes", data.get("minutes", 300), positive=True)

    effects_raw = data.get("effects", list(EFFECTS[:3]))
    if not isinstance(effects_raw, (list, tuple)):
        raise _err(name, "effects", f"expected a list drawn from {list(EFFECTS)}")
    for e in effects_raw:
        if e not in EFFECTS:
            raise _err(name, "effects", f"unknown effect {e!r}; accepted: {list(EFFECTS)}")
    effects = frozenset(effects_raw)

    dom = _table(name, "domain", data.get("domain", {}), {"width", "height", "open", "axis"})
    width = _number(name, "domain.width", dom.get("width", 1000), positive=True)
    height = _number(name, "domain.height", dom.get("height", 1000), positive=True)
    axis = _number(name, "domain.axis", dom.get("axis", 0.0))
    opens = _stretches(name, "domain.open", dom.get("open", []), width, height)
    if "washout" in effects and not opens:
        raise _err(name, "effects", "'washout' needs at least one open boundary in domain.open")

    walls: list[Wall] = []
    for i, w in enumerate(_list(name, "walls", data.get("walls", []))):
        where = f"walls[{i}]"
        w = _table(name, where, w, {"a", "b", "points", "radius"})
        radius = _number(name, where + ".radius", w.get("radius", 1.0), positive=True)
        if "points" in w:
            if "a" in w or "b" in w:
                raise _err(name, where, "give either a and b, or points, not both")
            pts = [_point(name, where + ".points", p) for p in _list(name, where + ".points",
                                                                     w["points"])]
            if len(pts) < 2:
                raise _err(name, where, "a polyline needs at least 2 points")
        else:
            if "a" not in w or "b" not in w:
                raise _err(name, where, "a wall needs a and b (or points)")
            pts = [_point(name, where + ".a", w["a"]), _point(name, where + ".b", w["b"])]
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            if math.dist(a, b) == 0:
                raise _err(name, where, f"zero-length wall segment at {list(a)}")
            walls.append(Wall(a, b, radius))

    obstacles = []
    for i, o in enumerate(_list(name, "obstacles", data.get("obstacles", []))):
        where = f"obstacles[{i}]"
        o = _table(name, where, o, {"center", "radius"})
        if "center" not in o or "radius" not in o:
            raise _err(name, where, "an obstacle needs center and radius")
        obstacles.append(Obstacle(_point(name, where + ".center", o["center"]),
                                  _number(name, where + ".radius", o["radius"], positive=True)))

    pops = []
    pop_keys = {"strain", "role", "count", "region", "orientation", "placement", "elongation"}
    for i, p in enumerate(_list(name, "populations", data.get("populations", []))):
        where = f"populations[{i}]"
        p = _table(name, where, p, pop_keys)
        role_name = p.get("role", "recipient")
        if role_name not in ROLE_NAMES:
            raise _err(name, where + ".role", f"{role_name!r} is not one of {list(ROLE_NAMES)}")
        role = ROLE_NAMES.index(role_name)
        count = p.get("count")
        if count is not None and (isinstance(count, bool) or not isinstance(count, int)
                                  or count < 0):
            raise _err(name, where + ".count", f"expected an integer >= 0, got {count!r}")
        if "region" not in p:
            raise _err(name, where, "a population needs a region [x0, y0, x1, y1]")
        region = _region(name, where + ".region", p["region"], width, height)
        orient = p.get("orientation", "random")
        orientation = None if orient == "random" else _number(name, where + ".orientation",
                                                              orient)
        placement = p.get("placement", "random")
        if placement not in ("random", "lattice", "even"):
            raise _err(name, where + ".placement",
                       f"{placement!r} is not 'random', 'lattice' or 'even'")
        elongation = p.get("elongation", "birth")
        if elongation not in ("birth", "random"):
            raise _err(name, where + ".elongation", f"{elongation!r} is not 'birth' or 'random'")
        pops.append(Population(str(p.get("strain", role_name)), role, count, region,
                               orientation, placement, elongation))
    if not pops:
        raise _err(name, "populations", "a scene needs at least one population")

    params = data.get("parameters", {})
    if not isinstance(params, Mapping):
        raise _err(name, "parameters", "expected a table of parameter overrides")
    try:
        Parameters.from_mapping(params)
    except ParameterError as e:
        raise _err(name, "parameters", str(e)) from None

    mon = _table(name, "monitor", data.get("monitor", {}), {"region"})
    monitor = (_region(name, "monitor.region", mon["region"], width, height)
               if "region" in mon else (0.0, 0.0, width, height))

    regions_raw = data.get("regions", {})
    if not isinstance(regions_raw, Mapping):
        raise _err(name, "regions", "expected a table of name = [x0, y0, x1, y1]")
    regions = {str(k): _region(name, f"regions.{k}", v, width, height)
               for k, v in regions_raw.items()}

    program = data.get("program")
    if program is not None and not isinstance(program, str):
        raise _err(name, "program", f"expected a program name, got {program!r}")
    if "program" in effects and program is None:
        raise _err(name, "effects", "'program' needs a program name (key 'program')")
    if program is not None:
        from .programs import PROGRAMS
        if program not in PROGRAMS:
            raise _err(name, "program", f"unknown program {program!r}; known: {sorted(PROGRAMS)}")

    flow = None
    if "flow" in data:
        fl = _table(name, "flow", data["flow"], {"inlets", "outlets"})
        inlets = _stretches(name, "flow.inlets", fl.get("inlets", []), width, height)
        outlets = _stretches(name, "flow.outlets", fl.get("outlets", []), width, height)
        if not inlets or not outlets:
            raise _err(name, "flow", "a flow needs at least one inlet and one outlet")
        flow = FlowSpec(inlets, outlets)
    if "flow" in effects and flow is None:
        raise _err(name, "effects", "'flow' needs a [flow] table with inlets and outlets")

    mix_at = tuple(_number(name, f"mix_at[{i}]", m, nonneg=True)
                   for i, m in enumerate(_list(name, "mix_at", data.get("mix_at", []))))

    out = _table(name, "outputs", data.get("outputs", {}), {"metrics_interval"})
    metrics_interval = _number(name, "outputs.metrics_interval",
                               out.get("metrics_interval", 1.0), positive=True)

    return Scene(name=name, description=description, minutes=minutes, effects=effects,
                 width=width, height=height, open_boundaries=tuple(opens), axis=axis,
                 walls=tuple(walls), obstacles=tuple(obstacles), populations=tuple(pops),
                 parameters=dict(params), monitor_region=monitor, program=program,
                 metrics_interval=metrics_interval, flow=flow, mix_at=mix_at,
                 regions=regions, source=data)


def _stretches(scene: str, where: str, raw: Any, width: float, height: float
               ) -> tuple[OpenBoundary, ...]:
    """Parse a list of sides or ``{side, from, to}`` stretches of the window."""
    if not isinstance(raw, (list, tuple)):
        raise _err(scene, where, "expected a list of sides or {side, from, to} tables")
    out = []
    for i, o in enumerate(raw):
        at = f"{where}[{i}]"
        if isinstance(o, str):
            o = {"side": o}
        o = _table(scene, at, o, {"side", "from", "to"})
        side = o.get("side")
        if side not in SIDES:
            raise _err(scene, at, f"side {side!r} is not one of {list(SIDES)}")
        extent = height if side in ("left", "right") else width
        lo = _number(scene, at + ".from", o.get("from", 0.0))
        hi = _number(scene, at + ".to", o.get("to", extent))
        if not (0 <= lo < hi <= extent):
            raise _err(scene, at, f"expected 0 <= from < to <= {extent:g}, got {lo:g}, {hi:g}")
        out.append(OpenBoundary(side, lo, hi))
    return tuple(out)


def _list(scene: str, where: str, v: Any) -> list[Any]:
    if not isinstance(v, (list, tuple)):
        raise _err(scene, where, f"expected a list, got {type(v).__name__}")
    return list(v)


def _parse_text(text: str, suffix: str, label: str) -> Mapping[str, Any]:
    try:
        if suffix == ".toml":
            return tomllib.loads(text)
        if suffix in (".yaml", ".yml"):
            data = yaml.safe_load(text)
            return {} if data is None else data
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as e:
        raise SceneError(f"scene file {label}: malformed {suffix[1:].upper()}: {e}") from None
    raise SceneError(f"scene file {label}: unknown format {suffix!r} (use .toml, .yaml or .yml)")


def shipped_scenes() -> dict[str, Path]:
    """Shipped scene names mapped to their files."""
    root = resources.files("conjugation_env") / "scenes"
    return {Path(str(p)).stem: Path(str(p)) for p in root.iterdir()
            if str(p).endswith((".toml", ".yaml", ".yml"))}


def load_scene(spec: str | Path) -> Scene:
    """Load a shipped scene by name (``plain``, ``channel:test2``) or a scene file path."""
    spec = str(spec)
    path = Path(spec)
    variant = None
    if not path.exists() and ":" in spec:
        base, variant = spec.rsplit(":", 1)
        path = Path(base)
    shipped = shipped_scenes()
    if not path.exists():
        stem = str(path)
        if stem not in shipped:
            raise SceneError(f"no scene {spec!r}: not a file, and not a shipped scene "
                             f"({', '.join(sorted(shipped))})")
        path = shipped[stem]
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(f"scene file {path}: cannot be read: {e}") from None
    data = _parse_text(text, path.suffix.lower(), str(path))
    return scene_from_mapping(data, name=path.stem, variant=variant)


ROLE_FROM_NAME = {"donor": DONOR, "recipient": RECIPIENT, "transconjugant": TRANSCONJUGANT}
