"""Division: two birth-length daughters, end to end, without core overlap (flat ends: at
most their corners), inheriting state."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conjugation_env.sim import DONOR, RECIPIENT, TRANSCONJUGANT
from conjugation_env.sim.params import rod_area
from conjugation_env.validation.capsules import rounded_pair_areas

from .helpers import core_segment, make_sim, row_of, segment_distance, tip_to_tip


def _sim_with_full_cells(angles, *, effects=("division",), params=None, **kw):
    sim = make_sim(effects, width=400, height=400, parameters=params or {}, **kw)
    p = sim.params
    full = math.ceil(p.length)
    ids = []
    for k, a in enumerate(angles):
        split = (full // 3, full - full // 3)
        ids.append(sim.add_cell(60 + 70 * (k % 5), 60 + 70 * (k // 5), a, DONOR, elongation=split))
    return sim, ids


@pytest.mark.parametrize("params", [{}, {"end_rounding": 0.6},
                                    {"width": 4.0, "length": 22.0, "division_angle": 10.0,
                                     "end_rounding": 0.6},
                                    {"width": 3.0, "length": 12.5, "division_angle": 30.0,
                                     "end_rounding": 1.0}])
def test_daughters_have_birth_length_and_no_core_overlap(params):
    angles = [0.0, 0.3, math.pi / 2, -2.0, 3.0, 1.234, 5.5, -0.7]
    sim, mothers = _sim_with_full_cells(angles, params=params, seed=11)
    p = sim.params
    sim.stages["division"]()                      # before any physics step moves them
    sim.check_invariants()
    assert sim.cells.n == 2 * len(mothers)
    for k, mother in enumerate(mothers):
        d = tuple(int(x) for x in (sim.ledger.column("daughter_a")[mother],
                                   sim.ledger.column("daughter_b")[mother]))
        rows = [row_of(sim, cid) for cid in d]
        for r in rows:
            assert sim.cells.elongation[r] == 0
            assert sim.cells.age[r] == 0
            assert sim.cells.parent[r] == mother
            # the physics shape is a rod of total length == params.length
            shape = sim.world.shapes[r]
            assert tip_to_tip(shape) == pytest.approx(p.length, abs=1e-9)
            assert shape.radius == pytest.approx(p.width * p.end_rounding)
            # each daughter is turned by at most division_angle from the mother's axis
            turn = (sim.world.angles()[r] - angles[k] + math.pi) % (2 * math.pi) - math.pi
            assert abs(turn) <= math.radians(p.division_angle) + 1e-12
        (a0, a1), (b0, b1) = (core_segment(sim, r) for r in rows)
        if p.end_rounding == 1.0:    # capsules: the round ends do not overlap at all
            assert segment_distance(a0, a1, b0, b1) >= 2 * p.width - 1e-6
        else:   # flat ends turned apart overlap at most at their corners (measured: under
            # 0.03 % of a cell's area at 4 and 10 degrees)
            w, radius = p.width, p.width * p.end_rounding
            area = float(rounded_pair_areas(a0, a1, b0, b1, w, radius)[0])
            assert area <= 0.005 * rod_area(w, p.length, p.end_rounding)
        # end to end along the mother's axis, centred on the mother's old centre: the
        # centres are half the mother's length apart (plus a small gap)
        ca, cb = (sim.world.positions()[r] for r in rows)
        axis = np.array([math.cos(angles[k]), math.sin(angles[k])])
        mother_length = p.length + math.ceil(p.length)
        slack = 0.1 * p.width + (math.ceil(p.length) - p.length)  # non-integer lengths
        assert abs((cb - ca) @ axis) == pytest.approx(mother_length / 2, abs=slack)
        assert np.allclose((ca + cb) / 2, [60 + 70 * (k % 5), 60 + 70 * (k // 5)])


def test_division_happens_at_full_length_only():
    sim = make_sim(["division"], width=300, height=300)
    full = math.ceil(sim.params.length)
    young = sim.add_cell(50, 50, 0.0, RECIPIENT, elongation=(5, full - 6))
    ready = sim.add_cell(150, 150, 0.0, RECIPIENT, elongation=(5, full - 5))
    sim.step()
    assert sim.ledger.column("fate")[young] == 0
    assert sim.ledger.column("fate")[ready] == 1
    assert sim.cells.n == 3


def test_daughters_inherit_role_plasmid_partner_strain_and_program():
    sim = make_sim(["division", "program"], width=400, height=400, program="oscillator",
                   populations=[{"strain": "a", "role": "recipient", "count": 0,
                                 "region": [0, 0, 400, 400]},
                                {"strain": "b", "role": "recipient", "count": 0,
                                 "region": [0, 0, 400, 400]}])
    full = math.ceil(sim.params.length)
    specs = [(DONOR, 0), (RECIPIENT, 1), (TRANSCONJUGANT, 1), (TRANSCONJUGANT, 0)]
    ids = [sim.add_cell(80 + 80 * k, 200, 0.4 * k, role, strain, elongation=(full, 0))
           for k, (role, strain) in enumerate(specs)]
    cells = sim.cells
    cells.partner[row_of(sim, ids[3])] = TRANSCONJUGANT   # a second-generation one
    state = np.array([[0.5, 1.5], [0.0, 0.0], [2.0, 3.0], [4.25, -1.0]])
    for cid, s in zip(ids, state, strict=True):
        if cells.plasmid[row_of(sim, cid)]:
            cells.program[row_of(sim, cid)] = s
    before = {cid: {c: np.copy(getattr(cells, c)[row_of(sim, cid)])
                    for c in ("role", "plasmid", "partner", "strain", "program")}
              for cid in ids}
    sim.stages["division"]()
    sim.check_invariants()
    for cid in ids:
        for d in (sim.ledger.column("daughter_a")[cid], sim.ledger.column("daughter_b")[cid]):
            r = row_of(sim, int(d))
            for col, value in before[cid].items():
                assert np.array_equal(getattr(cells, col)[r], value), (cid, col)
            assert not cells.conjugating[r]


def test_conjugating_cell_does_not_divide_until_the_pilus_ends():
    sim = make_sim(["division", "conjugation"], parameters={"c_time": 6, "p_d": 0.0})
    full = math.ceil(sim.params.length)
    d = sim.add_cell(100, 100, 0.0, DONOR, elongation=(full, 0))
    r = sim.add_cell(100, 109.6, 0.0, RECIPIENT)
    sim.stages["conjugation"].start(row_of(sim, d), row_of(sim, r))
    fates = []
    for _ in range(8):
        sim.step()
        sim.check_invariants()
        fates.append(int(sim.ledger.column("fate")[d]))
    # a pilus started before iteration 0 (as if in iteration -1) is removed at the start
    # of iteration c_time - 1 = 5, and the donor divides in that same iteration
    assert fates == [0, 0, 0, 0, 0, 1, 1, 1]
    assert sim.ledger.column("fate_iteration")[d] == 5
