"""Mixing events: the population shuffled, as a pipetted and re-plated culture.

A mix happens between iterations (simulated time does not advance): every
living cell takes the pose (centre and angle) of another, by a random
permutation; active pili are broken (their transfer has already happened);
then the overlaps this creates are relaxed by physics steps with all cells
stopped after each, until the deepest overlap is at most ``tolerance`` cell
widths (2*width) or ``max_relax_steps`` steps were taken.  Counts, roles,
plasmids and programs are unchanged.

:class:`MixSchedule` holds the iterations at which scheduled mixes happen;
:func:`shuffle_and_relax` is the event itself.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .world import World

__all__ = ["MixSchedule", "shuffle_and_relax"]


class MixSchedule:
    """Iterations at which scheduled mixes happen, in order (each at most once)."""

    def __init__(self, iterations: list[int] | tuple[int, ...] = ()) -> None:
        self.iterations: list[int] = sorted({int(k) for k in iterations})

    def add(self, iteration: int) -> None:
        """Schedule a mix at ``iteration``."""
        self.iterations = sorted(set(self.iterations) | {int(iteration)})

    @property
    def next(self) -> int:
        """The next scheduled iteration (-1: none)."""
        return self.iterations[0] if self.iterations else -1

    def pop_due(self, iteration: int) -> bool:
        """Whether a mix is due at ``iteration`` (it is then taken off the schedule)."""
        if self.iterations and self.iterations[0] == iteration:
            self.iterations.pop(0)
            return True
        return False


def shuffle_and_relax(world: World, rng: np.random.Generator, n: int, cell_width: float,
                      dt: float, tolerance: float, max_relax_steps: int) -> dict[str, float]:
    """Shuffle the poses of the ``n`` cells of ``world`` and relax the overlaps (see
    the module docstring); returns the relaxation steps and the overlap left
    (``cell_width`` = 2*width; ``dt``: the length of one relaxation step)."""
    report = {"cells": float(n), "relax_steps": 0.0, "overlap_max": 0.0}
    if n == 0:
        return report
    order = rng.permutation(n)
    world.set_poses(world.positions()[order].copy(), world.angles()[order].copy())
    still = np.zeros((n, 2))
    for k in range(max_relax_steps + 1):
        _, _, depth = world.contacts() if k else (None, None, np.array([np.inf]))
        deepest = float(depth.max()) / cell_width if len(depth) else 0.0
        if k and deepest <= tolerance:
            break
        if k == max_relax_steps:
            break
        world.space.step(dt)
        world.set_velocities(still)
        world.invalidate()
    report.update(relax_steps=float(k), overlap_max=deepest)
    world.set_poses(world.positions().copy(), world.angles().copy())
    return report
