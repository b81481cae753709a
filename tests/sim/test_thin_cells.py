"""Thin cells: contact handling at the smallest cell width it holds (docs/model.md §6).

A growth tick lengthens a rod by one lattice unit at a pole, whatever its width, so two
rods growing into each other meet about 2 units deeper in one tick: 2.1/(2*width) cell
widths with the solver's 0.1-unit slop, 0.21 at the default width 5, 0.53 at width 2.
Below width 1.05 that is more than the rods' full width and they pass through each other.
"""

from __future__ import annotations

import numpy as np
import pytest

from conjugation_env.sim import Simulator, load_scene

#: The smallest cell half-width contact handling is shown to hold (lattice units).
SMALLEST_WIDTH = 2.0


def _deepest(width: float, iterations: int, seed: int = 0, growth_speed: int = 10) -> float:
    """The deepest contact over every iteration of ``plain`` (cell widths 2*width)."""
    scene = load_scene("plain")
    sim = Simulator(scene, scene.build_parameters({"width": width,
                                                   "growth_speed": growth_speed}), seed=seed)
    worst = 0.0
    while sim.iteration < iterations:
        sim.run(1)
        _, _, depth = sim.world.contacts()
        worst = max(worst, float(depth.max(initial=0.0)) / (2 * width))
    return worst


@pytest.mark.parametrize("seed", [0, 1])
def test_cells_of_the_smallest_width_stay_apart(seed):
    """40 cells of width 2, growing every 10 iterations for 300: deepest contact 0.53
    cell widths (measured), never near the full width at which rods pass through."""
    assert _deepest(SMALLEST_WIDTH, 300, seed) <= 0.6  # measured 0.525 (2.1 units of 4)


def test_half_that_width_passes_through():
    """Why the limit: at width 1 the same run reaches a whole cell width (0.96)."""
    assert _deepest(1.0, 300) > 0.9
    assert np.isclose(_deepest(5.0, 300), 0.21, atol=0.02)  # the default width
