"""The envs' spaces: observation spaces from a layout, and actions checked against a space.

A bad action (outside the space, wrong shape or type, NaN) is a ``ValueError``
naming the action, the space and, where there is one, the agent; nothing is
clipped.  Plain numbers are accepted where they fit (``0.0`` for a
one-component Box, ``np.int64(1)`` for a Discrete).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from .observation import IMAGE_MAX, ObservationLayout

__all__ = ["observation_space", "box_action", "discrete_action"]


def observation_space(layout: ObservationLayout) -> spaces.Space:
    """The float32 [0, 1] space of ``layout``: one flat ``Box`` or
    ``Dict({"grid": Box(C, H, W), "scalars": Box(S)})``; with ``layout.image`` the
    grid is ``Box(0, 255, (C, H, W), uint8)``; without ``layout.grid``
    ``Dict({"scalars": Box(S)})`` (flat: ``Box(S)``)."""
    if layout.flat:
        return spaces.Box(0.0, 1.0, (layout.size,), dtype=np.float32)
    if not layout.grid:
        return spaces.Dict(
            {"scalars": spaces.Box(0.0, 1.0, (len(layout.scalars),), dtype=np.float32)})
    shape = (len(layout.channels), *layout.grid_shape)
    if layout.image:
        grid = spaces.Box(0, IMAGE_MAX, shape, dtype=np.uint8)
    else:
        grid = spaces.Box(0.0, 1.0, shape, dtype=np.float32)
    scalars = spaces.Box(0.0, 1.0, (len(layout.scalars),), dtype=np.float32)
    return spaces.Dict({"grid": grid, "scalars": scalars})


def _refused(action: Any, space: spaces.Space, why: str, agent: str | None,
             note: str) -> ValueError:
    if agent is not None:
        where = f"of agent {agent!r} is not in its action space {space}"
    else:
        where = f"is not in the action space {space}"
    return ValueError(f"action={action!r} {where}{f' ({note})' if note else ''}: {why}")


def box_action(action: Any, space: spaces.Box, *, agent: str | None = None,
               note: str = "") -> np.ndarray:
    """``action`` as a float64 array of the 1-D Box ``space``'s shape, or ValueError
    naming the action, the space, ``agent`` and ``note`` (e.g. the action mode)."""
    shape = space.shape
    size = int(np.prod(shape))
    try:
        raw = np.asarray(action)
        if raw.dtype.kind not in "iuf":
            raise TypeError(raw.dtype)
        a = raw.astype(np.float64)
    except (TypeError, ValueError):
        raise _refused(action, space, f"expected {size} real number(s)", agent, note) from None
    if a.shape != shape:
        if a.size == size and a.ndim <= 1:
            a = a.reshape(shape)
        else:
            raise _refused(action, space, f"expected shape {shape}, got {a.shape}", agent, note)
    if np.isnan(a).any():
        raise _refused(action, space, "NaN is not an action", agent, note)
    if (a < space.low).any() or (a > space.high).any():
        lo, hi = float(space.low.min()), float(space.high.max())
        raise _refused(action, space, f"each component must lie in [{lo:g}, {hi:g}]",
                       agent, note)
    return a


def discrete_action(action: Any, space: spaces.Discrete, *, agent: str | None = None,
                    note: str = "", meaning: str = "") -> int:
    """``action`` as an int of the Discrete ``space`` (one integer, or a one-element
    array), or ValueError naming the action, the space, ``agent`` and ``note``;
    ``meaning`` (e.g. ``"0 (wait) or 1 (mix)"``) says what the values do."""
    lo, n = int(space.start), int(space.n)
    accepted = meaning or f"an integer in [{lo}, {lo + n - 1}]"
    value = action
    if isinstance(action, np.ndarray):
        if action.size != 1 or action.ndim > 1:
            raise _refused(action, space, f"expected one integer: {accepted}", agent, note)
        value = action.reshape(()).item()
    if isinstance(value, (bool, np.bool_)):
        raise _refused(action, space, f"expected an integer, not a bool: {accepted}", agent,
                       note)
    if isinstance(value, (float, np.floating)) and math.isnan(value):
        raise _refused(action, space, "NaN is not an action", agent, note)
    if not isinstance(value, (int, np.integer)):
        raise _refused(action, space, f"expected an integer, got {type(value).__name__}: "
                                      f"{accepted}", agent, note)
    if not lo <= value < lo + n:
        raise _refused(action, space, f"expected {accepted}", agent, note)
    return int(value)
