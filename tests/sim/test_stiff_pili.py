"""A stiff pilus makes the physics substep instead of blowing up."""

from __future__ import annotations

import numpy as np

from conjugation_env.sim import DONOR, RECIPIENT, Simulator, scene_from_mapping

from .helpers import scene_mapping


def pair(stiffness: float) -> Simulator:
    sim = Simulator(scene_from_mapping(scene_mapping(
        ["conjugation"], parameters={"spring_stiffness": stiffness, "p_d": 1.0,
                                     "cell_infancy": 0.0, "c_time": 300})), seed=0)
    sim.add_cell(80, 100, 0.0, DONOR, elongation=(5, 5))
    sim.add_cell(80, 109.8, 0.0, RECIPIENT)
    return sim


def test_reference_stiffness_needs_no_substeps():
    assert pair(10.0).pilus_substeps == 1


def test_1000x_stiffness_stays_stable():
    sim = pair(10_000.0)  # 1000 x the reference
    assert sim.pilus_substeps > 1
    sim.run(200)
    assert len(sim.spring_cells) == 1, "the pilus should be active"
    xy, v = sim.world.positions(), sim.world.velocities()
    assert np.isfinite(xy).all() and np.isfinite(v).all()
    assert np.abs(v).max() < 1.0  # no blow-up
    assert np.linalg.norm(xy[0] - xy[1]) < 30
    assert sim.substeps_taken >= 200 * sim.pilus_substeps - sim.pilus_substeps
