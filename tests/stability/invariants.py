"""One checker for the invariants every stability test asserts all along a run."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from conjugation_env.sim import Simulator
from conjugation_env.sim.metrics import sample_metrics
from conjugation_env.validation.reference_stats import cell_axes, overlap_shares

Rect = tuple[float, float, float, float]


class InvariantChecker:
    """Call :meth:`check` every k iterations; it asserts, and records the worst values.

    * no NaN or inf in positions, velocities, angles, angular velocities, program state;
    * every cell centre inside one of ``regions`` (rectangles x0, y0, x1, y1: the
      fluid-filled part of the scene, so a centre there has not crossed a wall);
      ``None``: inside the domain;
    * with ``escape_grace``: a cell centre may be outside ``regions`` (a cell just
      carried past an open boundary, washed out at the next iteration) but never
      at two checks in a row;
    * ``overlap_max`` (metrics: the deepest contact, in cell widths 2*width) at most
      ``overlap_bound``;
    * the overlap area over the whole colony (each pair once, over the total cell
      area): its mean over the checks at most ``mean_overlap_bound`` (default 0.042:
      the most the reference code's own pipe holds at 900 minutes, 3.7 % on average;
      asserted by :meth:`run` at the end, or :meth:`assert_mean_overlap`) and at no
      check above ``peak_overlap_bound`` (0.07); and no cell more than
      ``cell_overlap_bound`` (one half) of its area overlapped for more than
      ``overlapped_iterations`` iterations in a row (as seen at the checks);
    * ``sim.check_invariants()`` (rows == ledger, pili only between living,
      conjugating cells) and the ledger balance created == alive + divided + washed out.
    """

    #: Checkers made during the current test (read by conftest's stability report).
    made: list[InvariantChecker] = []

    def __init__(self, sim: Simulator, regions: Sequence[Rect] | None = None, *,
                 overlap_bound: float = 1.0, mean_overlap_bound: float = 0.042,
                 peak_overlap_bound: float = 0.07, cell_overlap_bound: float = 0.5,
                 overlapped_iterations: int = 20,
                 escape_grace: bool = False) -> None:
        InvariantChecker.made.append(self)
        self.sim = sim
        self.regions = list(regions) if regions is not None else [
            (0.0, 0.0, sim.scene.width, sim.scene.height)]
        self.overlap_bound = overlap_bound
        self.mean_overlap_bound = mean_overlap_bound
        self.peak_overlap_bound = peak_overlap_bound
        self.overlap_shares: list[float] = []
        self.cell_overlap_bound = cell_overlap_bound
        self.overlapped_iterations = overlapped_iterations
        self.escape_grace = escape_grace
        self.worst_overlap = 0.0
        self.worst_mean_overlap = 0.0
        self.worst_cell_overlap = 0.0
        self._overlapped_since: int | None = None
        self.longest_overlapped = 0
        self.checks = 0
        self.escapes_forgiven = 0
        self._outside_before: set[int] = set()

    def outside(self) -> np.ndarray:
        """Rows whose centre lies in none of the regions."""
        xy = self.sim.world.positions()
        ok = np.zeros(len(xy), dtype=bool)
        for x0, y0, x1, y1 in self.regions:
            ok |= ((xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1))
        return np.flatnonzero(~ok)

    def check(self) -> None:
        sim, w = self.sim, self.sim.world
        self.checks += 1
        where = f"iteration {sim.iteration}"
        if sim.cells.n:
            for name, arr in (("position", w.positions()), ("velocity", w.velocities()),
                              ("angle", w.angles()),
                              ("angular velocity", w.angular_velocities()),
                              ("program state", sim.cells.program)):
                assert np.isfinite(arr).all(), f"{where}: non-finite {name}"
        out = self.outside()
        ids = {int(c) for c in sim.cells.id[out]}
        if self.escape_grace:
            stuck = ids & self._outside_before
            assert not stuck, (f"{where}: cells {sorted(stuck)} stayed outside the scene's "
                               f"fluid region at {w.positions()[out].round(1).tolist()}")
            self._outside_before = ids
            self.escapes_forgiven += len(ids)
        else:
            assert not ids, (f"{where}: cells {sorted(ids)} outside the scene's fluid region "
                             f"at {w.positions()[out].round(1).tolist()}")
        m = sample_metrics(sim)
        assert np.isfinite(m["overlap_max"]), f"{where}: overlap_max {m['overlap_max']}"
        self.worst_overlap = max(self.worst_overlap, m["overlap_max"])
        assert m["overlap_max"] <= self.overlap_bound, (
            f"{where}: overlap_max {m['overlap_max']:.3f} > {self.overlap_bound} cell widths")
        self._check_overlap_areas(where)
        sim.check_invariants()
        c = sim.ledger.counts()
        assert c["created"] == c["alive"] + c["divided"] + c["washed_out"], f"{where}: {c}"
        assert c["alive"] == sim.cells.n

    def _check_overlap_areas(self, where: str) -> None:
        """The overlap areas (exact geometry of the cells' outline): the colony's share
        and the most overlapped cell's share of its own area."""
        sim, p = self.sim, self.sim.params
        ends = cell_axes(sim.world.positions(), sim.world.angles(),
                         p.length + sim.cells.elongation, p.width)
        mean, worst_cell = overlap_shares(*ends, p.width, p.end_rounding)
        self.worst_mean_overlap = max(self.worst_mean_overlap, mean)
        self.worst_cell_overlap = max(self.worst_cell_overlap, worst_cell)
        self.overlap_shares.append(mean)
        assert mean <= self.peak_overlap_bound, (
            f"{where}: overlap area {mean:.3f} of the cells' area > {self.peak_overlap_bound}")
        if worst_cell <= self.cell_overlap_bound:
            self._overlapped_since = None
            return
        if self._overlapped_since is None:
            self._overlapped_since = sim.iteration
        run = sim.iteration - self._overlapped_since
        self.longest_overlapped = max(self.longest_overlapped, run)
        assert run <= self.overlapped_iterations, (
            f"{where}: a cell more than {self.cell_overlap_bound:.0%} overlapped for "
            f"{run} iterations (worst {worst_cell:.2f})")

    def assert_mean_overlap(self) -> None:
        """The colony's overlap share, averaged over the checks so far, is at most
        ``mean_overlap_bound``."""
        mean = float(np.mean(self.overlap_shares)) if self.overlap_shares else 0.0
        assert mean <= self.mean_overlap_bound, (
            f"overlap area {mean:.4f} of the cells' area on average over {self.checks} "
            f"checks > {self.mean_overlap_bound}")

    def summary(self) -> dict:
        """What this checker saw, for the stability report."""
        sim, c = self.sim, self.sim.ledger.counts()
        return {"checks": self.checks, "iterations": sim.iteration,
                "minutes": round(sim.minutes, 1), "cells": sim.cells.n,
                "created": c["created"], "divided": c["divided"],
                "washed_out": c["washed_out"], "worst_overlap": round(self.worst_overlap, 3),
                "worst_mean_overlap_area": round(self.worst_mean_overlap, 4),
                "time_mean_overlap_area": round(float(np.mean(self.overlap_shares)), 4)
                if self.overlap_shares else 0.0,
                "worst_cell_overlap_area": round(self.worst_cell_overlap, 3),
                "longest_overlapped_iterations": self.longest_overlapped,
                "overlap_bound": self.overlap_bound, "substeps": sim.substeps_taken,
                "escapes_forgiven": self.escapes_forgiven}

    def run(self, iterations: int, every: int = 10) -> None:
        """Step ``iterations`` times, checking every ``every`` iterations and at the end."""
        for k in range(1, int(iterations) + 1):
            self.sim.step()
            if k % every == 0 or k == iterations:
                self.check()
        self.assert_mean_overlap()
