"""The simulator's state as data: the format that snapshots and in-memory copies share.

:meth:`Simulator.to_state` gives ``(meta, arrays)``: ``meta`` a JSON-ready
mapping (format and package version, scene, parameters, seed, iteration,
random-generator state, counters, controls, mix schedule), ``arrays`` the cell
rows (``cell_*``), the ledger (``ledger_*``), the body states (``body_*``)
and the pili (``spring_*``).  :meth:`Simulator.from_state` reads them back and
raises :class:`SnapshotError` for anything incompatible or inconsistent.
:mod:`.snapshot` stores the pair in one ``.npz`` file.

Before any of it is used, :func:`check_header` and :func:`check_state` check every
field against this format, so that a damaged or hostile state is refused with one
line naming the field and what it accepts (``"snapshot s.npz: cell_role[3]=7:
expected an integer in [0, 2] (donor 0, recipient 1, transconjugant 2)"``), never
restored into a simulator that fails or hangs later.  ``n`` is the number of cell
rows, ``m`` of ledger rows (every cell ever created), ``k`` of pili:

* counters (``iteration``, ``conjugations``, ``substeps_taken``, ``mixes``): integers
  in [0, 2**63 - 1]; ``last_substeps`` in [1, MAX_SUBSTEPS]; ``seed`` >= 0;
* ``flow_strength`` >= 0; per strain: ``strain_conjugation`` >= 0, ``strain_growth``
  in [0, 1], ``conjugations_by_strain`` counters summing to ``conjugations``;
* ``mix_schedule``: iterations >= ``iteration``; ``timings``: seconds >= 0 per stage;
* ``rng``: numpy's PCG64 state (128-bit ``state``, odd ``inc``, ``has_uint32`` 0 or 1,
  32-bit ``uinteger``); ``program``: a registered name or none, ``program_fields``
  finite numbers >= 0 (``max_step`` > 0);
* ``ledger_id`` = 0 .. m-1, every other ledger column in its range; ``cell_id``: the
  ids of the ledger's living cells, each once; roles, strains, partners and fates in
  their sets, iterations in [0, ``iteration``], elongations >= 0, ages >= 0, program
  states and body states finite, plasmids exactly for carriers, ``cell_strain`` and
  ``cell_parent`` as the ledger says;
* ``spring_cells``: pairs of living cells, each cell in at most one pilus (exactly the
  cells whose ``cell_conjugating`` is true); ``spring_remaining`` in [1, ``c_time``].

The scene and the parameters go through the same checks as a scene file's.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..checks import integer, number, range_text
from .cells import ALIVE, NO_PARTNER, RECIPIENT, TRANSCONJUGANT, CellTable, Ledger
from .params import INT64_MAX, MAX_SUBSTEPS
from .programs import PROGRAMS

__all__ = ["FORMAT", "FORMAT_VERSION", "SnapshotError", "check_format", "check_header",
           "check_state", "jsonable", "META_KEYS", "ARRAY_KEYS"]

FORMAT = "conjugation_env.snapshot"
FORMAT_VERSION = 2

#: The metadata every state holds (``timings``, ``package_version`` and a snapshot's
#: ``extra`` are optional).
META_KEYS = ("format", "format_version", "scene_name", "scene", "parameters", "seed",
             "iteration", "conjugations", "rng", "program", "program_fields",
             "flow_strength", "substeps_taken", "last_substeps", "mix_schedule", "mixes",
             "strain_conjugation", "strain_growth", "conjugations_by_strain")
#: The arrays every state holds.
ARRAY_KEYS = (tuple(f"cell_{k}" for k in CellTable.SCHEMA)
              + tuple(f"ledger_{k}" for k in Ledger.SCHEMA)
              + ("body_position", "body_angle", "body_velocity", "body_angular_velocity",
                 "spring_cells", "spring_remaining"))
#: Half of what an int32 holds: elongation at each pole (their sum is taken in int32).
_MAX_ELONGATION = (2**31 - 1) // 2
_ROLES = "(donor 0, recipient 1, transconjugant 2)"


class SnapshotError(ValueError):
    """A saved state (file or in memory) is unreadable, truncated, corrupt, inconsistent
    or of another version."""


def check_format(meta: Any, label: str) -> None:
    """Raise :class:`SnapshotError` unless ``meta`` is a state of this format version."""
    if not isinstance(meta, Mapping) or meta.get("format") != FORMAT:
        raise SnapshotError(f"{label}: not a conjugation_env snapshot")
    if meta.get("format_version") != FORMAT_VERSION:
        raise SnapshotError(f"{label}: format version {meta.get('format_version')!r}"
                            f", this version reads {FORMAT_VERSION}")


def jsonable(obj: Any) -> Any:
    """A JSON round trip of ``obj`` (plain lists, dicts, numbers, strings)."""
    return json.loads(json.dumps(obj))


def _fail(label: str, name: str, value: Any, accepted: str) -> SnapshotError:
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return SnapshotError(f"{label}: {name}={text}: expected {accepted}")


# --- metadata ----------------------------------------------------------------------
def check_header(meta: Mapping[str, Any], label: str) -> None:
    """The metadata's keys, the types of those read first (scene, parameters), and the
    program; the rest is :func:`check_state`'s, once the scene is known."""
    missing = [k for k in META_KEYS if k not in meta]
    if missing:
        raise SnapshotError(f"{label}: the metadata lacks {', '.join(missing)}")
    if not isinstance(meta["scene_name"], str):
        raise _fail(label, "scene_name", meta["scene_name"], "a scene name (text)")
    for key in ("scene", "parameters"):
        if not isinstance(meta[key], Mapping):
            raise _fail(label, key, meta[key], "a table")
    if "package_version" in meta and not isinstance(meta["package_version"], str):
        raise _fail(label, "package_version", meta["package_version"], "a version (text)")
    program, fields = meta["program"], meta["program_fields"]
    if program is not None and program not in PROGRAMS:
        raise _fail(label, "program", program,
                    "none or one of " + ", ".join(repr(k) for k in PROGRAMS))
    if program is None or fields is None:
        return
    defaults = dataclasses.asdict(PROGRAMS[program]())
    if not isinstance(fields, Mapping) or not set(fields) <= set(defaults):
        raise _fail(label, "program_fields", fields,
                    f"none or a table of {', '.join(sorted(defaults))}")
    for key, value in fields.items():
        name = f"program_fields.{key}"
        if key == "species":  # the columns of the program's state: fixed by its equations
            if not isinstance(value, list) or value != list(defaults[key]):
                raise _fail(label, name, value, f"{list(defaults[key])} (its species)")
        elif key == "max_step":
            if value is not None:
                number(name, value, lo=0.0, lo_open=True, context=label, error=SnapshotError)
        else:
            number(name, value, lo=0.0, context=label, error=SnapshotError)


def _number_list(meta: Mapping[str, Any], name: str, length: int, label: str,
                 lo: float, hi: float | None = None, integers: bool = False) -> list[Any]:
    values = meta[name]
    kind = "integers" if integers else "numbers"
    if not isinstance(values, list) or len(values) != length:
        raise _fail(label, name, values, f"a list of {length} {kind}, one per strain")
    check = integer if integers else number
    return [check(f"{name}[{j}]", v, lo=lo, hi=hi, interval=True, context=label,
                  error=SnapshotError) for j, v in enumerate(values)]


def _check_rng(state: Any, label: str) -> None:
    """numpy's PCG64 state, as ``Generator.bit_generator.state`` gives it."""
    keys = {"bit_generator", "state", "has_uint32", "uinteger"}
    if not (isinstance(state, Mapping) and set(state) == keys
            and state["bit_generator"] == "PCG64" and isinstance(state["state"], Mapping)
            and set(state["state"]) == {"state", "inc"}):
        raise _fail(label, "rng", state, "numpy's PCG64 state {bit_generator: 'PCG64', "
                    "state: {state, inc}, has_uint32, uinteger}")
    integer("rng.state.state", state["state"]["state"], lo=0, hi=2**128 - 1,
            context=label, error=SnapshotError)
    inc = integer("rng.state.inc", state["state"]["inc"], lo=1, hi=2**128 - 1,
                  context=label, error=SnapshotError)
    if inc % 2 == 0:
        raise _fail(label, "rng.state.inc", inc, "an odd integer (PCG64's increment)")
    integer("rng.has_uint32", state["has_uint32"], lo=0, hi=1, context=label,
            error=SnapshotError)
    integer("rng.uinteger", state["uinteger"], lo=0, hi=2**32 - 1, context=label,
            error=SnapshotError)


def _check_meta(meta: Mapping[str, Any], strains: int, stages: Sequence[str],
                label: str) -> int:
    """The counters, controls, schedule, timings and generator; returns the iteration."""
    def count(name: str, lo: int = 0, hi: int | None = INT64_MAX) -> int:
        return integer(name, meta[name], lo=lo, hi=hi, interval=True, context=label,
                       error=SnapshotError)

    count("seed", hi=None)
    iteration = count("iteration")
    conjugations = count("conjugations")
    count("substeps_taken")
    count("last_substeps", lo=1, hi=MAX_SUBSTEPS)
    count("mixes")
    number("flow_strength", meta["flow_strength"], lo=0.0, context=label, error=SnapshotError)
    _number_list(meta, "strain_conjugation", strains, label, lo=0.0)
    _number_list(meta, "strain_growth", strains, label, lo=0.0, hi=1.0)
    by_strain = _number_list(meta, "conjugations_by_strain", strains, label, lo=0,
                             hi=INT64_MAX, integers=True)
    if sum(by_strain) != conjugations:
        raise _fail(label, "conjugations_by_strain", by_strain,
                    f"counts that sum to conjugations={conjugations}")
    schedule = meta["mix_schedule"]
    if not isinstance(schedule, list):
        raise _fail(label, "mix_schedule", schedule, "a list of iterations")
    for j, at in enumerate(schedule):
        integer(f"mix_schedule[{j}]", at, lo=iteration, hi=INT64_MAX, interval=True,
                context=label, error=SnapshotError)
    timings = meta.get("timings", {})
    if not isinstance(timings, Mapping) or not set(timings) <= set(stages):
        raise _fail(label, "timings", timings, "a table of seconds by stage, stages "
                    + ", ".join(stages))
    for stage, seconds in timings.items():
        number(f"timings.{stage}", seconds, lo=0.0, context=label, error=SnapshotError)
    _check_rng(meta["rng"], label)
    return iteration


# --- arrays ------------------------------------------------------------------------
class _Arrays:
    """Checked reads of a state's arrays: shape, kind of value and range, each failure
    one :class:`SnapshotError` naming the array (and the first bad element)."""

    def __init__(self, arrays: Mapping[str, np.ndarray], label: str) -> None:
        self.arrays, self.label = arrays, label

    def get(self, name: str, shape: tuple[int | None, ...], kinds: str, what: str
            ) -> np.ndarray:
        a = np.asarray(self.arrays[name])
        if a.ndim != len(shape) or any(s is not None and s != d
                                       for s, d in zip(shape, a.shape, strict=True)):
            want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
            raise SnapshotError(f"{self.label}: {name} has shape {a.shape}: expected {want}")
        if a.dtype.kind not in kinds:
            raise SnapshotError(f"{self.label}: {name} holds {a.dtype} values: expected {what}")
        return a

    def bad(self, name: str, a: np.ndarray, wrong: np.ndarray, accepted: str) -> None:
        if wrong.any():
            at = tuple(int(i) for i in np.argwhere(wrong)[0])
            where = ", ".join(map(str, at))
            value = a[at].tolist()
            raise SnapshotError(f"{self.label}: {name}[{where}]={value}: expected {accepted}")

    def ints(self, name: str, shape: tuple[int | None, ...], lo: int, hi: int,
             meaning: str = "") -> np.ndarray:
        a = self.get(name, shape, "iu", "integers")
        accepted = range_text("an integer", lo, hi) + (f" {meaning}" if meaning else "")
        self.bad(name, a, (a < lo) | (a > hi), accepted)
        return a.astype(np.int64)

    def bools(self, name: str, n: int) -> np.ndarray:
        return self.get(name, (n,), "b", "true or false")

    def floats(self, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
        a = self.get(name, shape, "f", "finite numbers")
        self.bad(name, a, ~np.isfinite(a), "a finite number")
        return a


def _check_ledger(col: _Arrays, iteration: int, strains: int) -> np.ndarray:
    """The ledger columns; returns the ledger's fates."""
    m = len(np.asarray(col.arrays["ledger_id"]).reshape(-1))
    ids = col.ints("ledger_id", (m,), 0, max(m - 1, 0))
    col.bad("ledger_id", ids, ids != np.arange(m), "the row's own index (ids 0 .. m-1)")
    for name in ("ledger_parent", "ledger_daughter_a", "ledger_daughter_b"):
        col.ints(name, (m,), -1, m - 1, "(-1 or a cell id)")
    col.ints("ledger_strain", (m,), 0, strains - 1, "(the scene's strains)")
    col.ints("ledger_birth_iteration", (m,), 0, iteration, "(the iteration now at most)")
    col.ints("ledger_fate_iteration", (m,), -1, iteration, "(-1 while alive)")
    col.ints("ledger_fate_role", (m,), -1, TRANSCONJUGANT, "(-1 while alive, else a role)")
    return col.ints("ledger_fate", (m,), 0, 2, "(alive 0, divided 1, washed out 2)")


def _check_cells(col: _Arrays, fate: np.ndarray, strains: int, species: int) -> np.ndarray:
    """The cell rows against the ledger; returns the cell ids."""
    n, m = len(np.asarray(col.arrays["cell_id"]).reshape(-1)), len(fate)
    ids = col.ints("cell_id", (n,), 0, m - 1, "(a ledger id)")
    if not np.array_equal(np.sort(ids), np.flatnonzero(fate == ALIVE)):
        raise SnapshotError(f"{col.label}: cell_id: expected the ids of the ledger's living "
                            "cells (ledger_fate 0), each once")
    ledger = {k: np.asarray(col.arrays[f"ledger_{k}"]).astype(np.int64)[ids]
              for k in ("strain", "parent")}
    strain = col.ints("cell_strain", (n,), 0, strains - 1, "(the scene's strains)")
    col.bad("cell_strain", strain, strain != ledger["strain"], "the ledger's ledger_strain")
    parent = col.ints("cell_parent", (n,), -1, m - 1, "(-1 or a cell id)")
    col.bad("cell_parent", parent, parent != ledger["parent"], "the ledger's ledger_parent")
    role = col.ints("cell_role", (n,), 0, TRANSCONJUGANT, _ROLES)
    plasmid = col.bools("cell_plasmid", n)
    col.bad("cell_plasmid", plasmid, plasmid != (role != RECIPIENT),
            "true exactly for donors and transconjugants")
    partner = col.ints("cell_partner", (n,), NO_PARTNER, TRANSCONJUGANT,
                       "(-1, or the role that gave a transconjugant its plasmid)")
    col.bad("cell_partner", partner, (partner != NO_PARTNER) != (role == TRANSCONJUGANT),
            "-1 exactly for donors and recipients")
    for pole in ("cell_elong_a", "cell_elong_b"):
        col.ints(pole, (n,), 0, _MAX_ELONGATION, "(lattice units)")
    col.ints("cell_age", (n,), 0, INT64_MAX, "(iterations)")
    col.floats("cell_program", (n, species))
    col.bools("cell_conjugating", n)
    for name, shape in (("body_position", (n, 2)), ("body_angle", (n,)),
                        ("body_velocity", (n, 2)), ("body_angular_velocity", (n,))):
        col.floats(name, shape)
    return ids


def _check_pili(col: _Arrays, ids: np.ndarray, c_time: int) -> None:
    pairs = col.ints("spring_cells", (None, 2), 0, INT64_MAX, "(cell ids)")
    col.ints("spring_remaining", (len(pairs),), 1, c_time, "(iterations left, c_time at most)")
    col.bad("spring_cells", pairs, ~np.isin(pairs, ids), "the id of a living cell")
    members = pairs.reshape(-1)
    if len(np.unique(members)) != len(members):
        raise SnapshotError(f"{col.label}: spring_cells: expected each cell in one pilus at "
                            "most (a pilus joins two different cells)")
    conjugating = np.asarray(col.arrays["cell_conjugating"])
    col.bad("cell_conjugating", conjugating, conjugating != np.isin(ids, members),
            "true exactly for the cells of spring_cells")


def check_state(meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray], *, strains: int,
                species: int, c_time: int, stages: Sequence[str], label: str) -> None:
    """Raise :class:`SnapshotError` naming the field unless every field of the state is
    in its range and consistent with the rest (see the module docstring); ``strains``:
    the scene's strains, ``species``: the program's (0 without), ``c_time``: the pilus
    lifetime, ``stages``: the stage names."""
    iteration = _check_meta(meta, strains, stages, label)
    missing = [k for k in ARRAY_KEYS if k not in arrays]
    unknown = sorted(set(arrays) - set(ARRAY_KEYS))
    if missing or unknown:
        raise SnapshotError(f"{label}: arrays " + "; ".join(
            [f"missing: {', '.join(missing)}"] * bool(missing)
            + [f"unknown: {', '.join(unknown)}"] * bool(unknown)))
    col = _Arrays(arrays, label)
    fate = _check_ledger(col, iteration, strains)
    ids = _check_cells(col, fate, strains, species)
    _check_pili(col, ids, c_time)
