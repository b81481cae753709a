"""Wash-out: non-conjugating cells at open boundaries leave and are recorded."""

from __future__ import annotations

import numpy as np
import pytest

from conjugation_env.sim import DONOR, RECIPIENT, TRANSCONJUGANT, Simulator, load_scene
from conjugation_env.sim.cells import ALIVE, WASHED_OUT

from .helpers import make_sim, row_of

SIDES = [{"side": "left", "from": 0, "to": 100}, "bottom"]  # left only for y in [0, 100]


def _sim(**params):
    return make_sim(["washout", "conjugation"], width=300, height=300, open_sides=SIDES,
                    parameters={"washout_margin": 10.0, "p_d": 0.0, **params})


def test_cells_within_margin_of_an_open_side_are_washed_out():
    sim = _sim()
    gone = [sim.add_cell(5, 50, np.pi / 2, RECIPIENT),      # left, inside the open stretch
            sim.add_cell(150, 9.9, 0.0, DONOR),              # bottom
            sim.add_cell(0.0, 100.0, np.pi / 2, TRANSCONJUGANT)]  # corner of the stretch
    stay = [sim.add_cell(10.5, 50, np.pi / 2, RECIPIENT),   # just beyond the margin
            sim.add_cell(5, 200, np.pi / 2, RECIPIENT),     # left side, closed stretch
            sim.add_cell(295, 150, np.pi / 2, RECIPIENT),   # right side: closed
            sim.add_cell(150, 295, 0.0, DONOR),              # top side: closed
            sim.add_cell(150, 150, 0.0, RECIPIENT)]
    roles = {cid: int(sim.cells.role[row_of(sim, cid)]) for cid in gone}
    sim.step()
    sim.check_invariants()
    fate = sim.ledger.column("fate")
    assert [int(fate[c]) for c in gone] == [WASHED_OUT] * 3
    assert [int(fate[c]) for c in stay] == [ALIVE] * 5
    for cid in gone:
        assert sim.ledger.column("fate_iteration")[cid] == 0
        assert sim.ledger.column("fate_role")[cid] == roles[cid]
        assert sim.row_of_id[cid] == -1
    assert sorted(sim.cells.id.tolist()) == sorted(stay)
    assert sim.ledger.counts()["washed_out"] == 3
    assert len(sim.world.bodies) == 5 and len(sim.world.space.bodies) == 5
    sim.run(20)  # nothing else leaves
    assert sim.ledger.counts()["washed_out"] == 3


def test_wash_out_uses_the_margin_parameter():
    sim = _sim(washout_margin=30.0)
    a = sim.add_cell(25, 50, np.pi / 2, RECIPIENT)
    b = sim.add_cell(35, 50, np.pi / 2, RECIPIENT)
    sim.step()
    assert sim.ledger.column("fate")[a] == WASHED_OUT
    assert sim.ledger.column("fate")[b] == ALIVE


def test_conjugating_cells_stay_until_the_pilus_ends():
    c_time = 6
    sim = _sim(c_time=c_time)
    d = sim.add_cell(4, 40, np.pi / 2, DONOR, elongation=(3, 3))
    r = sim.add_cell(4 + 9.6, 40, np.pi / 2, RECIPIENT)   # touching it, beyond the margin
    near = sim.add_cell(6, 80, np.pi / 2, RECIPIENT)
    sim.stages["conjugation"].start(row_of(sim, d), row_of(sim, r))
    role_r = TRANSCONJUGANT
    sim.step()
    assert sim.ledger.column("fate")[near] == WASHED_OUT
    assert sim.ledger.column("fate")[d] == ALIVE       # at the boundary, but conjugating
    for _ in range(c_time - 2):
        sim.step()
        sim.check_invariants()
        assert sim.ledger.column("fate")[d] == ALIVE
    sim.step()  # iteration c_time - 1: the pilus (made before iteration 0) is removed
    sim.check_invariants()
    assert sim.ledger.column("fate")[d] == WASHED_OUT
    assert sim.ledger.column("fate_iteration")[d] == c_time - 1
    assert sim.ledger.column("fate_role")[d] == DONOR
    assert sim.ledger.column("fate")[r] == ALIVE and _role(sim, r) == role_r


def _role(sim, cid):
    return int(sim.cells.role[row_of(sim, cid)])


def test_washed_out_cells_are_removed_from_the_physics():
    sim = _sim()
    ids = [sim.add_cell(3, 5 + 9 * k, 0.0, RECIPIENT) for k in range(10)]
    keep = sim.add_cell(150, 150, 0.0, RECIPIENT)
    sim.step()
    assert sim.cells.n == 1 and sim.cells.id[0] == keep
    assert len(sim.world.space.bodies) == 1 and len(sim.world.space.shapes) == 1
    assert all(sim.ledger.column("fate")[c] == WASHED_OUT for c in ids)


@pytest.mark.parametrize("query_cells", [0, None])
@pytest.mark.parametrize("scene", ["channel", "traps"])
def test_wash_out_misses_no_cell_beyond_a_margin_line(scene, query_cells, monkeypatch):
    """In a big colony the stage finds its candidates through pymunk's spatial index
    (shapes reaching into strips along the edges) and reads no cell state when there
    are none.  After it, no non-conjugating cell is left with its centre beyond a margin line of an
    open stretch or outside the window, at any iteration of a crowded run.  (A cell
    whose pilus the stage itself broke, its mate having left the window, goes at the
    next iteration.)  Both ways: through the spatial index (``query_cells`` 0) and
    with the bulk read these small scenes use by default."""
    import conjugation_env.sim.washout as washout

    if query_cells is not None:
        monkeypatch.setattr(washout, "WASHOUT_QUERY_CELLS", query_cells)
    sc = load_scene(scene)
    sim = Simulator(sc, sc.build_parameters({}), seed=2)
    bounds = sim.stages["washout"].boundaries
    coord, sign, limit, along, lo, hi = (bounds.coord, bounds.sign, bounds.limit,
                                         bounds.along, bounds.lo, bounds.hi)
    for _ in range(sim.params.minutes_to_iterations(1000)):
        for name, stage in sim.stages.items():
            if name == "washout":
                held = sim.cells.id[sim.cells.conjugating].copy()
            stage()
            if name == "washout":
                xy = sim.world.positions()
                a = xy[:, along]
                beyond = ((xy[:, coord] * sign > limit) & (a >= lo) & (a <= hi)).any(axis=1)
                outside = ((xy < 0) | (xy > bounds.window)).any(axis=1)
                missed = (beyond | outside) & ~np.isin(sim.cells.id, held)
                assert not missed.any(), f"iteration {sim.iteration}"
        sim.cells.column("age")[:] += 1
        sim.iteration += 1
    assert sim.ledger.counts()["washed_out"] > 20
