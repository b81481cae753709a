"""A cell outside the window has left the domain, pilus or not."""

from __future__ import annotations

from conjugation_env.sim import DONOR, RECIPIENT, Simulator, scene_from_mapping
from conjugation_env.sim.cells import WASHED_OUT

from .helpers import scene_mapping


def test_conjugating_cell_outside_the_window_is_washed_out_and_its_pilus_broken():
    sim = Simulator(scene_from_mapping(scene_mapping(
        ["conjugation", "washout"], open_sides=[{"side": "right", "from": 80, "to": 120}],
        parameters={"p_d": 1.0, "cell_infancy": 0.0, "c_time": 500})), seed=0)
    d = sim.add_cell(180, 100, 0.0, DONOR, elongation=(5, 5))
    r = sim.add_cell(180, 109.8, 0.0, RECIPIENT)
    sim.run(2)
    assert len(sim.spring_cells) == 1  # a pilus joins them, in the margin band: both stay
    assert sim.cells.n == 2
    # carry the donor out of the window, beside the open stretch (below y = 80)
    xy = sim.world.positions().copy()
    xy[sim.row_of_id[d]] = (205.0, 60.0)
    sim.world.set_positions(xy)
    sim.step()
    fate = sim.ledger.column("fate")
    assert fate[d] == WASHED_OUT and sim.row_of_id[d] == -1
    assert len(sim.spring_cells) == 0
    assert not sim.cells.conjugating.any()  # its mate is free again
    assert sim.ledger.column("fate")[r] == 0
    sim.check_invariants()
