"""Wash-out (stage 6): cells leave the domain through its open boundaries.

A non-conjugating cell whose centre lies beyond an open stretch's margin line
(within ``washout_margin`` of the window edge, along that stretch) is removed;
so is any cell whose centre has left the window altogether (e.g. dragged past
an open end on its pilus), whose pilus then breaks (its transfer was done when
it formed).  Each removal is recorded in the ledger with the cell's role.

:class:`OpenBoundaries` is the geometry of those tests, built once per scene;
:class:`WashOut` is the stage.  From :data:`WASHOUT_QUERY_CELLS` cells on, the
stage first asks pymunk's spatial index for the cells reaching into four strips
along the edges and usually reads no cell state at all.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pymunk

from .params import Parameters
from .scene import Scene
from .world import CELLS_ONLY

if TYPE_CHECKING:
    from .simulator import Simulator

__all__ = ["OpenBoundaries", "WashOut", "WASHOUT_QUERY_CELLS"]

#: From this many cells on, wash-out looks for candidates with pymunk's spatial
#: index instead of reading every cell's position (at 2250 cells 0.017 instead of
#: 0.14 ms per iteration; in a small scene the bulk read is the cheaper one).
WASHOUT_QUERY_CELLS = 512


class OpenBoundaries:
    """The wash-out tests of a scene as arrays, one entry per open stretch.

    ``coord`` (0 = x, 1 = y) is the coordinate a stretch bounds; a centre with
    ``xy[coord] * sign > limit`` lies beyond its margin line; ``along`` is the
    other coordinate, which must lie in ``[lo, hi]``.  ``window`` is the
    domain's (width, height); ``strips`` four bounding boxes along the edges
    that every cell leaving this iteration reaches into (see :meth:`_strips`).
    """

    def __init__(self, scene: Scene, params: Parameters) -> None:
        m, w, h = params.washout_margin, scene.width, scene.height
        rows = []
        for b in scene.open_boundaries:
            coord = 0 if b.side in ("left", "right") else 1
            lo, hi = b.lo, b.hi
            if lo <= 0 and hi >= (h if coord == 0 else w):  # a whole side: no range test
                lo, hi = -np.inf, np.inf
            if b.side in ("left", "bottom"):
                rows.append((coord, -1.0, -m, 1 - coord, lo, hi))
            else:
                rows.append((coord, 1.0, (w if coord == 0 else h) - m, 1 - coord, lo, hi))
        cols = list(zip(*rows, strict=True)) if rows else [()] * 6
        self.coord = np.array(cols[0], dtype=np.intp)
        self.sign, self.limit = np.array(cols[1]), np.array(cols[2])
        self.along = np.array(cols[3], dtype=np.intp)
        self.lo, self.hi = np.array(cols[4]), np.array(cols[5])
        #: (coordinate, sign, limit) of each stretch's margin line, as floats.
        self.margin_lines = tuple(zip(self.coord.tolist(), self.sign.tolist(),
                                      self.limit.tolist(), strict=True))
        self.window = np.array([scene.width, scene.height])
        self.strips = self._strips(scene, params)

    def __len__(self) -> int:
        return len(self.coord)

    @staticmethod
    def _strips(scene: Scene, params: Parameters) -> tuple[pymunk.BB, ...]:
        """Four bounding boxes along the window's edges: beyond each edge's innermost
        margin line (the window edge where no stretch is open), widened by how far
        a cell's centre may have moved since pymunk last updated its shape's box (a
        division moves daughter A by up to half a length; growth by half a unit)."""
        w, h = scene.width, scene.height
        m = params.washout_margin
        edge = {"left": 0.0, "right": 0.0, "bottom": 0.0, "top": 0.0}
        for b in scene.open_boundaries:
            edge[b.side] = m
        pad = params.length + 2.0 * params.width
        far = 1e9 + 10.0 * max(w, h)
        return (pymunk.BB(-far, -far, edge["left"] + pad, far),
                pymunk.BB(w - edge["right"] - pad, -far, far, far),
                pymunk.BB(-far, -far, far, edge["bottom"] + pad),
                pymunk.BB(-far, h - edge["top"] - pad, far, far))

    def inside(self, xy: np.ndarray) -> bool:
        """Whether every centre of ``xy`` lies within the window and every margin line
        (four 1-d reductions over the colony's bounding box)."""
        x, y = xy[:, 0], xy[:, 1]
        low, high = (float(x.min()), float(y.min())), (float(x.max()), float(y.max()))
        return (low[0] >= 0.0 and low[1] >= 0.0 and high[0] <= self.window[0]
                and high[1] <= self.window[1]
                and not any((high[c] if s > 0 else -low[c]) > m
                            for c, s, m in self.margin_lines))

    def beyond(self, xy: np.ndarray) -> np.ndarray:
        """Per centre: beyond the margin line of an open stretch, and within it."""
        a = xy[:, self.along]
        return ((xy[:, self.coord] * self.sign > self.limit) & (a >= self.lo)
                & (a <= self.hi)).any(axis=1)

    def outside_window(self, xy: np.ndarray) -> np.ndarray:
        """Per centre: outside the window ``[0, width] x [0, height]``."""
        return ((xy < 0.0) | (xy > self.window)).any(axis=1)


class WashOut:
    """Stage 6: remove the cells that left through an open boundary (see the module)."""

    def __init__(self, sim: Simulator) -> None:
        self.sim = sim
        self.boundaries = OpenBoundaries(sim.scene, sim.params)

    def __call__(self) -> None:
        sim, bounds = self.sim, self.boundaries
        if sim.cells.n == 0 or len(bounds) == 0:
            return
        cand, xy = self._candidates()
        if cand is None:
            return
        out = bounds.beyond(xy)
        conjugating = sim.cells.conjugating[cand]
        out &= ~conjugating  # a pilus holds a cell in the margin band...
        # ...but a cell whose centre is outside the window has left the domain: its
        # pilus breaks and it is washed out too
        gone = bounds.outside_window(xy)
        if gone.any():
            held = gone & conjugating
            if held.any():
                sim.release_pili(sim.pili.holding(sim.cells.id[cand[held]]))
            out |= gone
        rows = cand[out]
        if len(rows):
            sim.remove_rows(rows)

    def _candidates(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Rows that may have left and their centres; ``(None, None)`` if none can."""
        sim, world = self.sim, self.sim.world
        if sim.cells.n >= WASHOUT_QUERY_CELLS and not world.has_state():
            # A big colony: the cells whose shape reaches into a strip along the edges
            # (beyond the margin lines or the window), found by pymunk's spatial index.
            # Usually none, and then the stage reads no cell state at all.
            found: set[int] = set()
            for bb in self.boundaries.strips:
                found.update(s.body.cid for s in world.space.bb_query(bb, CELLS_ONLY))
            if not found:
                return None, None
            if len(found) <= 64:
                cand = np.sort(sim.row_of_id[np.fromiter(found, dtype=np.int64)])
                xy = np.array([tuple(world.bodies[r].position) for r in cand.tolist()])
                return cand, xy
        # a small colony, or many candidates: one bulk read
        xy = world.positions()
        if self.boundaries.inside(xy):  # fast path: nobody leaves
            return None, None
        return np.arange(sim.cells.n), xy
