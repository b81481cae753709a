"""The pili: the damped springs that join conjugating pairs, and how long each lasts.

A pilus joins the centres of a donor and its mate for ``c_time`` iterations
(stage 1 of the iteration counts it down, see :mod:`.simulator`).  While it
exists both cells are "conjugating": they neither divide, nor start another
conjugation, nor wash out at the margin.  :class:`Pili` keeps, per pilus, the
pymunk spring, the two cell ids and the iterations left, in creation order.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pymunk

__all__ = ["Pili"]


class Pili:
    """The active pili, in creation order: springs, the two cell ids, iterations left."""

    def __init__(self) -> None:
        self.springs: list[pymunk.DampedSpring] = []
        #: ``(k, 2)`` cell ids (donor, mate) of each pilus.
        self.cells = np.zeros((0, 2), dtype=np.int64)
        #: Iterations each pilus has left.
        self.remaining = np.zeros(0, dtype=np.int64)

    def __len__(self) -> int:
        return len(self.springs)

    def add(self, spring: pymunk.DampedSpring, donor: int, mate: int, lifetime: int) -> None:
        """A new pilus between cells ``donor`` and ``mate`` for ``lifetime`` iterations."""
        self.springs.append(spring)
        self.cells = np.vstack([self.cells, [[donor, mate]]])
        self.remaining = np.append(self.remaining, lifetime)

    def count_down(self) -> np.ndarray:
        """One iteration passes; the indices of the pili whose time is up."""
        if len(self.remaining) == 0:
            return np.zeros(0, dtype=np.intp)
        self.remaining -= 1
        return np.flatnonzero(self.remaining <= 0)

    def holding(self, ids: np.ndarray) -> np.ndarray:
        """Indices of the pili that hold any of the cells ``ids``."""
        return np.flatnonzero(np.isin(self.cells, ids).any(axis=1))

    def take(self, idx: np.ndarray) -> tuple[list[pymunk.DampedSpring], np.ndarray]:
        """Remove the pili ``idx``; returns their springs and their ``(k, 2)`` cell ids."""
        keep = np.ones(len(self.springs), dtype=bool)
        keep[idx] = False
        springs = [self.springs[k] for k in idx]
        cells = self.cells[idx]
        self.springs = [s for s, kept in zip(self.springs, keep, strict=True) if kept]
        self.cells = self.cells[keep]
        self.remaining = self.remaining[keep]
        return springs, cells

    # --- state --------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The cell ids and times left (a snapshot's ``spring_*`` arrays)."""
        return {"spring_cells": self.cells.copy(), "spring_remaining": self.remaining.copy()}

    @staticmethod
    def arrays_from(arrays: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Checked ``(cells, remaining)`` from :meth:`to_arrays` output."""
        cells = np.array(arrays["spring_cells"], dtype=np.int64).reshape(-1, 2)
        remaining = np.asarray(arrays["spring_remaining"], dtype=np.int64).copy()
        if remaining.shape != (len(cells),) or (remaining < 0).any():
            raise ValueError("spring_remaining does not match the pili (one count >= 0 each)")
        return cells, remaining

    def replace(self, springs: list[pymunk.DampedSpring], cells: np.ndarray,
                remaining: np.ndarray) -> None:
        """Take over pili rebuilt in a new space (same order)."""
        self.springs, self.cells, self.remaining = springs, cells, remaining
