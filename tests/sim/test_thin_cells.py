"""Thin cells: contact handling at the smallest cell width it holds (docs/model.md §6).

A growth tick lengthens a rod by one lattice unit at a pole, whatever its width, so two
rods growing into each other meet about 2 units deeper in one tick: 2.1/(2*width) cell
widths with the solver's 0.1-unit slop, 0.21 at the default width 5, 0.53 at width 2.
Below width 1.05 that is more than the rods' full width and they pass through each other.
"""

from __future__ import annotations

import numpy as np
import pytest

from conjugation_env.sim import ParameterError, Parameters, Simulator, load_scene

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


def test_thinner_cells_are_refused_naming_the_limit():
    for width in (1.99, 1.0, 0.01):
        with pytest.raises(ParameterError, match=rf"^width={width!r}: expected a finite number "
                                                 r"in \[2, inf\) \(lattice units\)$"):
            Parameters.from_mapping({"width": width, "length": 15})
    assert Parameters.from_mapping({"width": SMALLEST_WIDTH}).width == SMALLEST_WIDTH


def test_the_default_width_meets_a_fifth_of_a_cell_width():
    assert np.isclose(_deepest(5.0, 300), 0.21, atol=0.02)
