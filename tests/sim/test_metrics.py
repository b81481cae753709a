"""Metrics: sampling on the interval, CSV with a '#' header, Y = T/(R+T)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conjugation_env import __version__
from conjugation_env.runs import Observer, run
from conjugation_env.sim import DONOR, RECIPIENT, TRANSCONJUGANT, Simulator, load_scene
from conjugation_env.sim.metrics import MetricsRecorder, read_metrics_csv, sample_metrics

from .helpers import make_sim


def _plain(seed=1, **over):
    scene = load_scene("plain")
    params = scene.build_parameters({"growth_speed": 3, "p_d": 0.05, "p_t1": 0.3,
                                     "p_t2": 0.3, "c_time": 10,
                                     "real_Gt": 10.0, **over})  # 4.5 iterations/min
    return Simulator(scene, params, seed=seed)


def _record(sim, iterations, interval=None):
    """Sample on the run service's grid, as ``conjugation-env run`` does."""
    rec = MetricsRecorder(sim, interval)
    run(sim, [Observer(lambda _: rec.sample_once(), minutes=rec.interval)], until=iterations)
    return rec


@pytest.mark.parametrize("interval", [1.0, 2.0, 0.5, 0.1, 3.7])
def test_samples_once_per_interval(interval):
    sim = _plain()
    ipm = sim.params.iterations_per_minute
    rec = _record(sim, 120, interval)
    its = [int(r["iteration"]) for r in rec.rows]
    expected = sorted({math.ceil(k * interval * ipm - 1e-9)
                       for k in range(0, 1000) if k * interval * ipm <= 120 + 1e-9})
    assert its == expected
    minutes = np.array([r["minutes"] for r in rec.rows])
    if interval * ipm < 1:  # shorter than an iteration: every iteration is sampled
        assert its == list(range(121))
        return
    k = np.arange(len(minutes))
    # sample k is the first iteration at or after k intervals: one sample per interval
    assert np.all(minutes >= k * interval - 1e-9)
    assert np.all(minutes < k * interval + 1 / ipm)
    assert minutes[-1] > 120 / ipm - interval


def test_default_interval_is_the_scenes():
    sim = _plain()
    assert sim.scene.metrics_interval == 1.0
    rec = _record(sim, 45)
    assert [int(r["iteration"]) for r in rec.rows] == [0, 5, 9, 14, 18, 23, 27, 32, 36, 41, 45]


@pytest.mark.parametrize("bad", [0, -1.0, math.nan, math.inf, "1"])
def test_bad_interval_refused(bad):
    with pytest.raises(ValueError, match="interval"):
        MetricsRecorder(_plain(), bad)


def test_csv_header_and_round_trip(tmp_path):
    sim = _plain(seed=5)
    rec = _record(sim, 90)
    path = rec.to_csv(tmp_path / "out" / "metrics.csv", extra={"note": "run A"})
    lines = path.read_text().splitlines()
    header_lines = [ln for ln in lines if ln.startswith("#")]
    keys = [ln[2:].split(":")[0] for ln in header_lines]
    assert {"scene", "seed", "version", "parameters", "effects", "note"} <= set(keys)
    assert lines[: len(header_lines)] == header_lines  # header first
    header, cols = read_metrics_csv(path)
    assert header["scene"] == "plain" and header["seed"] == 5
    assert header["version"] == __version__
    assert header["parameters"] == sim.params.to_dict()
    assert header["parameters"]["growth_speed"] == 3
    assert header["effects"] == sorted(sim.effects) and header["note"] == "run A"
    table = rec.table()
    assert list(cols) == list(table)
    assert "Y" in cols and "minutes" in cols and "strain_donor" in cols
    for k in table:
        assert np.array_equal(cols[k], table[k].astype(float)), k
    assert not list(path.parent.glob("*.tmp"))


def test_empty_recorder_writes_only_the_header(tmp_path):
    rec = MetricsRecorder(_plain())
    header, cols = read_metrics_csv(rec.to_csv(tmp_path / "m.csv"))
    assert cols == {} and header["scene"] == "plain"


def test_Y_is_T_over_R_plus_T():
    sim = _plain(seed=2)
    rec = _record(sim, 150)
    t = rec.table()
    assert t["transconjugant"][-1] > 0  # conjugation did happen
    rt = t["recipient"] + t["transconjugant"]
    assert np.allclose(t["Y"], np.where(rt > 0, t["transconjugant"] / np.maximum(rt, 1), 0))
    assert np.array_equal(t["total"], t["donor"] + t["recipient"] + t["transconjugant"])
    assert np.all(np.diff(t["conjugations"]) >= 0)
    assert sim.Y == sim.counts()["transconjugant"] / (sim.counts()["recipient"]
                                                      + sim.counts()["transconjugant"])


def test_Y_without_recipients_or_transconjugants_is_zero():
    sim = make_sim([])
    sim.add_cell(100, 100, 0.0, DONOR)
    assert sample_metrics(sim)["Y"] == 0.0
    sim.add_cell(150, 150, 0.0, TRANSCONJUGANT)
    sim.add_cell(50, 50, 0.0, RECIPIENT)
    sim.add_cell(50, 150, 0.0, RECIPIENT)
    assert sample_metrics(sim)["Y"] == pytest.approx(1 / 3)


def test_order_metrics_of_aligned_and_crossed_cells():
    along = make_sim([], width=400, height=400)
    across = make_sim([], width=400, height=400)
    for k in range(6):
        along.add_cell(50 + 50 * k, 100, 0.0, RECIPIENT)
        across.add_cell(50 + 50 * k, 100, math.pi / 2, RECIPIENT)
    a, c = sample_metrics(along), sample_metrics(across)
    assert a["order_cos"] == pytest.approx(1) and a["order_nematic"] == pytest.approx(1)
    assert c["order_cos"] == pytest.approx(0, abs=1e-12)
    assert c["order_nematic"] == pytest.approx(-1)
    assert a["overlap_max"] == 0 and a["cells_in_region"] == 6


@pytest.mark.parametrize("rounding", [1.0, 0.6])
def test_density_counts_cells_in_the_monitored_region(rounding):
    sim = make_sim([], width=400, height=400, monitor={"region": [0, 0, 200, 400]},
                   parameters={"end_rounding": rounding})
    for k in range(4):
        sim.add_cell(50 + 100 * k, 200, 0.0, RECIPIENT)
    m = sample_metrics(sim)
    p = sim.params
    r = rounding * p.width   # the outline's area: 2 w L less the corners (4 - pi) r^2
    area = 2 * p.width * p.length - (4 - math.pi) * r * r
    assert m["cells_in_region"] == 2
    assert m["density"] == pytest.approx(2 * area / (200 * 400))


def test_overlap_metrics_see_touching_cells():
    sim = make_sim([])
    sim.add_cell(100, 100, 0.0, RECIPIENT)
    sim.add_cell(100, 108.0, 0.0, RECIPIENT)  # 2 units into each other
    sim.step()
    m = sample_metrics(sim)
    assert m["overlap_max"] == pytest.approx(2.0 / (2 * sim.params.width))


def test_program_max_columns():
    sim = make_sim(["program"], program="oscillator")
    sim.add_cell(100, 100, 0.0, DONOR)
    sim.run(10)
    m = sample_metrics(sim)
    assert m["program_max_x"] == sim.cells.program[:, 0].max() > 0
    assert "program_max_y" in m
    assert "program_max_x" not in sample_metrics(make_sim([]))


def test_strain_name_with_a_comma_round_trips(tmp_path):
    sim = make_sim([], populations=[{"strain": "E. coli, K-12", "role": "recipient",
                                     "count": 2, "region": [10, 10, 190, 190]}])
    rec = _record(sim, 5, interval=0.5)
    _, cols = read_metrics_csv(rec.to_csv(tmp_path / "m.csv"))
    assert np.array_equal(cols["strain_E. coli, K-12"], rec.table()["strain_E. coli, K-12"])


def test_csv_minutes_are_the_grid_and_iteration_is_when_the_sample_was_taken(tmp_path):
    """metrics.csv: ``minutes`` 0, 1, 2, ... (not 1.111, 3.111, ...), ``iteration``
    the first iteration at or after each, ceil(4.5 t); a last sample between two grid
    times (the run ends at iteration 47, 10.44 min) gives its own time."""
    sim = _plain()
    rec = MetricsRecorder(sim)
    run(sim, [Observer(lambda _: rec.sample_once(), minutes=rec.interval, at_end=True)],
        until=47)
    _, cols = read_metrics_csv(rec.to_csv(tmp_path / "metrics.csv"))
    assert cols["minutes"].tolist() == [*range(11), 47 / 4.5]
    assert cols["iteration"].tolist() == [0, 5, 9, 14, 18, 23, 27, 32, 36, 41, 45, 47]
    assert (tmp_path / "metrics.csv").read_text().splitlines()[-11].startswith("1.0,5,")


@pytest.mark.parametrize("interval", [0.1, 2.0, 3.7])
def test_grid_minutes_of_other_intervals(interval):
    sim = _plain()
    rec = _record(sim, 60, interval)
    per = interval * sim.params.iterations_per_minute
    for r in rec.rows:
        k = round(r["minutes"] / interval)
        assert r["minutes"] == pytest.approx(k * interval, abs=1e-9)
        assert r["iteration"] == math.ceil(k * per - 1e-9)  # the sampling rule


def test_resumed_rows_of_an_older_snapshot_get_grid_minutes():
    """Rows saved with the simulator's own time (before the grid column) are rewritten."""
    sim = _plain()
    rec = MetricsRecorder(sim)
    rec.load_state({"rows": [{"minutes": 5 / 4.5, "iteration": 5, "total": 40},
                             {"minutes": 14 / 4.5, "iteration": 14, "total": 40}]})
    assert [r["minutes"] for r in rec.rows] == [1.0, 3.0]
