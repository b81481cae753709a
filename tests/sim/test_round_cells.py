"""Cells round at birth (``length == 2*width``): a disc that grows into a rod.

pymunk's ``Segment`` with equal end points is a circle, so with the capsule outline
(``end_rounding`` 1, the default) the world builds such a cell with a core of length 0;
with a flat-ended outline the same cell is a rounded square.  These tests follow one
through every stage that reads the cell's shape: placement, growth, division, contacts and the
pressure rule, conjugation, mixing, metrics, rendering and snapshots.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conjugation_env.sim import DONOR, RECIPIENT, Simulator, scene_from_mapping
from conjugation_env.sim.metrics import sample_metrics
from conjugation_env.sim.params import rod_area
from conjugation_env.sim.render import render_rgb

from .helpers import (
    assert_same_state,
    check_ledger,
    make_sim,
    row_of,
    scene_mapping,
    tip_to_tip,
)

ROUND = {"width": 5.0, "length": 10.0, "end_rounding": 1.0}


def test_a_round_cell_is_a_disc_of_the_birth_area():
    sim = make_sim(("growth",), parameters=ROUND)
    cid = sim.add_cell(100, 100, 0.3, RECIPIENT)
    shape = sim.world.shapes[row_of(sim, cid)]
    assert tuple(shape.a) == tuple(shape.b) == (0.0, 0.0)
    assert shape.radius == 5.0 and tip_to_tip(shape) == 10.0
    assert shape.body.mass == pytest.approx(sim.params.bac_mass)
    assert rod_area(5.0, 10.0) == pytest.approx(math.pi * 25.0)
    assert math.isfinite(shape.body.moment) and shape.body.moment > 0


def test_a_flat_ended_cell_as_long_as_it_is_wide_is_a_rounded_square():
    sim = make_sim(("growth",), parameters={"width": 5.0, "length": 10.0, "end_rounding": 0.6})
    cid = sim.add_cell(100, 100, 0.3, RECIPIENT)
    shape = sim.world.shapes[row_of(sim, cid)]
    r = sim.params.end_rounding * 5.0
    assert shape.radius == pytest.approx(r) and tip_to_tip(shape) == pytest.approx(10.0)
    corners = (4 - math.pi) * r * r
    assert rod_area(5.0, 10.0, sim.params.end_rounding) == pytest.approx(100 - corners)
    assert shape.body.mass == pytest.approx(sim.params.bac_mass)


def test_a_round_cell_grows_into_a_rod_and_divides_into_two_discs():
    sim = make_sim(("growth", "division"), parameters={**ROUND, "growth_speed": 2},
                   width=300, height=300)
    mother = sim.add_cell(150, 150, 0.7, DONOR)
    p = sim.params
    grown = []
    for _ in range(2 * math.ceil(p.length) + 4):
        sim.step()
        if sim.cells.n == 1:
            row = row_of(sim, mother)
            shape = sim.world.shapes[row]
            total = p.length + float(sim.cells.elongation[row])
            assert tip_to_tip(shape) == pytest.approx(total, abs=1e-9)
            assert shape.body.mass == pytest.approx(
                p.bac_mass * rod_area(p.width, total) / rod_area(p.width, p.length))
            grown.append(total)
        sim.check_invariants()
    assert grown[-1] == 2 * p.length  # grew from a disc of 10 to a rod of 20
    assert sim.ledger.counts()["divided"] >= 1
    for shape in sim.world.shapes:  # birth-length daughters: discs again (or growing rods)
        assert tip_to_tip(shape) >= p.length
    check_ledger(sim)


def test_division_of_round_cells_leaves_the_daughters_apart():
    sim = make_sim(("division",), parameters=ROUND, width=400, height=400)
    full = math.ceil(sim.params.length)
    for k, a in enumerate([0.0, 1.0, 2.5, -0.4]):
        sim.add_cell(60 + 80 * k, 200, a, DONOR, elongation=(full // 2, full - full // 2))
    sim.stages["division"]()
    sim.check_invariants()
    assert sim.cells.n == 8
    xy = sim.world.positions()
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(8) * 1e9
    assert d.min() >= 2 * sim.params.width  # discs of radius width do not overlap


def _round_colony(seed: int = 3) -> Simulator:
    scene = scene_from_mapping(scene_mapping(
        ("growth", "division", "conjugation"), width=300, height=300,
        walls=[{"points": [[0, 0], [300, 0], [300, 300], [0, 300], [0, 0]], "radius": 5}],
        populations=[{"role": "donor", "count": 6, "region": [110, 110, 190, 190]},
                     {"role": "recipient", "count": 12, "region": [110, 110, 190, 190]}],
        parameters={**ROUND, "growth_speed": 6, "p_d": 0.05,
                    "transconjugants_donate": False}))
    return Simulator(scene, seed=seed)


def test_a_colony_of_round_cells_runs_through_every_stage():
    sim = _round_colony()
    sim.run(400)
    sim.check_invariants()
    check_ledger(sim)
    assert sim.cells.n > 18 and sim.ledger.counts()["divided"] > 0
    assert sim.conjugations > 0
    xy = sim.world.positions()
    assert np.isfinite(xy).all() and np.isfinite(sim.world.angles()).all()
    m = sample_metrics(sim)
    assert all(math.isfinite(v) for v in m.values() if isinstance(v, float))
    assert 0.0 <= m["order_cos"] <= 1.0
    img = render_rgb(sim, 120, 120)
    assert img.shape == (120, 120, 3) and img.dtype == np.uint8
    sim.mix()
    sim.check_invariants()
    assert sim.last_mix["overlap_max"] <= 0.1 or sim.last_mix["relax_steps"] == 400


def test_round_cells_continue_bit_identically_from_their_state():
    a = _round_colony(seed=5)
    a.run(150)
    meta, arrays = a.to_state()
    b = Simulator.from_state(meta, arrays)
    a.run(100)
    b.run(100)
    assert_same_state(a, b)


@pytest.mark.parametrize("placement", ["random", "lattice", "even"])
def test_round_cells_are_placed_without_overlap(placement):
    scene = scene_from_mapping(scene_mapping(
        (), width=200, height=200, parameters=ROUND,
        populations=[{"role": "recipient", "count": 10, "region": [40, 40, 160, 160],
                      "placement": placement, "orientation": 0}]))
    sim = Simulator(scene, seed=1)
    xy = sim.world.positions()
    assert len(xy) == 10
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(10) * 1e9
    assert d.min() >= 2 * sim.params.width
