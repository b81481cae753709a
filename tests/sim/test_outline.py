"""Cell outlines: the capsule (default) and flat-ended rounded rectangles (end_rounding)."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

from conjugation_env.sim import ParameterError, Parameters
from conjugation_env.sim.params import rod_area

from .helpers import make_sim, tip_to_tip


def test_a_rounded_rectangle_loses_its_corners_and_the_capsule_is_unchanged():
    assert rod_area(5.0, 15.0) == 2 * 5 * (15 - 10) + math.pi * 25
    assert rod_area(5.0, 15.0, 0.6) == pytest.approx(150 - (4 - math.pi) * 9)
    assert rod_area(5.0, 15.0, 1.0 - 1e-12) == pytest.approx(rod_area(5.0, 15.0))


def test_rounded_cells_are_polygons_of_their_length_and_birth_mass():
    pop = [{"role": "recipient", "count": 6, "region": [80, 80, 120, 120]}]
    sim = make_sim(("growth", "division"), seed=3, populations=pop, width=300, height=300,
                   parameters={"end_rounding": 0.6})
    shapes = sim.world.shapes
    assert all(isinstance(s, pymunk.Poly) and s.radius == pytest.approx(3.0) for s in shapes)
    assert sim.world.bodies[0].mass == pytest.approx(sim.params.bac_mass)
    sim.run(1200)                        # growth and divisions resize and add polygons
    assert sim.cells.n > 12
    lengths = sim.params.length + sim.cells.elongation
    for shape, length in zip(sim.world.shapes, lengths, strict=True):
        assert tip_to_tip(shape) == pytest.approx(length)
    mass = np.array([b.mass for b in sim.world.bodies])
    assert np.allclose(mass, sim.params.cell_density * rod_area(5.0, lengths, 0.6))
    depth = sim.world.contacts()[2]
    assert depth.max() < 2 * sim.params.width     # no cell passes through another
    moment = np.array([b.moment for b in sim.world.bodies])
    assert np.allclose(sim.world.rod_moment(lengths), moment)  # the flow's torque uses it


def test_the_rod_moment_is_pymunks_for_either_outline_and_any_inertia():
    pop = [{"role": "recipient", "count": 4, "region": [80, 80, 120, 120]}]
    for rounding in (1.0, 0.6, 0.2):
        sim = make_sim(("growth",), seed=1, populations=pop, width=300, height=300,
                       parameters={"end_rounding": rounding, "rotational_inertia": 3.0})
        sim.run(200)
        lengths = sim.params.length + sim.cells.elongation
        moment = np.array([b.moment for b in sim.world.bodies])
        assert np.allclose(sim.world.rod_moment(lengths), moment, rtol=1e-12)


def test_end_rounding_outside_its_range_is_refused():
    for bad in (0.0, 1.5, -0.2):
        with pytest.raises(ParameterError, match=rf"end_rounding={bad}"):
            Parameters(end_rounding=bad)
