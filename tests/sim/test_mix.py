"""The mixing event: a pipetted, re-plated population."""

from __future__ import annotations

import numpy as np
import pytest

from conjugation_env.sim import DONOR, RECIPIENT, Simulator, scene_from_mapping
from conjugation_env.sim.metrics import mixing_indices, sample_metrics
from conjugation_env.sim.snapshot import load_snapshot, save_snapshot

from .helpers import scene_mapping


def segregated(seed: int = 0, effects=("growth", "division", "conjugation")) -> Simulator:
    """A closed box: 60 donors packed on the left, 60 recipients on the right."""
    ring = [[5, 5], [395, 5], [395, 195], [5, 195], [5, 5]]
    pops = [{"strain": "D", "role": "donor", "count": 60, "placement": "lattice",
             "orientation": 0, "region": [12, 20, 200, 180], "elongation": "random"},
            {"strain": "R", "role": "recipient", "count": 60, "placement": "lattice",
             "orientation": 0, "region": [200, 20, 388, 180], "elongation": "random"}]
    data = scene_mapping(list(effects), width=400, height=200,
                         walls=[{"points": ring, "radius": 5}], populations=pops,
                         parameters={"p_d": 0.05, "c_time": 400})
    return Simulator(scene_from_mapping(data), seed=seed)


def test_mix_keeps_cells_and_breaks_pairs():
    sim = segregated()
    sim.run(120)
    assert len(sim.spring_cells) > 0, "the set-up should have live pili"
    before = {k: sim.cells.column(k).copy() for k in
              ("id", "role", "plasmid", "partner", "strain", "elong_a", "elong_b")}
    counts = sim.counts()
    sim.mix()
    assert sim.counts() == counts
    order = np.argsort(sim.cells.id)
    ref = np.argsort(before["id"])
    for k, v in before.items():
        assert np.array_equal(sim.cells.column(k)[order], v[ref]), k
    assert len(sim.spring_cells) == 0 and not sim.cells.conjugating.any()
    assert len(sim.world.space.constraints) == 0
    sim.check_invariants()
    sim.run(30)  # and the run goes on soundly
    sim.check_invariants()
    assert np.isfinite(sim.world.positions()).all()


def test_mix_leaves_no_overlap_above_tolerance_and_nothing_moves():
    sim = segregated()
    sim.run(60)
    report = sim.mix(tolerance=0.1)
    assert report["overlap_max"] <= 0.1
    assert sample_metrics(sim)["overlap_max"] <= 0.1 + 1e-9
    assert np.abs(sim.world.velocities()).max() == 0.0
    xy = sim.world.positions()
    assert ((xy > 10) & (xy < [390, 190])).all(), "a cell left the box"


def test_mix_dissolves_segregation():
    sim = segregated()
    sim.run(30)
    before = mixing_indices(sim)
    sim.mix()
    after = mixing_indices(sim)
    # recipients in their own block: only those at the border touch a donor
    assert before["recipients_touching_donor"] < 0.25
    assert after["recipients_touching_donor"] > before["recipients_touching_donor"] + 0.2
    assert after["interstrain_contacts"] > before["interstrain_contacts"] + 0.2


def test_mix_moves_poses_between_cells():
    sim = segregated(effects=())
    xy0 = sim.world.positions().copy()
    roles = sim.cells.role.copy()
    sim.mix()
    xy1 = sim.world.positions()
    left0 = xy0[:, 0] < 200
    left1 = xy1[:, 0] < 200
    assert left0[roles == DONOR].all() and not left0[roles == RECIPIENT].any()
    # after the shuffle both halves hold both roles
    assert 0.3 < left1[roles == DONOR].mean() < 0.7
    assert 0.3 < left1[roles == RECIPIENT].mean() < 0.7


def test_mix_is_deterministic_and_snapshot_safe(tmp_path):
    a, b = segregated(seed=5), segregated(seed=5)
    for s in (a, b):
        s.run(40)
        s.mix()
        s.run(20)
    assert np.array_equal(a.world.positions(), b.world.positions())
    save_snapshot(a, tmp_path / "m.npz")
    c = load_snapshot(tmp_path / "m.npz")[0]
    a.run(30)
    c.run(30)
    assert np.array_equal(a.world.positions(), c.world.positions())


def test_mix_refuses_bad_arguments():
    sim = segregated(effects=())
    with pytest.raises(ValueError, match="tolerance"):
        sim.mix(tolerance=0)
