"""The flow effect in the simulator: drag toward the Stokes field, strength changes,
automatic substeps under strong flow."""

from __future__ import annotations

import numpy as np
import pytest

from conjugation_env.sim import RECIPIENT, Simulator, scene_from_mapping

from .helpers import scene_mapping

LENGTH = 1500
CHANNEL = {"inlets": [{"side": "left", "from": 5, "to": 65}],
           "outlets": [{"side": "right", "from": 5, "to": 65}]}
WALLS = [{"a": [0, 0], "b": [LENGTH, 0], "radius": 5},
         {"a": [0, 70], "b": [LENGTH, 70], "radius": 5}]


def channel_sim(effects=("flow",), strength=30.0, **params) -> Simulator:
    data = scene_mapping(list(effects), width=LENGTH, height=70, walls=WALLS,
                         open_sides=[{"side": "right", "from": 5, "to": 65}],
                         parameters={"flow_strength": strength, **params}, flow=CHANNEL)
    return Simulator(scene_from_mapping(data), seed=0)


def test_drag_carries_a_free_cell_with_the_fluid():
    sim = channel_sim()
    sim.add_cell(50, 35, 0.0, RECIPIENT)
    sim.run(20)
    v = sim.world.velocities()[0]
    fluid = sim.flow_field.velocity(sim.world.positions())[0] * sim.physics.flow_scale
    assert fluid[0] > 0 and abs(fluid[1]) < 1e-6 * abs(fluid[0])
    assert v[0] == pytest.approx(fluid[0], rel=0.05)  # relaxed to the local fluid speed
    x0 = sim.world.positions()[0, 0]
    sim.run(20)
    moved = sim.world.positions()[0, 0] - x0
    per_iteration = fluid[0] * sim.params.pymunk_steps
    assert moved == pytest.approx(20 * per_iteration, rel=0.05)
    # the mean inlet speed is the flow strength: the centreline runs at 1.5x (Poiseuille)
    minutes = 20 / sim.params.iterations_per_minute
    assert moved / minutes == pytest.approx(1.5 * 30.0, rel=0.1)


def test_strength_scales_the_drift_and_can_change_any_time():
    sim = channel_sim()
    sim.add_cell(50, 35, 0.0, RECIPIENT)
    sim.run(20)
    v30 = sim.world.velocities()[0, 0]
    sim.set_flow_strength(60.0)
    sim.run(20)
    assert sim.world.velocities()[0, 0] == pytest.approx(2 * v30, rel=0.02)
    sim.set_flow_strength(0.0)
    sim.run(20)
    assert sim.world.positions()[0, 0] < LENGTH - 100
    assert abs(sim.world.velocities()[0, 0]) < 0.05 * v30  # damping stops it
    for bad in (-1.0, float("nan"), float("inf"), True):
        with pytest.raises(ValueError, match="flow strength"):
            sim.set_flow_strength(bad)


def test_strong_flow_substeps_instead_of_jumping_walls():
    """At 10x a strength that moves cells many radii per step, physics substeps and no
    cell crosses the channel walls."""
    sim = channel_sim(effects=("flow", "growth", "division", "washout"), strength=600.0,
                      growth_speed=3)
    for x in (50, 80, 110):
        sim.add_cell(x, 35, 0.3, RECIPIENT)
    jump = 1.5 * 600.0 / sim.params.iterations_per_minute  # lattice units per iteration
    assert jump > 5 * sim.params.width
    for _ in range(200):
        sim.step()
        y = sim.world.positions()[:, 1]
        assert np.all((y > 5) & (y < 65)), "a cell crossed a wall"
        assert np.isfinite(sim.world.velocities()).all()
    assert sim.substeps_taken > 3 * sim.iteration
    sim.check_invariants()


def test_substeps_fall_by_at_most_half_from_one_iteration_to_the_next():
    """pymunk scales each contact's warm-start impulse by new_dt/old_dt: the substep
    count may halve from one iteration to the next, never fall faster."""
    sim = channel_sim(effects=("flow", "growth"), strength=600.0)
    for x in (50, 62, 74):
        sim.add_cell(x, 35, 0.0, RECIPIENT)
    sim.run(5)
    before = sim.substeps_taken
    sim.step()
    many = sim.substeps_taken - before
    assert many >= 8
    sim.set_flow_strength(0.0)
    counts = []
    for _ in range(12):
        before = sim.substeps_taken
        sim.step()
        counts.append(sim.substeps_taken - before)
    assert counts[-1] == 1
    for a, b in zip([many] + counts[:-1], counts, strict=True):
        assert b >= (a + 1) // 2


def test_the_fluid_does_not_push_cells_pressed_deep_into_a_contact():
    """Flow compression guard: two cells overlapping by more than flow_compression
    cell widths get no force from the fluid in that iteration (the contact pushes
    them apart sideways); a free cell beside them is carried downstream."""
    sim = channel_sim(strength=200.0)
    sim.add_cell(100, 30, 0.0, RECIPIENT)
    sim.add_cell(100, 36, 0.0, RECIPIENT)  # 6 apart, 10 wide: 0.4 cell widths deep
    sim.add_cell(300, 35, 0.0, RECIPIENT)
    sim.world.step(1, dt=1e-9)  # let pymunk see the contact
    sim.step()
    v = sim.world.velocities()
    assert v[2, 0] > 10.0
    assert abs(v[0, 0]) < 1e-6 * v[2, 0] and abs(v[1, 0]) < 1e-6 * v[2, 0]
    xy = sim.world.positions()
    assert xy[1, 1] - xy[0, 1] > 6.0  # the contact separates them
    loose = channel_sim(strength=200.0, flow_compression=0.5)
    for x, y in ((100, 30), (100, 36), (300, 35)):
        loose.add_cell(x, y, 0.0, RECIPIENT)
    loose.world.step(1, dt=1e-9)
    loose.step()
    assert loose.world.velocities()[0, 0] > 0.5 * loose.world.velocities()[2, 0]


def test_absent_flow_effect_builds_no_field():
    sim = channel_sim(effects=("growth",))
    assert sim.flow_field is None
    with pytest.raises(ValueError, match="no flow"):
        sim.set_flow_strength(1.0)
