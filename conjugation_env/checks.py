"""Input checks: the one place that decides whether a value is an accepted number.

Every public entry point (parameters, scenes, sweep specs, the simulator's
runtime controls, env arguments) checks its inputs here, so a bad value gets
the same kind of message everywhere: the name, the value and the accepted
range, as ``"p_d=1.5: expected a finite number in [0, 1]"``.  Nothing is
clamped.  ``error`` picks the exception class (:class:`ValueError` or one of
its subclasses: ``ParameterError``, ``SceneError``, ``SweepError``);
``context`` is put in front of the message (``"scene 'traps'"`` gives
``"scene 'traps': minutes=-5: expected a finite number > 0"``).

Numbers are Python or numpy ints and floats; bools are refused (``True`` is
not a count).  A float with an integral value (``30.0``) is accepted as an
integer by :func:`integer` only with ``integral_floats=True``.  Ranges are
written as inequalities (``"> 0"``, ``">= 1"``), or with ``interval=True``
always in interval notation (``"in (0, inf)"``, ``"in [1, inf)"``), as the
parameter table writes them.  :func:`choice` and :func:`boolean` check the
other kinds of value a file holds: a name from a fixed list, and a flag.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["number", "integer", "choice", "boolean", "range_text", "choice_text", "is_real"]


def is_real(value: Any) -> bool:
    """Whether ``value`` is a real number type (int or float, Python or numpy), not a bool."""
    return not isinstance(value, (bool, np.bool_)) and isinstance(
        value, (int, float, np.integer, np.floating))


def range_text(kind: str = "a finite number", lo: float | None = None,
               hi: float | None = None, lo_open: bool = False, hi_open: bool = False,
               *, interval: bool = False) -> str:
    """What is accepted, in words: ``"a finite number in (0, 1]"``, ``"an integer >= 1"``.

    ``interval``: write a half-bounded range as an interval too, its open end
    as ``inf`` (``"an integer in [1, inf)"``; infinity itself is never accepted).
    """
    if lo is None and hi is None:
        return kind
    if interval or (lo is not None and hi is not None):
        left = "(" if lo_open or lo is None else "["
        right = ")" if hi_open or hi is None else "]"
        lo_s = "-inf" if lo is None else _bound_text(lo)
        hi_s = "inf" if hi is None else _bound_text(hi)
        return f"{kind} in {left}{lo_s}, {hi_s}{right}"
    if hi is None:
        return f"{kind} {'>' if lo_open else '>='} {_bound_text(lo)}"
    return f"{kind} {'<' if hi_open else '<='} {_bound_text(hi)}"


def _bound_text(bound: float) -> str:
    """A range's end as written: an int exactly (``9223372036854775807``), a float short
    (``1e+06``)."""
    return str(bound) if isinstance(bound, (int, np.integer)) else f"{bound:g}"


def choice_text(choices: Sequence[Any]) -> str:
    """The accepted names, in words: ``"one of 'random', 'lattice', 'even'"``."""
    return "one of " + ", ".join(repr(c) for c in choices)


def _fail(name: str, value: Any, accepted: str, unit: str, context: str,
          error: type[Exception]) -> Exception:
    where = f"{context}: " if context else ""
    return error(f"{where}{name}={value!r}: expected {accepted}{f' ({unit})' if unit else ''}")


def number(name: str, value: Any, *, lo: float | None = None, hi: float | None = None,
           lo_open: bool = False, hi_open: bool = False, unit: str = "",
           interval: bool = False, context: str = "",
           error: type[Exception] = ValueError) -> float:
    """``value`` as a float if it is a finite real number in the range, else ``error``
    naming ``name``, the value and the range (``unit`` is added in brackets)."""
    accepted = range_text("a finite number", lo, hi, lo_open, hi_open, interval=interval)
    if not is_real(value):
        raise _fail(name, value, accepted, unit, context, error)
    v = float(value)
    if (not math.isfinite(v) or (lo is not None and (v <= lo if lo_open else v < lo))
            or (hi is not None and (v >= hi if hi_open else v > hi))):
        raise _fail(name, value, accepted, unit, context, error)
    return v


def integer(name: str, value: Any, *, lo: int | None = None, hi: int | None = None,
            unit: str = "", integral_floats: bool = False, interval: bool = False,
            context: str = "", error: type[Exception] = ValueError) -> int:
    """``value`` as an int if it is an integer in ``[lo, hi]``, else ``error`` naming it.

    ``integral_floats``: also take a float with an integral value (``30.0``)."""
    accepted = range_text("an integer", lo, hi, interval=interval)
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    if not ok and integral_floats and is_real(value):
        ok = math.isfinite(value) and float(value).is_integer()
    if not ok or (lo is not None and value < lo) or (hi is not None and value > hi):
        raise _fail(name, value, accepted, unit, context, error)
    return int(value)


def choice(name: str, value: Any, choices: Sequence[Any], *, context: str = "",
           error: type[Exception] = ValueError) -> Any:
    """``value`` if it is one of ``choices``, else ``error`` naming ``name``, the value
    and the accepted names.  Compared by kind as well as value: ``1`` is not ``"1"``,
    and ``True`` is not ``1``."""
    if not any(isinstance(value, type(c)) and isinstance(value, bool) == isinstance(c, bool)
               and value == c for c in choices):
        raise _fail(name, value, choice_text(choices), "", context, error)
    return value


def boolean(name: str, value: Any, *, context: str = "",
            error: type[Exception] = ValueError) -> bool:
    """``value`` if it is a bool (Python or numpy), else ``error`` naming it (``1`` and
    ``"yes"`` are refused: a file says ``true`` or ``false``)."""
    if not isinstance(value, (bool, np.bool_)):
        raise _fail(name, value, "true or false", "", context, error)
    return bool(value)
