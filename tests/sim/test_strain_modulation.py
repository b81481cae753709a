"""Per-strain conjugation effort and growth modulation (for agents that control strains)."""

from __future__ import annotations

import numpy as np
import pytest

from conjugation_env.sim import Simulator, load_scene
from conjugation_env.sim.snapshot import load_snapshot, save_snapshot


def _run(modulate=None, seed=3, iterations=900, **params):
    scene = load_scene("plain")
    sim = Simulator(scene, scene.build_parameters({"c_time": 10, **params}), seed=seed)
    if modulate:
        modulate(sim)
    sim.run(iterations)
    return sim


def test_unit_modulation_changes_nothing():
    a = _run()
    b = _run(lambda s: s.set_strain_modulation(0, conjugation=1.0, growth=1.0))
    assert np.array_equal(a.world.positions(), b.world.positions())


def test_zero_effort_stops_a_strains_transfers():
    only_donors = {"p_d": 0.02, "transconjugants_donate": False}
    base = _run(**only_donors)
    assert base.conjugations >= 3
    none = _run(lambda s: s.set_strain_modulation(0, conjugation=0.0), **only_donors)
    assert none.conjugations == 0  # strain 0 = the donors
    rare = {"p_d": 0.002, "transconjugants_donate": False}
    more = _run(lambda s: s.set_strain_modulation(0, conjugation=10.0), **rare)
    assert more.conjugations > 2 * _run(**rare).conjugations


def test_growth_modulation_slows_a_strain():
    sim = _run(lambda s: s.set_strain_modulation(1, growth=0.0))  # recipients never grow
    strain = sim.cells.strain
    assert np.count_nonzero(strain == 1) == 20 and np.all(sim.cells.elongation[strain == 1] == 0)
    assert np.count_nonzero(strain == 0) > 20


def test_modulation_is_refused_out_of_range_and_survives_snapshots(tmp_path):
    sim = Simulator(load_scene("plain"), seed=0)
    for bad in (dict(strain=2), dict(strain=0, conjugation=-1.0),
                dict(strain=0, growth=1.5), dict(strain=0, conjugation=float("nan"))):
        with pytest.raises(ValueError):
            sim.set_strain_modulation(**bad)
    sim.set_strain_modulation(1, conjugation=2.0, growth=0.5)
    sim.run(100)
    save_snapshot(sim, tmp_path / "s.npz")
    back = load_snapshot(tmp_path / "s.npz")[0]
    assert back.strain_conjugation.tolist() == [1.0, 2.0]
    assert back.strain_growth.tolist() == [1.0, 0.5]
    sim.run(200)
    back.run(200)
    assert np.array_equal(sim.world.positions(), back.world.positions())


def test_conjugations_are_counted_by_donor_strain():
    sim = _run(p_d=0.02)
    assert sim.conjugations > 5
    assert sim.conjugations_by_strain.sum() == sim.conjugations
    assert sim.conjugations_by_strain[1] <= sim.conjugations  # recipients donate only as T


def test_growth_opportunities_are_counted_by_strain_without_random_numbers():
    """growth_trials_by_strain: unpressured cells at growth ticks, by strain; counting
    them draws nothing (the run is the unmodulated one) and a strain held at growth 0
    keeps its opportunities while it never grows."""
    plain = _run(iterations=300)
    ticks = 300 // plain.params.growth_speed
    assert 0 < plain.growth_trials_by_strain.sum() <= ticks * plain.cells.n
    assert np.array_equal(plain.world.positions(), _run(
        lambda s: s.set_strain_modulation(0, growth=1.0), iterations=300).world.positions())
    stopped = _run(lambda s: s.set_strain_modulation(1, growth=0.0), iterations=300)
    assert stopped.growth_trials_by_strain[1] > 0
    assert np.all(stopped.cells.elongation[stopped.cells.strain == 1] == 0)
