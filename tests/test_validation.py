"""The validation suite: criteria helpers on synthetic data, and a tiny run of
every experiment (1 replicate, short durations) through ``run_validation``."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from conjugation_env.validation import (
    EXPERIMENTS,
    FULL,
    QUICK,
    ROW_KEYS,
    ValidationConfig,
    contact_enrichment,
    estimate_seconds,
    first_transconjugant_time,
    interstrain_share,
    mean_greater_than_zero,
    median_censored,
    pooled_enrichment,
    run_validation,
    velocity_gradient_from_displacement,
    welch_greater,
)

TINY = ValidationConfig(
    name="tiny", plain_replicates=1, channel_replicates=1, cross_replicates=1,
    mixing_replicates=1, pipe_replicates=1, trap_replicates=1, workers=1,
    plain_minutes=80, n_permutations=49, channel_minutes=60, cross_minutes=120,
    mixing_minutes=60, mixing_mix_at=40, pipe_minutes=60, trap_minutes=60)

EXPECTED_IDS = {"1a", "1b", "1c", "2a", "2b", "2c", "3a", "3b", "3c", "3d",
                "4a", "4b", "4c", "4d", "S4e", "S4f", "5a", "5b", "5c", "5d", "5e", "5f"}


# --------------------------------------------------------------------------
# criteria helpers
# --------------------------------------------------------------------------
def grid_contacts(nx: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    """Contacts of a rectangular lattice of cells (4-neighbours), plus wall rows -1."""
    idx = np.arange(nx * ny).reshape(ny, nx)
    ra = np.concatenate([idx[:, :-1].ravel(), idx[:-1, :].ravel(), idx[0, :]])
    rb = np.concatenate([idx[:, 1:].ravel(), idx[1:, :].ravel(), np.full(nx, -1)])
    return ra, rb


def test_enrichment_above_one_for_a_clustered_labelling():
    ra, rb = grid_contacts(20, 20)
    labels = np.zeros(400, dtype=bool)
    labels.reshape(20, 20)[:5, :5] = True  # one 5x5 block of transconjugants
    res = contact_enrichment(labels, ra, rb, rng=1, n_permutations=199)
    assert res["observed"] == 40  # 2*5*4 internal edges of the block
    assert res["ratio"] > 5
    assert res["p"] == pytest.approx(1 / 200)
    assert len(res["null"]) == 199


def test_enrichment_near_one_for_random_labels():
    ra, rb = grid_contacts(30, 30)
    rng = np.random.default_rng(5)
    ratios, pvals = [], []
    for _ in range(20):
        labels = rng.random(900) < 0.3
        res = contact_enrichment(labels, ra, rb, rng=rng, n_permutations=99)
        ratios.append(res["ratio"])
        pvals.append(res["p"])
    assert np.mean(ratios) == pytest.approx(1.0, abs=0.05)
    assert np.mean(np.array(pvals) < 0.05) <= 0.2
    # the null's mean matches the analytic join-count expectation
    labels = rng.random(900) < 0.3
    res = contact_enrichment(labels, ra, rb, rng=2, n_permutations=999)
    k, n, edges = labels.sum(), 900, np.count_nonzero((ra >= 0) & (rb >= 0))
    assert res["expected"] == pytest.approx(edges * k * (k - 1) / (n * (n - 1)), rel=0.03)


def test_enrichment_pool_keeps_other_labels_fixed_and_degenerate_cases():
    ra, rb = grid_contacts(10, 10)
    labels = np.zeros(100, dtype=bool)
    labels[[0, 1]] = True
    pool = np.zeros(100, dtype=bool)
    pool[:2] = True  # only the two labelled cells may move: the null equals the observed
    res = contact_enrichment(labels, ra, rb, rng=0, n_permutations=20, pool=pool)
    assert res["observed"] == 1 and res["ratio"] == pytest.approx(1.0) and res["p"] == 1.0
    none = contact_enrichment(np.zeros(100, dtype=bool), ra, rb, n_permutations=10)
    assert none["observed"] == 0 and math.isnan(none["ratio"])
    pooled = pooled_enrichment([res, res])
    assert pooled["observed"] == 2 and pooled["ratio"] == pytest.approx(1.0)
    assert math.isnan(pooled_enrichment([])["ratio"])


def test_first_transconjugant_finder_and_censored_median():
    minutes = np.arange(0, 100, 0.5)
    series = np.zeros(len(minutes))
    assert math.isnan(first_transconjugant_time(minutes, series))
    series[57:] = 1
    series[80:] = 3
    assert first_transconjugant_time(minutes, series) == 28.5
    assert first_transconjugant_time([1, 2, 3], [0, 0, 2]) == 3.0
    assert median_censored([10, 20, 30]) == 20
    assert median_censored([10, math.nan, math.nan]) == math.inf
    assert median_censored([10, 30, math.nan]) == 30


def test_velocity_gradient_and_interstrain_share():
    x0 = np.array([[100.0, 40], [200, 40], [300, 40], [400, 40], [500, 40]])
    # expansion from the centre x = 300: speed proportional to the distance
    x1 = x0 + np.array([[-2.0, 0], [-1, 0], [0, 0], [1, 0], [2, 0]])
    g = velocity_gradient_from_displacement(x0, x1, 2.0, (300, 40), 0.0)
    assert g == pytest.approx(1 / 200, rel=0.02)
    assert velocity_gradient_from_displacement(x0, x0, 2.0, (300, 40)) == 0.0
    assert velocity_gradient_from_displacement(x0[:1], x1[:1], 2.0, (300, 40)) == 0.0
    strain = np.array([0, 0, 1, 1])
    ra, rb = np.array([0, 1, 2, 0]), np.array([1, 2, 3, -1])
    assert interstrain_share(strain, ra, rb) == pytest.approx(1 / 3)
    region = np.array([0, 0, 1, 1])
    assert interstrain_share(strain, ra, rb, region) == 0.0
    assert math.isnan(interstrain_share(strain, ra[:0], rb[:0]))


def test_statistical_helpers():
    rng = np.random.default_rng(0)
    a, b = rng.normal(1.0, 0.1, 15), rng.normal(0.5, 0.1, 15)
    assert welch_greater(a, b) < 1e-6 and welch_greater(b, a) > 0.99
    assert math.isnan(welch_greater([1.0], b))
    assert welch_greater([2.0, 2.0], [1.0, 1.0]) == 0.0
    assert mean_greater_than_zero(a) < 1e-6 and math.isnan(mean_greater_than_zero([1.0]))


def test_run_sizes_and_estimate():
    assert FULL.mixing_replicates == 15 and QUICK.mixing_replicates < FULL.mixing_replicates
    assert FULL.workers <= 2 and QUICK.workers <= 2
    assert estimate_seconds(QUICK) < 4 * 60
    assert estimate_seconds(TINY) < estimate_seconds(QUICK) < estimate_seconds(FULL)


# --------------------------------------------------------------------------
# a tiny run of every experiment
# --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("validation")
    lines: list[str] = []
    rows = run_validation(quick=False, out=out, seed_base=3, echo=lines.append, _config=TINY)
    return rows, out, lines


def test_tiny_run_rows(tiny_run):
    rows, _, _ = tiny_run
    assert {r["id"] for r in rows} == EXPECTED_IDS
    for r in rows:
        assert set(r) == set(ROW_KEYS)
        assert r["result"] in ("PASS", "FAIL")
        assert r["claim"] and r["measured"] and r["criterion"] and r["experiment"]
        assert r["figure"].endswith(".png")
    # donors of the deterministic oscillator are in exact synchrony
    assert next(r for r in rows if r["id"] == "3a")["result"] == "PASS"


def test_tiny_run_files(tiny_run):
    rows, out, lines = tiny_run
    for name in ("summary.csv", "summary.md", "results.json", "conjugation_dynamics.png",
                 "channel.png", "oscillator.png", "mixing.png", "geometry.png"):
        assert (out / name).stat().st_size > 0, name
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]
    with open(out / "summary.csv", newline="", encoding="utf-8") as f:
        table = list(csv.DictReader(f))
    assert [t["id"] for t in table] == [r["id"] for r in rows]
    assert list(table[0]) == list(ROW_KEYS)
    md = (out / "summary.md").read_text(encoding="utf-8")
    assert "| id | experiment | paper's claim | measured | criterion | result |" in md
    assert "Parameter choices and deviations" in md and "iterations per" in md
    assert md.count("**PASS**") + md.count("**FAIL**") == len(rows)
    raw = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert raw["config"]["name"] == "tiny" and raw["seed_base"] == 3
    assert len(raw["results"]) == (1 + 3 + 1 + 6 + 5)
    text = "\n".join(lines)
    assert "estimated" in text and all(r["id"] in text for r in rows)


def test_single_experiment_and_pool(tmp_path: Path):
    """One experiment alone, through the two-worker pool: same rows as serially."""
    cfg = ValidationConfig(
        name="tiny-pool", plain_replicates=2, channel_replicates=1, cross_replicates=1,
        mixing_replicates=1, pipe_replicates=1, trap_replicates=1, workers=2,
        experiments=("conjugation",), plain_minutes=60, n_permutations=19)
    rows = run_validation(False, tmp_path / "a", 11, echo=lambda s: None, _config=cfg)
    serial = run_validation(False, tmp_path / "b", 11, echo=lambda s: None,
                            _config=ValidationConfig(**{**cfg.__dict__, "workers": 1}))
    assert [r["id"] for r in rows] == ["1a", "1b", "1c"]
    assert rows == serial
    assert set(EXPERIMENTS) >= set(cfg.experiments)
