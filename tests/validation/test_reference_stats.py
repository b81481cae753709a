"""The reference statistics (conjugation_env.validation.reference_stats) on colonies whose
answer is known, and their derived definitions against the reference's own tables."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conjugation_env.sim import Simulator, scene_from_mapping
from conjugation_env.sim.params import rod_area
from conjugation_env.validation.capsules import capsule_pair_areas
from conjugation_env.validation.reference_stats import (
    Recorder,
    box_density,
    cell_axes,
    first_at_least,
    growth_rates,
    overlap_shares,
    round_significant,
    velocity_fit,
    wall_reach,
    washout_sustained,
)
from conjugation_env.validation.reference_tables import replicates, scalars

W = 5.0


def rods(xy, angle_deg, length):
    xy = np.asarray(xy, dtype=float)
    return cell_axes(xy, np.radians(np.asarray(angle_deg, dtype=float)),
                     np.asarray(length, dtype=float), W)


def test_cell_axes_span_the_core():
    p, q = rods([[100, 50]], [90], [30])
    np.testing.assert_allclose(p, [[100, 40]], atol=1e-12)
    np.testing.assert_allclose(q, [[100, 60]], atol=1e-12)


def test_overlap_shares_of_two_overlapping_cells_and_a_free_one():
    p, q = rods([[100, 50], [100, 58], [300, 50]], [0, 0, 90], [20, 20, 20])
    shared = float(capsule_pair_areas(p[:1], q[:1], p[1:2], q[1:2], W)[0])
    area = float(rod_area(W, 20.0))
    frac, worst = overlap_shares(p, q, W)
    assert frac == pytest.approx(shared / (3 * area), rel=1e-12)  # each pair once
    assert worst == pytest.approx(shared / area, rel=1e-12)
    assert overlap_shares(p[2:], q[2:], W) == (0.0, 0.0)
    p2, q2 = rods([[100, 50], [100, 60]], [0, 0], [20, 20])  # touching only
    assert overlap_shares(p2, q2, W)[0] == pytest.approx(0.0, abs=1e-9)


def test_box_density_clips_the_outline_and_counts_centres():
    box = (150.0, 42.5, 450.0, 107.5)
    # one cell inside, one across x = 150 through its centre (centre on the edge: counted),
    # one across x = 450 with its centre outside
    p, q = rods([[300, 75], [150, 75], [452, 75]], [0, 0, 0], [20, 20, 20])
    dens, dens_c, n = box_density(p, q, W, box)
    area = float(rod_area(W, 20.0))
    size = 300 * 65
    right = 2 * W * 3 + math.pi * W * W / 2  # x 442-450 of the cell spanning 442-462
    assert dens == pytest.approx((area + area / 2 + right) / size, rel=1e-12)
    assert dens_c == pytest.approx(2 * area / size, rel=1e-12)
    assert n == 2


def test_wall_reach():
    walls = [((0.0, 37.5), (600.0, 37.5), 5.0), ((0.0, 112.5), (600.0, 112.5), 5.0)]
    # a horizontal cell resting 0.3 into the lower wall; a vertical one reaching 2 into
    # the upper wall; one in the middle
    p, q = rods([[100, 42.5 + 4.7], [200, 107.5 - 13], [300, 75]], [0, 90, 0], [20, 30, 20])
    reach = wall_reach(p, q, W, walls)
    np.testing.assert_allclose(reach, [0.3, 2.0, -27.5], atol=1e-9)


def test_velocity_fit_recovers_a_uniform_stretching_field():
    rng = np.random.default_rng(0)
    x0 = rng.uniform(0, 600, 300)
    a, b, minutes = 0.02, 0.003, 5.0
    x1 = x0 + minutes * (a + b * (x0 - 300))
    # x is the mean of the two centres: v = a + b (x0 - 300) exactly, x = x0 + v t / 2
    xm = 0.5 * (x0 + x1)
    got_a, got_b, n = velocity_fit(x0, x1, minutes)
    sel = np.abs(xm - 300) < 250
    expected_b = np.polyfit(xm[sel] - 300, (x1 - x0)[sel] / minutes, 1)
    assert n == int(sel.sum()) < 300
    assert got_b == pytest.approx(expected_b[0], rel=1e-10)
    assert got_a == pytest.approx(expected_b[1], rel=1e-10)
    assert got_b == pytest.approx(b / (1 + b * minutes / 2), rel=1e-10)
    assert all(math.isnan(v) for v in velocity_fit([300.0], [301.0], 5.0)[:2])


def test_growth_rates_of_an_exponential_population():
    t = np.arange(0, 301, 5.0)
    n = 20 * np.exp(0.01 * t)
    g, r = growth_rates(t, n, np.zeros_like(t))
    assert np.isnan(g[t < 100]).all()
    np.testing.assert_allclose(g[t >= 100], 0.01, rtol=1e-12)
    k = int(np.flatnonzero(t == 200)[0])
    j = int(np.flatnonzero(t == 100)[0])
    assert r[k] == pytest.approx((n[k] - n[j]) / 100 / n[j:k + 1].mean(), rel=1e-12)


def test_derived_definitions_reproduce_the_reference_tables():
    """t_full, growth_rate_100, prod_rate_100 and t_washout_sustained of the reference's
    replicates, computed here from their N, washed and density, are the reference's."""
    t, reps = replicates("pipe")
    sustained = []
    for k in range(len(reps["N"])):
        g, r = growth_rates(t, reps["N"][k], reps["washed"][k])
        np.testing.assert_allclose(g, reps["growth_rate_100"][k], rtol=1e-4, atol=1e-9)
        np.testing.assert_allclose(r, reps["prod_rate_100"][k], rtol=1e-4, atol=1e-9)
        assert first_at_least(t, reps["density"][k]) == reps["t_full"][k][0]
        sustained.append(washout_sustained(t, reps["washed"][k]))
    ref = scalars("pipe")["t_washout_sustained"]
    assert np.mean(sustained) == pytest.approx(ref.mean[0], rel=1e-5)
    assert np.std(sustained, ddof=1) == pytest.approx(ref.sd[0], rel=1e-4)
    assert (min(sustained), max(sustained)) == (ref.lo[0], ref.hi[0])


def test_washout_sustained_on_a_made_up_series():
    t = np.arange(0, 101, 5.0)
    washed = np.zeros_like(t)
    washed[t >= 10] = 1            # a first removal, then 50 quiet minutes
    for start in (60, 80, 100):    # then one every 20 min
        washed[t >= start] += 1
    # blocks of 25 min from 35 on: [35, 60], [60, 85], [85, 100] each hold one
    assert washout_sustained(t, washed) == 35.0
    assert math.isnan(washout_sustained(t, np.zeros_like(t)))


def test_round_significant():
    assert round_significant(np.array([0.123456789, 12345678.0, np.nan])) [:2] == [
        0.123457, 12345700.0]


def _star_sim() -> Simulator:
    """A central cell touched by five others that do not touch each other."""
    scene = scene_from_mapping({
        "name": "star", "effects": [], "domain": {"width": 300, "height": 300},
        "populations": [{"strain": "recipient", "role": "recipient", "count": 0,
                         "region": [0, 0, 300, 300]}]})
    sim = Simulator(scene, seed=0)
    sim.add_cell(100, 100, 0.0, role=1, elongation=(15, 0))  # 30 long: x 85-115
    for x, y in ((93, 112), (107, 112), (93, 88), (107, 88)):   # upright, 0.5 into it
        sim.add_cell(x, y, math.pi / 2, role=1)
    sim.add_cell(122, 100, 0.0, role=1)                          # end to end, 0.5 into it
    sim.check_row_order()
    return sim


def test_blocked_and_touching_counts_read_the_growth_rule():
    sim = _star_sim()
    sim.step()  # contacts exist once a physics step has run
    rec = Recorder(sim, "surface", 1.0, 400.0)
    rec.sample(sim)
    assert rec.rows["blocked_frac"][0] == pytest.approx(1 / 6)
    assert rec.rows["mean_touching"][0] == pytest.approx(10 / 6)
    assert rec.rows["max_length"][0] == 30.0
    assert rec.rows["N"][0] == 6 and rec.rows["R"][0] == 6 and rec.rows["Y"][0] == 0.0


def test_recorder_refuses_an_unknown_kind():
    with pytest.raises(ValueError, match="kind='channel'"):
        Recorder(_star_sim(), "channel", 1.0, 400.0)
