"""Input checks: the one place that decides whether a value is an accepted number.

Every public entry point (parameters, scenes, sweep specs, the simulator's
runtime controls, env arguments) checks its numbers here, so a bad value gets
the same kind of message everywhere: the name, the value and the accepted
range, as ``"p_d=1.5: expected a finite number in [0, 1]"``.  Nothing is
clamped.  ``error`` picks the exception class (:class:`ValueError` or one of
its subclasses: ``ParameterError``, ``SceneError``, ``SweepError``).

Numbers are Python or numpy ints and floats; bools are refused (``True`` is
not a count).  A float with an integral value (``30.0``) is accepted as an
integer by :func:`integer` only with ``integral_floats=True``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["number", "integer", "range_text", "is_real"]


def is_real(value: Any) -> bool:
    """Whether ``value`` is a real number type (int or float, Python or numpy), not a bool."""
    return not isinstance(value, (bool, np.bool_)) and isinstance(
        value, (int, float, np.integer, np.floating))


def range_text(kind: str = "a finite number", lo: float | None = None,
               hi: float | None = None, lo_open: bool = False, hi_open: bool = False) -> str:
    """What is accepted, in words: ``"a finite number in (0, inf)"``, ``"an integer >= 1"``."""
    if lo is None and hi is None:
        return kind
    if hi is None:
        return f"{kind} {'>' if lo_open else '>='} {lo:g}"
    if lo is None:
        return f"{kind} {'<' if hi_open else '<='} {hi:g}"
    return f"{kind} in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def _fail(name: str, value: Any, accepted: str, unit: str, error: type[Exception]
          ) -> Exception:
    return error(f"{name}={value!r}: expected {accepted}{f' ({unit})' if unit else ''}")


def number(name: str, value: Any, *, lo: float | None = None, hi: float | None = None,
           lo_open: bool = False, hi_open: bool = False, unit: str = "",
           error: type[Exception] = ValueError) -> float:
    """``value`` as a float if it is a finite real number in the range, else ``error``
    naming ``name``, the value and the range (``unit`` is added in brackets)."""
    accepted = range_text("a finite number", lo, hi, lo_open, hi_open)
    if not is_real(value):
        raise _fail(name, value, accepted, unit, error)
    v = float(value)
    if (not math.isfinite(v) or (lo is not None and (v <= lo if lo_open else v < lo))
            or (hi is not None and (v >= hi if hi_open else v > hi))):
        raise _fail(name, value, accepted, unit, error)
    return v


def integer(name: str, value: Any, *, lo: int | None = None, hi: int | None = None,
            unit: str = "", integral_floats: bool = False,
            error: type[Exception] = ValueError) -> int:
    """``value`` as an int if it is an integer in ``[lo, hi]``, else ``error`` naming it.

    ``integral_floats``: also take a float with an integral value (``30.0``)."""
    accepted = range_text("an integer", lo, hi)
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    if not ok and integral_floats and is_real(value):
        ok = math.isfinite(value) and float(value).is_integer()
    if not ok or (lo is not None and value < lo) or (hi is not None and value > hi):
        raise _fail(name, value, accepted, unit, error)
    return int(value)
