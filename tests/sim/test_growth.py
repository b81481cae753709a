"""Elongation: one unit every growth_speed iterations, stopped by pressure (max_overlap)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conjugation_env.sim import RECIPIENT

from .helpers import make_sim, outline_moment, row_of, tip_to_tip, tube_walls


def _is_tick(sim) -> bool:
    """Whether the next step is a growth tick."""
    return (sim.iteration + 1) % sim.params.growth_speed == 0


def _rod_length(sim, row: int) -> float:
    return tip_to_tip(sim.world.shapes[row])


def _tube_sim(max_overlap: int, *, obstacles: bool = False, max_compression: float = 0.1):
    """One cell squeezed between two walls (and optionally two columns on its flanks)."""
    obs = []
    if obstacles:  # round columns pressing 0.3 into both flanks of the rod
        obs = [{"center": [100, 100 - 5 - 4 + 0.3], "radius": 4},
               {"center": [100, 100 + 5 + 4 - 0.3], "radius": 4}]
    sim = make_sim(["growth"], walls=tube_walls(20, 180, 100), obstacles=obs,
                   parameters={"growth_speed": 3, "max_overlap": max_overlap,
                               "max_compression": max_compression})
    cid = sim.add_cell(100, 100, 0.0, RECIPIENT)
    return sim, cid


def test_unpressured_cell_grows_one_unit_per_tick():
    sim = make_sim(["growth"], parameters={"growth_speed": 4})
    cid = sim.add_cell(100, 100, 0.7, RECIPIENT)
    p = sim.params
    history = []
    for _ in range(4 * 10):
        tick = _is_tick(sim)
        before = int(sim.cells.elongation[0])
        sim.step()
        history.append(int(sim.cells.elongation[0]) - before)
        assert history[-1] == (1 if tick else 0)
        r = row_of(sim, cid)
        assert _rod_length(sim, r) == pytest.approx(p.length + sim.cells.elongation[r])
    assert sum(history) == 10
    assert sim.cells.elong_a[0] + sim.cells.elong_b[0] == 10
    assert sim.cells.elong_a[0] > 0 and sim.cells.elong_b[0] > 0  # random poles


def test_growth_keeps_the_other_tip_in_place():
    sim = make_sim(["growth"], parameters={"growth_speed": 1})
    sim.add_cell(100, 100, 0.3, RECIPIENT)
    axis = np.array([math.cos(0.3), math.sin(0.3)])
    for _ in range(5):
        xy = sim.world.positions()[0].copy()
        half = 0.5 * (sim.params.length + sim.cells.elongation[0])
        tip_a, tip_b = xy - half * axis, xy + half * axis
        a0 = int(sim.cells.elong_a[0])
        sim.stages["elongation"]()  # growth_speed 1: every iteration is a tick
        xy = sim.world.positions()[0].copy()
        half = 0.5 * (sim.params.length + sim.cells.elongation[0])
        if sim.cells.elong_a[0] > a0:     # grew at pole a (-axis): tip b stays
            assert np.allclose(xy + half * axis, tip_b)
        else:
            assert np.allclose(xy - half * axis, tip_a)


@pytest.mark.parametrize("obstacles", [False, True])
def test_growth_stops_under_pressure(obstacles):
    touching = 4 if obstacles else 2
    sim, cid = _tube_sim(max_overlap=touching, obstacles=obstacles)
    sim.step()  # contacts exist from the first physics step on
    ticks = 0
    for _ in range(30):
        if _is_tick(sim):
            ticks += 1
            assert sim.world.touching_counts()[row_of(sim, cid)] >= touching
        sim.step()
    assert ticks >= 9
    assert sim.cells.elongation[row_of(sim, cid)] == 0
    assert _rod_length(sim, row_of(sim, cid)) == pytest.approx(sim.params.length)


@pytest.mark.parametrize("obstacles", [False, True])
def test_same_pressure_below_max_overlap_does_not_stop_growth(obstacles):
    """The neighbour count alone: below max_overlap the cell grows.  (The walls and
    columns squeeze the rod at four points, 0.4-0.75 units deep once it jitters
    between them, over the compression guard's 1 unit in all: the guard is raised
    here so that only the count rule is tested.)"""
    touching = 4 if obstacles else 2
    sim, cid = _tube_sim(max_overlap=touching + 1, obstacles=obstacles,
                         max_compression=0.5)
    sim.step()
    assert sim.world.touching_counts()[row_of(sim, cid)] == touching
    sim.run(30)
    assert sim.cells.elongation[row_of(sim, cid)] == 10


def test_growth_resumes_when_pressure_is_removed():
    sim, cid = _tube_sim(max_overlap=2)
    sim.run(20)
    assert sim.cells.elongation[0] == 0
    assert sim.world.touching_counts()[0] == 2
    sim.world.space.remove(*sim.world.walls)  # the squeeze goes away
    sim.step()
    assert sim.world.touching_counts()[0] == 0
    start = int(sim.cells.elongation[0])
    ticks = 0
    for _ in range(15):
        ticks += _is_tick(sim)
        sim.step()
    assert ticks == 5
    assert sim.cells.elongation[row_of(sim, cid)] - start == ticks


def test_neighbour_pressure_counts_cells():
    """A cell packed among other cells (>= max_overlap contacts) does not grow."""
    sim = make_sim(["growth"], width=300, height=300,
                   parameters={"growth_speed": 2, "max_overlap": 3})
    w = sim.params.width
    centre = sim.add_cell(150, 150, 0.0, RECIPIENT)
    # four neighbours, two along each flank (end to end, not touching each other),
    # pressing slightly into the centre cell
    for dx in (-7.6, 7.6):
        for dy in (-1.0, 1.0):
            sim.add_cell(150 + dx, 150 + dy * (2 * w - 0.4), 0.0, RECIPIENT)
    sim.step()
    row = row_of(sim, centre)
    assert sim.world.touching_counts()[row] >= 3
    if _is_tick(sim):
        sim.step()
    before = int(sim.cells.elongation[row])
    counts = sim.world.touching_counts()[row]
    sim.step()  # a tick
    assert counts >= 3 and sim.cells.elongation[row_of(sim, centre)] == before
    # the neighbours (two contacts each at most) did grow in the same tick
    others = [r for r in range(sim.cells.n) if r != row_of(sim, centre)]
    assert np.all(sim.cells.elongation[others] >= 1)


def test_mass_follows_the_area_as_cells_grow_and_divide():
    from conjugation_env.sim.params import rod_area

    sim = make_sim(["growth", "division"], parameters={"growth_speed": 2, "max_overlap": 9})
    sim.add_cell(100, 100, 0.4, RECIPIENT, elongation=(4, 5))
    p = sim.params
    for _ in range(40):
        sim.step()
        for row in range(sim.cells.n):
            total = p.length + sim.cells.elongation[row]
            body, shape = sim.world.bodies[row], sim.world.shapes[row]
            mass = p.cell_density * rod_area(p.width, total, p.end_rounding)
            assert body.mass == pytest.approx(mass, rel=1e-12)
            moment = outline_moment(mass, shape)
            assert body.moment == pytest.approx(p.rotational_inertia * moment, rel=1e-9)
    assert sim.ledger.counts()["divided"] >= 1
    newborn = make_sim([])
    newborn.add_cell(50, 50, 0.0, RECIPIENT)
    assert newborn.world.bodies[0].mass == pytest.approx(p.bac_mass)  # bac_mass at birth
