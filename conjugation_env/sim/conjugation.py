"""Conjugation (stage 5): Bernoulli trials of the plasmid carriers; a success builds a pilus.

A cell that carries the plasmid, is not conjugating, may donate and is past
infancy (elongation > ``cell_infancy * length``) makes one trial per
iteration: probability ``p_d`` for a donor, ``p_t1`` for a transconjugant that
got the plasmid from a donor, ``p_t2`` for one that got it from a
transconjugant (under a conjugation effort e, ``1 - (1 - p)**e``).  A success
picks a random touching cell (walls never); if that mate is free and has no
plasmid (entry exclusion), a pilus joins them for ``c_time`` iterations and the
mate becomes a transconjugant at once (its program state starts from zero: the
plasmid is copied, not the state).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .cells import TRANSCONJUGANT

if TYPE_CHECKING:
    from .simulator import Simulator

__all__ = ["Conjugation"]


class Conjugation:
    """Stage 5 (see the module docstring)."""

    def __init__(self, sim: Simulator) -> None:
        self.sim = sim
        p = sim.params
        #: Whether a plasmid carrier of each role may donate (recipients never do).
        self.may_donate = np.array([True, False, p.transconjugants_donate])
        #: Trial probability per iteration at [4*role + partner's role + 1]: a donor
        #: p_d; a transconjugant p_t1 if its plasmid came from a donor, else p_t2.
        self.trial_probability = np.array(
            [p.p_d] * 4 + [0.0] * 4 + [p.p_t2, p.p_t1, p.p_t2, p.p_t2])

    def __call__(self) -> None:
        sim = self.sim
        cells, p = sim.cells, sim.params
        # free plasmid carriers first (few in most scenes), then the other tests on them
        eligible = np.flatnonzero(cells.plasmid & ~cells.conjugating)
        if len(eligible) == 0:
            return
        role = cells.role[eligible]
        may = (cells.elong_a[eligible] + cells.elong_b[eligible]) > p.cell_infancy * p.length
        may &= self.may_donate[role]
        eligible = eligible[may]
        if len(eligible) == 0:
            return
        # the trial probability by (role, partner's role): p_d, p_t1 or p_t2
        prob = self.trial_probability[role[may] * 4 + cells.partner[eligible] + 1]
        if sim.strain_modulated:  # effort e: the chance of e independent trials
            prob = 1.0 - (1.0 - prob) ** sim.strain_conjugation[cells.strain[eligible]]
        success = eligible[sim.rng.random(len(eligible)) < prob]
        if len(success) == 0:
            return
        for row, mates in zip(success.tolist(), self.mates(success), strict=True):
            if len(mates) == 0:
                continue
            mate = int(mates[sim.rng.integers(len(mates))])
            if cells.conjugating[row] or cells.conjugating[mate] or cells.plasmid[mate]:
                continue  # busy, or entry exclusion
            self.start(row, mate)

    def mates(self, rows: np.ndarray) -> list[np.ndarray]:
        """Rows of the cells touching each of ``rows``, sorted (pymunk's contact order
        depends on memory addresses, so sorting keeps runs deterministic)."""
        sim = self.sim
        # a few cells: read their own arbiters (about 36 us a cell at 2000 cells);
        # more: one bulk read of every contact (about 0.6 us per cell of the colony)
        if len(rows) <= max(16, sim.cells.n // 64):
            return [np.sort(sim.row_of_id[sim.world.touching_cells(r)]) for r in rows]
        ra, rb, _ = sim.world.contacts()
        keep = (ra >= 0) & (rb >= 0)
        ra, rb = ra[keep], rb[keep]
        wanted = np.zeros(sim.cells.n, dtype=bool)
        wanted[rows] = True
        keep = wanted[ra] | wanted[rb]
        ra, rb = ra[keep], rb[keep]
        return [np.sort(np.concatenate([rb[ra == r], ra[rb == r]])) for r in rows]

    def start(self, donor_row: int, mate_row: int) -> None:
        """A pilus from ``donor_row`` to ``mate_row``; the mate gets the plasmid now."""
        sim = self.sim
        cells, p = sim.cells, sim.params
        sim.pili.add(sim.world.add_pilus(donor_row, mate_row), int(cells.id[donor_row]),
                     int(cells.id[mate_row]), p.c_time)
        cells.conjugating[donor_row] = True
        cells.conjugating[mate_row] = True
        cells.plasmid[mate_row] = True
        cells.role[mate_row] = TRANSCONJUGANT
        cells.partner[mate_row] = cells.role[donor_row]
        if cells.n_species:
            cells.program[mate_row] = 0.0  # the plasmid is copied, not the state
        sim.conjugations += 1
        sim.conjugations_by_strain[cells.strain[donor_row]] += 1
