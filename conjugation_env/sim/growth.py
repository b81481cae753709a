"""Elongation (stage 4): every ``growth_speed`` iterations, unpressured cells grow one unit.

Pressure is the paper's: the number of touching shapes (cells, walls,
columns), growth delayed at or above ``max_overlap``; and this project's
compression guard (:mod:`.pressure`): a chain pressure (overlap beyond the
solver's slop, the cell's own plus ``compression_transmission`` times its
neighbours' mean) above ``max_compression`` cell widths also delays it.  A cell
that grows gains one lattice unit at a random pole and keeps its far tip: its
centre moves half a unit toward the new growth.  Under a growth modulation g
(:meth:`Simulator.set_strain_modulation`) an unpressured cell grows with chance g.
Every unpressured cell at a tick counts as a growth opportunity of its strain
(``Simulator.growth_trials_by_strain``; no random number is drawn for it).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .pressure import chain_pressure, contact_pressure

if TYPE_CHECKING:
    from .simulator import Simulator

__all__ = ["Elongation"]


class Elongation:
    """Stage 4 (see the module docstring)."""

    def __init__(self, sim: Simulator) -> None:
        self.sim = sim

    def __call__(self) -> None:
        sim = self.sim
        p = sim.params
        if (sim.iteration + 1) % p.growth_speed != 0 or sim.cells.n == 0:
            return
        rows = self.unpressured()
        strain = sim.cells.strain[rows]
        sim.growth_trials_by_strain += np.bincount(strain,
                                                   minlength=len(sim.growth_trials_by_strain))
        if sim.strain_modulated and len(rows):  # growth modulation: grow with chance g
            rows = rows[sim.rng.random(len(rows)) < sim.strain_growth[strain]]
        self.grow(rows)

    def unpressured(self) -> np.ndarray:
        """Rows free to grow now: below both pressure limits and not yet full length."""
        sim = self.sim
        cells, world, p = sim.cells, sim.world, sim.params
        n = cells.n
        ra, rb, depth = world.contacts()
        touching, _ = contact_pressure(n, ra, rb, depth)
        free = touching < p.max_overlap
        if p.compression_guard:
            pressure = chain_pressure(n, ra, rb, depth, world.space.collision_slop,
                                      p.compression_transmission)
            free &= pressure <= p.max_compression * 2 * p.width
        if not p.conjugating_cells_grow:
            free &= cells.elongation < math.ceil(p.length)
        return np.flatnonzero(free)

    def grow(self, rows: np.ndarray) -> None:
        """One lattice unit at a random pole for each of ``rows``."""
        if len(rows) == 0:
            return
        sim = self.sim
        cells, world, p = sim.cells, sim.world, sim.params
        pole_b = sim.rng.random(len(rows)) < 0.5
        cells.elong_a[rows[~pole_b]] += 1
        cells.elong_b[rows[pole_b]] += 1
        # the rod keeps its far tip: the centre moves half a unit toward the new growth
        xy = world.positions().copy()
        sign = np.where(pole_b, 0.5, -0.5)
        ang = world.angles()[rows]
        xy[rows, 0] += sign * np.cos(ang)
        xy[rows, 1] += sign * np.sin(ang)
        world.set_lengths(rows, p.length + cells.elongation[rows])
        world.set_positions(xy)
