"""Declarative scenes: geometry, initial populations, effects, parameters, outputs.

A scene file is TOML (``.toml``) or YAML (``.yaml``/``.yml``, read with
``yaml.safe_load``): data only, never code.  Top-level keys:

``name``, ``description``
    Identification (``name`` defaults to the file stem).
``minutes``
    Default duration of a run (simulated minutes, at most 1e6, ``MAX_MINUTES``).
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
    (non-overlapping random centres), ``"lattice"`` (packed rows),
    ``"even"`` (one row through the region's centre, evenly spaced) or
    ``"reference"`` (as the reference code places its cells: one pole uniform
    in the region, whole-degree angles, overlaps allowed; see
    :mod:`.placement`);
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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ..checks import choice, integer, number
from ..loader import SUFFIXES, load_mapping
from .cells import DONOR, RECIPIENT, ROLE_NAMES, TRANSCONJUGANT
from .params import MAX_COUNT, MAX_MINUTES, ParameterError, Parameters

__all__ = ["EFFECTS", "SceneError", "Wall", "Obstacle", "OpenBoundary", "FlowSpec", "Population",
           "Scene", "load_scene", "shipped_scenes", "scene_from_mapping"]

#: Effects a scene may ask for; absent ones are never built or stepped.
EFFECTS = ("growth", "division", "conjugation", "program", "washout", "flow")
SIDES = ("left", "right", "bottom", "top")
#: How a population's cells are placed, and how far through its cycle each starts.
PLACEMENTS = ("random", "lattice", "even", "reference")
ELONGATIONS = ("birth", "random")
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
# Reading a scene mapping: one function per top-level key, each naming the key
# it refuses (numbers and names are checked by conjugation_env.checks).
def _err(scene: str, where: str, msg: str) -> SceneError:
    return SceneError(f"scene {scene!r}: {where}: {msg}")


def _number(scene: str, where: str, v: Any, **bounds: Any) -> float:
    """Key ``where`` of scene ``scene`` as a finite number in ``bounds`` (see
    :func:`conjugation_env.checks.number`)."""
    return number(where, v, context=f"scene {scene!r}", error=SceneError, **bounds)


def _choice(scene: str, where: str, v: Any, choices: Sequence[str]) -> str:
    """Key ``where`` of scene ``scene`` as one of ``choices``."""
    return choice(where, v, choices, context=f"scene {scene!r}", error=SceneError)


def _point(scene: str, where: str, v: Any) -> tuple[float, float]:
    """A point ``[x, y]`` (lattice units)."""
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise _err(scene, where, f"expected a point [x, y], got {v!r}")
    return (_number(scene, f"{where}[0]", v[0], unit="lattice units"),
            _number(scene, f"{where}[1]", v[1], unit="lattice units"))


def _table(scene: str, where: str, v: Any, allowed: set[str]) -> Mapping[str, Any]:
    if not isinstance(v, Mapping):
        raise _err(scene, where, f"expected a table, got {type(v).__name__}")
    unknown = set(v) - allowed
    if unknown:
        raise _err(scene, where, f"unknown key(s) {sorted(unknown)}; accepted: {sorted(allowed)}")
    return v


def _list(scene: str, where: str, v: Any) -> list[Any]:
    if not isinstance(v, (list, tuple)):
        raise _err(scene, where, f"expected a list, got {type(v).__name__}")
    return list(v)


def _region(scene: str, where: str, v: Any, width: float, height: float
            ) -> tuple[float, float, float, float]:
    """A rectangle ``[x0, y0, x1, y1]`` inside the domain (lattice units)."""
    if not isinstance(v, (list, tuple)) or len(v) != 4:
        raise _err(scene, where, f"expected [x0, y0, x1, y1], got {v!r}")
    x0, y0, x1, y1 = (_number(scene, f"{where}[{k}]", c, unit="lattice units")
                      for k, c in enumerate(v))
    if not (x0 < x1 and y0 < y1):
        raise _err(scene, where, f"expected x0 < x1 and y0 < y1, got {list(v)}")
    if x0 < 0 or y0 < 0 or x1 > width or y1 > height:
        raise _err(scene, where, f"region {list(v)} lies outside the domain "
                   f"[0, {width:g}] x [0, {height:g}]")
    return (x0, y0, x1, y1)


def _with_variant(data: Any, name: str, variant: str | None
                  ) -> tuple[str, dict[str, Any]]:
    """The scene's name and its mapping, with ``variant``'s keys replacing the top level's."""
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
        source.update(_table(name, f"variants.{variant}", variants[variant],
                             _TOP_KEYS - {"variants"}))
        name = f"{name}:{variant}"
    return name, source


def _effects(scene: str, raw: Any) -> frozenset[str]:
    """The effects the scene asks for, each from :data:`EFFECTS`."""
    if not isinstance(raw, (list, tuple)):
        raise _err(scene, "effects", f"expected a list drawn from {list(EFFECTS)}")
    return frozenset(_choice(scene, f"effects[{i}]", e, EFFECTS) for i, e in enumerate(raw))


def _domain(scene: str, raw: Any) -> tuple[float, float, float, tuple[OpenBoundary, ...]]:
    """``(width, height, axis, open boundaries)`` of the ``domain`` table (lattice units;
    the axis in degrees)."""
    dom = _table(scene, "domain", raw, {"width", "height", "open", "axis"})
    width = _number(scene, "domain.width", dom.get("width", 1000), lo=0, lo_open=True,
                    unit="lattice units")
    height = _number(scene, "domain.height", dom.get("height", 1000), lo=0, lo_open=True,
                     unit="lattice units")
    axis = _number(scene, "domain.axis", dom.get("axis", 0.0), unit="degrees")
    opens = _stretches(scene, "domain.open", dom.get("open", []), width, height)
    return width, height, axis, opens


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
        side = _choice(scene, at + ".side", o.get("side"), SIDES)
        extent = height if side in ("left", "right") else width
        lo = _number(scene, at + ".from", o.get("from", 0.0), unit="lattice units")
        hi = _number(scene, at + ".to", o.get("to", extent), unit="lattice units")
        if not (0 <= lo < hi <= extent):
            raise _err(scene, at, f"expected 0 <= from < to <= {extent:g}, got {lo:g}, {hi:g}")
        out.append(OpenBoundary(side, lo, hi))
    return tuple(out)


def _walls(scene: str, raw: Any) -> tuple[Wall, ...]:
    """Every wall segment: straight walls ``{a, b}`` and the segments of polylines."""
    walls: list[Wall] = []
    for i, w in enumerate(_list(scene, "walls", raw)):
        where = f"walls[{i}]"
        w = _table(scene, where, w, {"a", "b", "points", "radius"})
        radius = _number(scene, where + ".radius", w.get("radius", 1.0), lo=0, lo_open=True,
                         unit="lattice units")
        if "points" in w:
            if "a" in w or "b" in w:
                raise _err(scene, where, "give either a and b, or points, not both")
            pts = [_point(scene, f"{where}.points[{k}]", p)
                   for k, p in enumerate(_list(scene, where + ".points", w["points"]))]
            if len(pts) < 2:
                raise _err(scene, where, "a polyline needs at least 2 points")
        else:
            if "a" not in w or "b" not in w:
                raise _err(scene, where, "a wall needs a and b (or points)")
            pts = [_point(scene, where + ".a", w["a"]), _point(scene, where + ".b", w["b"])]
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            if math.dist(a, b) == 0:
                raise _err(scene, where, f"zero-length wall segment at {list(a)}")
            walls.append(Wall(a, b, radius))
    return tuple(walls)


def _obstacles(scene: str, raw: Any) -> tuple[Obstacle, ...]:
    """The round columns ``{center, radius}``."""
    obstacles = []
    for i, o in enumerate(_list(scene, "obstacles", raw)):
        where = f"obstacles[{i}]"
        o = _table(scene, where, o, {"center", "radius"})
        if "center" not in o or "radius" not in o:
            raise _err(scene, where, "an obstacle needs center and radius")
        obstacles.append(Obstacle(_point(scene, where + ".center", o["center"]),
                                  _number(scene, where + ".radius", o["radius"], lo=0,
                                          lo_open=True, unit="lattice units")))
    return tuple(obstacles)


_POPULATION_KEYS = {"strain", "role", "count", "region", "orientation", "placement",
                    "elongation"}


def _population(scene: str, where: str, raw: Any, width: float, height: float
                ) -> Population:
    """One initial population (see the module docstring)."""
    p = _table(scene, where, raw, _POPULATION_KEYS)
    role_name = _choice(scene, where + ".role", p.get("role", "recipient"), ROLE_NAMES)
    count = p.get("count")
    if count is not None:
        count = integer(where + ".count", count, lo=0, hi=MAX_COUNT, unit="cells",
                        context=f"scene {scene!r}", error=SceneError)
    if "region" not in p:
        raise _err(scene, where, "a population needs a region [x0, y0, x1, y1]")
    region = _region(scene, where + ".region", p["region"], width, height)
    orient = p.get("orientation", "random")
    orientation = None if orient == "random" else _number(
        scene, where + ".orientation", orient, unit="degrees, or 'random'")
    placement = _choice(scene, where + ".placement", p.get("placement", "random"),
                        PLACEMENTS)
    elongation = _choice(scene, where + ".elongation", p.get("elongation", "birth"),
                         ELONGATIONS)
    return Population(str(p.get("strain", role_name)), ROLE_NAMES.index(role_name), count,
                      region, orientation, placement, elongation)


def _populations(scene: str, raw: Any, width: float, height: float
                 ) -> tuple[Population, ...]:
    """The initial populations: at least one."""
    pops = tuple(_population(scene, f"populations[{i}]", p, width, height)
                 for i, p in enumerate(_list(scene, "populations", raw)))
    if not pops:
        raise _err(scene, "populations", "a scene needs at least one population")
    return pops


def _parameters(scene: str, raw: Any) -> dict[str, Any]:
    """The parameter overrides, checked by :meth:`Parameters.from_mapping`."""
    if not isinstance(raw, Mapping):
        raise _err(scene, "parameters", "expected a table of parameter overrides")
    try:
        Parameters.from_mapping(raw)
    except ParameterError as e:
        raise _err(scene, "parameters", str(e)) from None
    return dict(raw)


def _regions(scene: str, raw: Any, width: float, height: float
             ) -> dict[str, tuple[float, float, float, float]]:
    """The named rectangles of the ``regions`` table."""
    if not isinstance(raw, Mapping):
        raise _err(scene, "regions", "expected a table of name = [x0, y0, x1, y1]")
    return {str(k): _region(scene, f"regions.{k}", v, width, height) for k, v in raw.items()}


def _program(scene: str, program: Any, effects: frozenset[str]) -> str | None:
    """The intracellular program's name (needed by the ``program`` effect)."""
    if program is not None and not isinstance(program, str):
        raise _err(scene, "program", f"expected a program name, got {program!r}")
    if "program" in effects and program is None:
        raise _err(scene, "effects", "'program' needs a program name (key 'program')")
    if program is not None:
        from .programs import PROGRAMS
        if program not in PROGRAMS:
            raise _err(scene, "program",
                       f"unknown program {program!r}; known: {sorted(PROGRAMS)}")
    return program


def _flow(scene: str, data: Mapping[str, Any], effects: frozenset[str], width: float,
          height: float) -> FlowSpec | None:
    """The ``flow`` table's inlets and outlets (needed by the ``flow`` effect)."""
    flow = None
    if "flow" in data:
        fl = _table(scene, "flow", data["flow"], {"inlets", "outlets"})
        inlets = _stretches(scene, "flow.inlets", fl.get("inlets", []), width, height)
        outlets = _stretches(scene, "flow.outlets", fl.get("outlets", []), width, height)
        if not inlets or not outlets:
            raise _err(scene, "flow", "a flow needs at least one inlet and one outlet")
        flow = FlowSpec(inlets, outlets)
    if "flow" in effects and flow is None:
        raise _err(scene, "effects", "'flow' needs a [flow] table with inlets and outlets")
    return flow


def scene_from_mapping(data: Mapping[str, Any], name: str = "scene",
                       variant: str | None = None) -> Scene:
    """Validate a parsed scene mapping (optionally applying a variant)."""
    name, data = _with_variant(data, name, variant)
    description = str(data.get("description", ""))
    minutes = _number(name, "minutes", data.get("minutes", 300), lo=0, lo_open=True,
                      hi=MAX_MINUTES, unit="simulated minutes")
    effects = _effects(name, data.get("effects", list(EFFECTS[:3])))
    width, height, axis, opens = _domain(name, data.get("domain", {}))
    if "washout" in effects and not opens:
        raise _err(name, "effects", "'washout' needs at least one open boundary in domain.open")
    walls = _walls(name, data.get("walls", []))
    obstacles = _obstacles(name, data.get("obstacles", []))
    populations = _populations(name, data.get("populations", []), width, height)
    parameters = _parameters(name, data.get("parameters", {}))
    mon = _table(name, "monitor", data.get("monitor", {}), {"region"})
    monitor = (_region(name, "monitor.region", mon["region"], width, height)
               if "region" in mon else (0.0, 0.0, width, height))
    regions = _regions(name, data.get("regions", {}), width, height)
    program = _program(name, data.get("program"), effects)
    flow = _flow(name, data, effects, width, height)
    mix_at = tuple(_number(name, f"mix_at[{i}]", m, lo=0, hi=MAX_MINUTES,
                           unit="simulated minutes")
                   for i, m in enumerate(_list(name, "mix_at", data.get("mix_at", []))))
    out = _table(name, "outputs", data.get("outputs", {}), {"metrics_interval"})
    metrics_interval = _number(name, "outputs.metrics_interval",
                               out.get("metrics_interval", 1.0), lo=0, lo_open=True,
                               unit="simulated minutes")
    return Scene(name=name, description=description, minutes=minutes, effects=effects,
                 width=width, height=height, open_boundaries=opens, axis=axis, walls=walls,
                 obstacles=obstacles, populations=populations, parameters=parameters,
                 monitor_region=monitor, program=program, metrics_interval=metrics_interval,
                 flow=flow, mix_at=mix_at, regions=regions, source=data)


# --------------------------------------------------------------------------
def shipped_scenes() -> dict[str, Path]:
    """Shipped scene names mapped to their files."""
    root = resources.files("conjugation_env") / "scenes"
    return {Path(str(p)).stem: Path(str(p)) for p in root.iterdir()
            if str(p).endswith(tuple(SUFFIXES))}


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
    data = load_mapping(path, "scene file", SceneError)
    return scene_from_mapping(data, name=path.stem, variant=variant)


ROLE_FROM_NAME = {"donor": DONOR, "recipient": RECIPIENT, "transconjugant": TRANSCONJUGANT}
