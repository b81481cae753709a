"""Cells are conserved: the ledger accounts for every cell ever created."""

from __future__ import annotations

import numpy as np
import pytest

from conjugation_env.sim import Simulator, load_scene, scene_from_mapping
from conjugation_env.sim.cells import DIVIDED, WASHED_OUT

from .helpers import check_ledger, scene_mapping


def _run_checked(sim: Simulator, iterations: int) -> None:
    n0 = sim.ledger.n
    assert np.all(sim.ledger.column("parent")[:n0] == -1), "initial cells have a parent"
    for _ in range(iterations):
        sim.step()
        sim.check_invariants()
        check_ledger(sim)
    # the initial cells are still the only parentless ones
    parent = sim.ledger.column("parent")
    assert np.array_equal(np.flatnonzero(parent == -1), np.arange(n0))
    assert np.all(sim.ledger.column("birth_iteration")[:n0] == 0)


def test_plain_scene_conserves_cells():
    scene = load_scene("plain")
    # fast growth and frequent, short conjugations so that divisions and pili happen
    params = scene.build_parameters({"growth_speed": 4, "p_d": 0.05, "c_time": 15})
    sim = Simulator(scene, params, seed=3)
    assert sim.cells.n == 40
    _run_checked(sim, 250)
    counts = sim.ledger.counts()
    assert counts["divided"] > 20, counts
    assert sim.conjugations > 0
    assert sim.cells.n == counts["alive"] == 40 + counts["divided"]  # nothing washed out


def test_washout_scene_conserves_cells():
    data = scene_mapping(
        ["growth", "division", "conjugation", "washout"], width=240, height=80,
        open_sides=[{"side": "left", "from": 5, "to": 75},
                    {"side": "right", "from": 5, "to": 75}],
        walls=[{"a": [0, 5], "b": [240, 5]}, {"a": [0, 75], "b": [240, 75]}],
        populations=[
            {"role": "donor", "count": 3, "region": [90, 15, 150, 65], "orientation": 0,
             "elongation": "random"},
            {"role": "recipient", "count": 5, "region": [50, 15, 190, 65], "orientation": 0,
             "elongation": "random"}],
        parameters={"growth_speed": 3, "p_d": 0.1, "p_t1": 0.1, "p_t2": 0.1, "c_time": 10})
    sim = Simulator(scene_from_mapping(data), seed=5)
    _run_checked(sim, 450)
    counts = sim.ledger.counts()
    assert counts["washed_out"] > 5, counts
    assert counts["divided"] > 5, counts
    fate = sim.ledger.column("fate")
    assert counts["washed_out"] == np.count_nonzero(fate == WASHED_OUT)
    assert counts["divided"] == np.count_nonzero(fate == DIVIDED)


@pytest.mark.parametrize("bad", ["parent", "daughter"])
def test_ledger_check_detects_corruption(bad):
    """The conservation checks above can fail: a corrupted ledger is caught."""
    scene = load_scene("plain")
    sim = Simulator(scene, scene.build_parameters({"growth_speed": 2}), seed=0)
    sim.run(40)
    assert sim.ledger.counts()["divided"] > 0
    divided = int(np.flatnonzero(sim.ledger.column("fate") == DIVIDED)[0])
    if bad == "parent":
        sim.ledger.column("parent")[sim.ledger.column("daughter_a")[divided]] = -1
    else:
        sim.ledger.column("daughter_b")[divided] = sim.ledger.column("daughter_a")[divided]
    with pytest.raises(AssertionError):
        check_ledger(sim)


def _pair_sim():
    from conjugation_env.sim import DONOR, RECIPIENT

    from .helpers import make_sim

    sim = make_sim(["conjugation"], parameters={"p_d": 1.0, "c_time": 50})
    sim.add_cell(100, 100, 0.0, DONOR, elongation=(3, 3))
    sim.add_cell(100, 109.6, 0.0, RECIPIENT)
    sim.run(3)
    assert len(sim.spring_remaining) == 1
    sim.check_invariants()
    return sim


@pytest.mark.parametrize("damage", ["flag_without_pilus", "plasmid_without_role",
                                    "ledger_fate", "stale_row"])
def test_check_invariants_detects_broken_bookkeeping(damage):
    sim = _pair_sim()
    if damage == "flag_without_pilus":
        sim.pili.cells = sim.pili.cells[:0]
        sim.pili.remaining = sim.pili.remaining[:0]
    elif damage == "plasmid_without_role":
        sim.cells.plasmid[0] = False
    elif damage == "ledger_fate":
        sim.ledger.column("fate")[0] = WASHED_OUT
    else:
        sim.row_of_id[sim.cells.id[0]] = 1
    with pytest.raises(AssertionError):
        sim.check_invariants()


def test_add_cell_refuses_bad_input():
    from conjugation_env.sim import DONOR, PlacementError

    from .helpers import make_sim

    sim = make_sim([])
    with pytest.raises(PlacementError, match="outside the domain"):
        sim.add_cell(-1, 50, 0.0, DONOR)
    with pytest.raises(PlacementError, match="outside the domain"):
        sim.add_cell(50, 201, 0.0, DONOR)
    with pytest.raises(ValueError, match="role"):
        sim.add_cell(50, 50, 0.0, 7)
    assert sim.cells.n == 0 and sim.ledger.n == 0
