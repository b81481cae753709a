"""Division (stage 3): full-length cells split into two daughters of birth length.

A cell whose total elongation has reached ``length`` (it measures
``2*length``) and that is not conjugating divides: its two daughters lie end to
end along its axis with a gap of ``DIVISION_GAP * width`` between them, each
turned by a uniform random angle of at most ``division_angle`` degrees, with the
mother's velocity.  Daughters inherit role, plasmid, partner, strain and a copy
of the program state; the ledger records the mother as divided.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .placement import DIVISION_GAP

if TYPE_CHECKING:
    from .simulator import Simulator

__all__ = ["Division"]


class Division:
    """Stage 3.  :attr:`due`: test every row this iteration even off a growth tick
    (set at the start and whenever a pilus is removed: a freed full-length cell
    may divide at once)."""

    def __init__(self, sim: Simulator) -> None:
        self.sim = sim
        self.due = True

    def __call__(self) -> None:
        sim = self.sim
        cells, p = sim.cells, sim.params
        # a cell becomes ready only when it grows (the elongation stage of the
        # previous iteration, at a growth tick) or when its pilus goes: otherwise the
        # test over every row cannot find anyone new
        if not self.due and sim.iteration % p.growth_speed != 0:
            return
        self.due = False
        ready = np.flatnonzero((cells.elongation >= p.length) & ~cells.conjugating)
        if len(ready):
            self.divide(ready)

    def divide(self, ready: np.ndarray) -> None:
        """Split the cells of rows ``ready`` now."""
        sim = self.sim
        cells, p, world = sim.cells, sim.params, sim.world
        pos = world.positions()[ready]
        ang = world.angles()[ready]
        vel = world.velocities()[ready].tolist()
        omega = world.angular_velocities()[ready].tolist()
        extent = p.length + cells.elongation[ready]
        turn = sim.rng.uniform(-1.0, 1.0, size=(len(ready), 2)) * math.radians(
            p.division_angle)
        # daughters end to end along the mother's axis, a small gap between them
        offset = 0.5 * (extent - p.length) + 0.5 * DIVISION_GAP * p.width
        axis = np.stack([np.cos(ang), np.sin(ang)], axis=1) * offset[:, None]
        centre_a, centre_b = (pos - axis).tolist(), (pos + axis).tolist()
        angle_a, angle_b = (ang + turn[:, 0]).tolist(), (ang + turn[:, 1]).tolist()
        # ids in the order a one-by-one division gives them: (A, B) per mother
        mothers = cells.id[ready].copy()
        new_ids = sim.ledger.new_cells(np.repeat(mothers, 2),
                                       np.repeat(cells.strain[ready], 2), sim.iteration)
        ida, idb = new_ids[0::2], new_ids[1::2]
        sim.row_of_id.reserve(int(new_ids[-1]))
        for k, row in enumerate(ready.tolist()):
            body = world.bodies[row]            # the mother's body becomes daughter A
            body.position = centre_a[k]
            body.angle = angle_a[k]
            body.cid = int(ida[k])
            world.add_cell(*centre_b[k], angle_b[k], p.length, vel[k], omega[k],
                           cid=int(idb[k]))
        sim.ledger.divided(mothers, ida, idb, cells.role[ready], sim.iteration)
        rows_b = cells.append_copies(ready)     # B inherits role, plasmid, program, ...
        for rows, ids in ((ready, ida), (rows_b, idb)):
            cells.id[rows] = ids
            cells.parent[rows] = mothers
            cells.elong_a[rows] = 0
            cells.elong_b[rows] = 0
            cells.age[rows] = 0
            sim.row_of_id[ids] = rows
        sim.row_of_id[mothers] = -1
        # resized in place: removing and re-adding a shape costs pymunk a pass over
        # every cached contact (O(N) per division); the price is that daughter A's
        # contacts warm-start from the mother's for one step
        world.set_lengths(ready, np.full(len(ready), p.length))
        world.invalidate()
        sim.check_row_order()
