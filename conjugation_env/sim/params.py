"""The model's parameters: one typed, validated set, named as in the paper.

Every parameter of the paper's Table 2 and of the reference model is here with
its reference default ("the DiSCUS distribution" values) and its unit.  Lengths
are in lattice units (one pixel of the reference code); ``um_per_unit``
converts them to micrometres.  Times are in iterations unless the name says
minutes.  One iteration is one physics step of ``pymunk_steps`` time units.

A bad value (wrong type, NaN, out of range, unknown name) raises
:class:`ParameterError`, whose message names the parameter, the value, the
accepted range (in interval notation) and the unit, as
``"p_d=1.5: expected a finite number in [0, 1] (probability)"``; the checks
are those of :mod:`conjugation_env.checks`.  Nothing is clamped.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..checks import boolean, choice, choice_text, integer, number, range_text

__all__ = ["ParameterError", "Parameters", "PARAMETER_TABLE", "ACCURACY_PRESETS", "INT64_MAX",
           "MAX_MINUTES", "MAX_ITERATIONS", "MAX_SUBSTEPS", "MAX_COUNT"]

# --- limits (docs/model.md, "Limits"): what one run may ask for, with headroom over
# every shipped scene, env and validation experiment --------------------------------
#: Chipmunk's default contact slop, the single-precision literal 0.1f as a double
#: (pymunk's Space starts with it; the reference code never changes it).
CHIPMUNK_SLOP = 0.10000000149011612

#: The largest value an int64 array holds (counters, ids, iterations).
INT64_MAX = 2**63 - 1
#: The most simulated minutes a run, an episode or a mix time may reach (shipped scenes:
#: at most 1500).
MAX_MINUTES = 1e6
#: The most iterations a run or episode may take; also the upper bound of the
#: iteration-count parameters ``growth_speed`` and ``c_time`` (a longer period never
#: comes round within a run).
MAX_ITERATIONS = 10**9
#: The most physics substeps (or program integration steps) one iteration may take:
#: the budget that ``substeps``, ``network_substeps`` and the automatic substepping
#: for flow, stiff pili and the program ODE must stay within (shipped settings: 16).
MAX_SUBSTEPS = 10_000
#: The largest count parameter: initial cells of a population, touching shapes.
MAX_COUNT = 10**6


class ParameterError(ValueError):
    """A parameter value or name was refused; the message says which and why."""


def _p(default: Any, doc: str, unit: str = "", *, lo: float | None = None,
       hi: float | None = None, lo_open: bool = False, hi_open: bool = False,
       choices: tuple[str, ...] | None = None, paper: bool = True) -> Any:
    """Declare one parameter: default, description, unit and accepted range."""
    return field(default=default, metadata=dict(
        doc=doc, unit=unit, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open,
        choices=choices, paper=paper))


@dataclass(frozen=True)
class Parameters:
    """All model parameters (reference defaults from ``docs/model.md`` / paper Table 2).

    Derived quantities (``Gt``, ``iterations_per_minute``, ``cell_density``)
    are read-only properties, so they can never disagree with the parameters
    they come from.
    """

    # --- cells (paper Table 2) -------------------------------------------
    # at least 2: a growth tick pushes two rods about 2 units into each other whatever
    # their width, and thinner rods pass through each other (docs/model.md, thin cells)
    width: float = _p(5.0, "Cell half-width (rod radius); full width is 2*width",
                      "lattice units", lo=2.0)
    length: float = _p(15.0, "Cell length (tip to tip) at birth; a cell divides "
                       "at 2*length; at least 2*width (2*width: round at birth)",
                       "lattice units", lo=0.0, lo_open=True)
    growth_speed: int = _p(30, "Iterations between elongation events (one "
                           "lattice unit gained per event)", "iterations", lo=1,
                           hi=MAX_ITERATIONS)
    real_Gt: float = _p(100.0, "Real doubling time of the studied cells",
                        "minutes", lo=0.0, lo_open=True)
    max_overlap: int = _p(5, "Pressure tolerance: a cell touching this many "
                          "shapes or more delays its growth", "touching shapes", lo=1,
                          hi=MAX_COUNT)
    compression_guard: bool = _p(
        True, "Whether the compression guard (max_compression, "
        "compression_transmission) also delays growth (the paper and the reference code "
        "have only the max_overlap count). At the default max_compression it binds "
        "where a closed space is squeezed full, hardly elsewhere", "", paper=False)
    conjugating_cells_grow: bool = _p(
        True, "Whether a full-length cell held by a pilus keeps elongating at growth "
        "ticks, as in the reference code (it then divides longer than 2*length once the "
        "pilus ends); false: elongation stops at full length", "", paper=False)
    max_compression: float = _p(
        2.0, "Compression guard: a cell whose chain pressure (the overlap its own "
        "contacts hold beyond the contact solver's slop, plus "
        "compression_transmission times the mean chain pressure of the cells "
        "touching it) exceeds this many cell widths 2*width also delays its growth. "
        "The neighbour count alone never stops an aligned row squeezed end to end (2 "
        "touching shapes), which then overlaps without bound and pushes cells through "
        "walls; 2 holds a packed box and blocks 0.2 % of the growth the count allows in "
        "the reference pipe (0.1, the former default, froze crowded colonies)",
        "cell widths 2*width", lo=0.0, lo_open=True, paper=False)
    compression_transmission: float = _p(
        0.9, "Fraction of the touching cells' mean chain pressure that a cell "
        "bears (compression guard): pressure travels about 1/(1 - this) "
        "contacts along a chain of rods; 0 = each cell reads only its own "
        "contacts. The chain sum follows contacts until the weight left is "
        "below 1% (43 contacts at 0.9, 458 at 0.99)", "fraction per contact",
        lo=0.0, hi=0.99, paper=False)
    cell_infancy: float = _p(0.20, "Time lag before a cell may conjugate, as a "
                             "fraction of its growth (elongation > "
                             "cell_infancy*length)", "fraction", lo=0.0, hi=1.0)
    # --- conjugation -----------------------------------------------------
    p_d: float = _p(0.001, "Per-iteration probability of a conjugation trial "
                    "succeeding for a donor", "probability", lo=0.0, hi=1.0)
    p_t1: float = _p(0.02, "Same, for a transconjugant that got the plasmid "
                     "from a donor", "probability", lo=0.0, hi=1.0)
    p_t2: float = _p(0.05, "Same, for a transconjugant that got the plasmid "
                     "from a transconjugant", "probability", lo=0.0, hi=1.0)
    c_time: int = _p(10, "Duration of a conjugation (pilus lifetime); the "
                     "paper's validation uses 450", "iterations", lo=1,
                     hi=MAX_ITERATIONS)
    transconjugants_donate: bool = _p(True, "Whether transconjugants act as new "
                                      "donors (False: only original donors "
                                      "transfer, as in the mixing experiment)", "")
    # --- intracellular program -------------------------------------------
    network_steps: float = _p(18.0, "Program (ODE) time units integrated per Gt",
                              "ODE time units per Gt", lo=0.0, lo_open=True)
    network_substeps: int = _p(1, "Least number of RK4 steps per iteration for the "
                               "program ODE (more are taken automatically to stay "
                               "below the program's max_step)", "steps", lo=1, hi=MAX_SUBSTEPS,
                               paper=False)
    # --- initial populations ---------------------------------------------
    number_donors: int = _p(20, "Initial number of donor cells (used by scene "
                            "populations that give no count)", "cells", lo=0,
                            hi=MAX_COUNT)
    number_recipients: int = _p(20, "Initial number of recipient cells (used by "
                                "scene populations that give no count)", "cells",
                                lo=0, hi=MAX_COUNT)
    # --- pilus (damped spring) -------------------------------------------
    spring_rest_length: float = _p(10.0, "Rest length of the pilus spring",
                                   "lattice units", lo=0.0)
    spring_stiffness: float = _p(10.0, "Stiffness of the pilus spring",
                                 "mass/time^2", lo=0.0)
    spring_damping: float = _p(100.0, "Viscous damping of the pilus spring",
                               "mass/time", lo=0.0)
    spring_bias_coefficient: float = _p(
        10.0, "Constraint error-correction bias of the pilus (pymunk max_bias). "
        "Chipmunk's DampedSpring applies no positional correction, so this value "
        "is stored and set on the spring but changes nothing", "1/time", lo=0.0)
    # --- flow (scenes with the flow effect) --------------------------------
    flow_strength: float = _p(10.0, "Mean inlet speed of the fluid (the flow "
                              "field scales linearly with it; can change at any "
                              "iteration)", "lattice units/minute", lo=0.0, paper=False)
    flow_drag: float = _p(2.2, "Rate at which a cell's velocity relaxes toward "
                          "the local fluid velocity (with damping, the whole relaxation "
                          "toward the fluid; 2.2 = the former damping 0.3 plus drag 1)",
                          "1/time unit", lo=0.0, paper=False)
    flow_compression: float = _p(0.2, "Compression guard of the flow: a cell with a "
                                 "contact deeper than this fraction of the cell width "
                                 "2*width is not pushed by the fluid in that iteration "
                                 "(pymunk's contacts give way under a steady drag)",
                                 "fraction of 2*width", lo=0.0, lo_open=True,
                                 paper=False)
    flow_grid: float = _p(2.5, "Grid spacing of the Stokes flow solve",
                          "lattice units", lo=0.0, lo_open=True, paper=False)
    # --- physics ----------------------------------------------------------
    pymunk_steps: float = _p(0.2, "Physics time step of one iteration (dt)",
                             "pymunk time units", lo=0.0, lo_open=True)
    pymunk_clock_ticks: int = _p(50, "Frames per second of rendered movies "
                                 "(the reference's display clock)", "frames/s", lo=1,
                                 hi=1000)
    bac_mass: float = _p(10.0, "Mass of a cell at birth length (constant "
                         "density: mass grows with area)", "mass units",
                         lo=0.0, lo_open=True)
    bac_friction: float = _p(10.0, "Coulomb friction coefficient of a cell's shape "
                             "(pymunk multiplies the two shapes' values: two cells "
                             "touch with bac_friction**2)", "", lo=0.0)
    wall_friction: float = _p(1.0, "Coulomb friction coefficient between a cell and "
                              "a wall or column. Above 4/3 (the Painleve bound of a "
                              "uniform rod) a rod sliding along a wall can jam, and "
                              "pymunk's solver then lets it sink into the wall", "",
                              lo=0.0, paper=False)
    damping: float = _p(1.0, "Fraction of velocity a cell keeps after one time "
                        "unit (pymunk Space.damping); 1 = none, as in the reference code "
                        "(with flow, flow_drag relaxes cells toward the fluid)",
                        "fraction per time unit", lo=0.0, hi=1.0, lo_open=True, paper=False)
    rotational_inertia: float = _p(
        5.0, "Multiplier of a rod's moment of inertia about its centre (1: a uniform "
        "rigid rod). The reference code's bodies turn about a pole with the mass of a "
        "birth cell, so they turn less readily than a free rod; 5 reproduces the "
        "reference's pipe and surface statistics best (4 to 6 do alike, 3 and below "
        "do not)", "", lo=0.0, lo_open=True, paper=False)
    collision_slop: float = _p(
        CHIPMUNK_SLOP, "Overlap a contact keeps at rest: the contact solver corrects only "
        "what lies deeper (pymunk Space.collision_slop; the default is Chipmunk's 0.1f, "
        "as in the reference code). Smaller values move the reference pipe closer and the "
        "open surface further (docs/model.md, section 7)", "lattice units", lo=0.0,
        hi=1.0, paper=False)
    end_rounding: float = _p(
        1.0, "Corner radius of a cell's outline as a fraction of width: 1 is the capsule "
        "(round ends, the default); below 1 a rounded rectangle whose ends are flat over "
        "2*width*(1 - end_rounding). The reference code's chamfered polygons are close to "
        "0.6 (docs/model.md, section 7)", "fraction of width", lo=0.0, lo_open=True,
        hi=1.0, paper=False)
    iterations: int = _p(10, "Contact-solver iterations per physics step "
                         "(pymunk Space.iterations)", "", lo=1, hi=1000,
                         paper=False)
    substeps: int = _p(1, "Physics substeps per iteration (each of "
                       "pymunk_steps/substeps)", "", lo=1,
                       hi=MAX_SUBSTEPS, paper=False)
    solver_mode: str = _p("baseline", "pymunk contact solver: 'baseline' or "
                          "'auto' (SIMD, pymunk >= 7.4)", "",
                          choices=("baseline", "auto"), paper=False)
    division_angle: float = _p(4.0, "Largest random turn of each daughter at "
                               "division", "degrees", lo=0.0, hi=90.0, paper=False)
    washout_margin: float = _p(10.0, "A cell whose centre comes within this "
                               "distance of an open boundary is washed out",
                               "lattice units", lo=0.0, paper=False)
    um_per_unit: float = _p(0.1, "Micrometres per lattice unit (default: a cell "
                            "of full width 2*width=10 is 1 um wide)", "um",
                            lo=0.0, lo_open=True, paper=False)

    # ------------------------------------------------------------------
    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            checked = _check(f, value)
            if type(checked) is not type(value):
                object.__setattr__(self, f.name, checked)  # 30.0 -> 30, 5 -> 5.0
        if self.length < 2 * self.width:
            raise ParameterError(
                f"length={self.length:g} must be at least 2*width="
                f"{2 * self.width:g}: a cell is at least as long as it is wide; at "
                "length = 2*width it is round at birth and grows into a rod "
                "(accepted: length in [2*width, inf))")
        if not math.isfinite(self.iterations_per_minute):
            raise ParameterError(
                f"real_Gt={self.real_Gt:g} gives {self.iterations_per_minute} iterations per "
                "minute (length*growth_speed/real_Gt): expected a finite number")
        if self.bac_friction == 0 and self.wall_friction != 0:
            raise ParameterError(
                f"wall_friction={self.wall_friction:g} needs bac_friction > 0: pymunk "
                "multiplies the cell's and the wall's frictions, so with bac_friction=0 "
                "every wall contact is frictionless (accepted: wall_friction = 0 when "
                "bac_friction = 0)")

    # --- derived ------------------------------------------------------
    @property
    def Gt(self) -> float:  # noqa: N802 - the paper's name
        """Doubling time in iterations: ``length * growth_speed``."""
        return self.length * self.growth_speed

    @property
    def iterations_per_minute(self) -> float:
        """Iterations per simulated minute: ``Gt / real_Gt``."""
        return self.Gt / self.real_Gt

    @property
    def cell_density(self) -> float:
        """Mass per unit area, so that a cell at birth length has ``bac_mass``."""
        return self.bac_mass / rod_area(self.width, self.length, self.end_rounding)

    @property
    def program_dt(self) -> float:
        """ODE time integrated per iteration: ``network_steps / Gt``."""
        return self.network_steps / self.Gt

    def minutes_to_iterations(self, minutes: float, name: str = "minutes") -> int:
        """Number of whole iterations in ``minutes`` simulated minutes.

        Raises :class:`ParameterError` naming ``name`` unless ``minutes`` is a finite
        number in [0, :data:`MAX_MINUTES`] that is at most :data:`MAX_ITERATIONS`
        iterations."""
        minutes = number(name, minutes, lo=0.0, hi=MAX_MINUTES, unit="simulated minutes",
                         interval=True, error=ParameterError)
        iterations = minutes * self.iterations_per_minute
        if not iterations <= MAX_ITERATIONS:
            raise ParameterError(
                f"{name}={minutes:g} simulated minutes is {iterations:.4g} iterations "
                f"({self.iterations_per_minute:.4g} per minute = length*growth_speed/real_Gt)"
                f": expected at most {MAX_ITERATIONS} iterations")
        return int(round(iterations))

    # --- construction -------------------------------------------------
    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Names of all settable parameters."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], base: Parameters | None = None
                     ) -> Parameters:
        """Build from a mapping of overrides; unknown names are refused.

        The key ``accuracy`` names a preset of :data:`ACCURACY_PRESETS`: its
        values are applied to ``base`` first, and every other key of
        ``values`` over them (an explicit value always wins over the preset).
        """
        base = base or cls()
        values = dict(values)
        if "accuracy" in values:  # a preset first, then the explicit values over it
            base = dataclasses.replace(base, **accuracy_preset(values.pop("accuracy")))
        known = set(cls.names())
        for name in values:
            if name not in known:
                if name in ("Gt", "iterations_per_minute", "cell_density", "program_dt"):
                    raise ParameterError(
                        f"{name} is derived (Gt = length*growth_speed, iterations per "
                        "minute = Gt/real_Gt); set length, growth_speed or real_Gt")
                raise ParameterError(
                    f"unknown parameter {name!r}; accepted names: {', '.join(sorted(known))}")
        return dataclasses.replace(base, **dict(values))

    @classmethod
    def for_accuracy(cls, accuracy: str, **overrides: Any) -> Parameters:
        """The defaults with the preset ``accuracy`` ('fast', 'balanced' or
        'reference', see :data:`ACCURACY_PRESETS`) and then ``overrides`` applied."""
        return cls.from_mapping({"accuracy": accuracy, **overrides})

    def replace(self, **changes: Any) -> Parameters:
        """A copy with some parameters changed (validated)."""
        return Parameters.from_mapping(changes, base=self)

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping of all parameters (JSON-serialisable)."""
        return dataclasses.asdict(self)

    @staticmethod
    def parse_assignment(text: str) -> tuple[str, Any]:
        """Parse ``NAME=VALUE`` (as given to ``--set``) into a typed pair."""
        if "=" not in text:
            raise ParameterError(f"--set expects NAME=VALUE, got {text!r}")
        name, raw = (s.strip() for s in text.split("=", 1))
        fields = {f.name: f for f in dataclasses.fields(Parameters)}
        if name == "accuracy":
            accuracy_preset(raw)  # raises naming the accepted presets
            return name, raw
        if name not in fields:
            Parameters.from_mapping({name: raw})  # raises with the right message
        kind = _kind(fields[name])
        try:
            if kind is bool:
                low = raw.lower()
                if low not in ("true", "false", "1", "0", "yes", "no"):
                    raise ValueError(raw)
                value: Any = low in ("true", "1", "yes")
            elif kind is int:
                value = int(raw)
            elif kind is float:
                value = float(raw)
            else:
                value = raw
        except ValueError:
            raise ParameterError(f"{name}={raw!r} is not valid: expected "
                                 f"{_accepted(fields[name])}") from None
        return name, value


#: Accuracy presets, chosen from the measured front of ``benchmarks/accuracy.py``
#: (README, "Accuracy and cost").  Each sets the same knobs, so a preset is one
#: definite setting whatever it is applied over; ``balanced`` is the defaults.
#: ``flow_grid`` only changes the one-time flow solve (cached per geometry), not
#: the cost of an iteration, so ``fast`` keeps the default grid (a coarser one
#: cannot resolve narrow inlets).
ACCURACY_PRESETS: dict[str, dict[str, Any]] = {
    "fast": {"iterations": 5, "substeps": 1, "solver_mode": "auto", "network_substeps": 1,
             "flow_grid": 2.5},
    "balanced": {"iterations": 10, "substeps": 1, "solver_mode": "baseline",
                 "network_substeps": 1, "flow_grid": 2.5},
    "reference": {"iterations": 30, "substeps": 4, "solver_mode": "baseline",
                  "network_substeps": 16, "flow_grid": 1.25},
}


def accuracy_preset(name: Any) -> dict[str, Any]:
    """The parameter values of the accuracy preset ``name`` (a copy)."""
    if not isinstance(name, str) or name not in ACCURACY_PRESETS:
        raise ParameterError(f"accuracy={name!r} is not a preset: expected one of "
                             + ", ".join(repr(k) for k in ACCURACY_PRESETS))
    return dict(ACCURACY_PRESETS[name])


def rod_area(width: float, length: float, rounding: float = 1.0) -> float:
    """Area of a rod of half-width ``width`` and tip-to-tip ``length`` whose corners are
    rounded with radius ``rounding * width`` (square lattice units; ``length`` may be an
    array of lengths).  ``rounding`` 1 is the capsule, 2 w (L - 2 w) + pi w^2; a rounded
    rectangle loses (4 - pi) r^2 of its bounding 2 w L."""
    if rounding == 1.0:  # the capsule, in the form every earlier trajectory used
        return 2.0 * width * (length - 2.0 * width) + math.pi * width * width
    r = rounding * width
    return 2.0 * width * length - (4.0 - math.pi) * r * r


def _kind(f: dataclasses.Field) -> type:
    return type(f.default)


def _accepted(f: dataclasses.Field) -> str:
    """What parameter ``f`` accepts, in words (ranges in interval notation)."""
    meta, kind = f.metadata, _kind(f)
    if meta["choices"]:
        return choice_text(meta["choices"])
    if kind is bool:
        return "true or false"
    return range_text("an integer" if kind is int else "a finite number", meta["lo"],
                      meta["hi"], meta["lo_open"], meta["hi_open"], interval=True)


def _check(f: dataclasses.Field, value: Any) -> Any:
    """``value`` checked against parameter ``f``'s kind and range (see
    :mod:`conjugation_env.checks`), as that kind (``30.0`` -> ``30`` for an integer)."""
    meta, kind, name = f.metadata, _kind(f), f.name
    if kind is bool:
        return boolean(name, value, error=ParameterError)
    if kind is str:
        return choice(name, value, meta["choices"], error=ParameterError)
    if kind is int:
        return integer(name, value, lo=meta["lo"], hi=meta["hi"], unit=meta["unit"],
                       integral_floats=True, interval=True, error=ParameterError)
    return number(name, value, lo=meta["lo"], hi=meta["hi"], lo_open=meta["lo_open"],
                  hi_open=meta["hi_open"], unit=meta["unit"], interval=True,
                  error=ParameterError)


def _table() -> list[tuple[str, str, str, str, bool]]:
    return [(f.name, repr(f.default), f.metadata["unit"], f.metadata["doc"],
             f.metadata["paper"]) for f in dataclasses.fields(Parameters)]


#: (name, default, unit, description, in the paper) for every parameter.
PARAMETER_TABLE = _table()
