"""The validation's criteria helpers on synthetic data."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conjugation_env.sim.metrics import velocity_gradient
from conjugation_env.validation.stats import (
    cell_pairs,
    contact_enrichment,
    first_transconjugant_time,
    interstrain_share,
    mann_whitney_greater,
    mean_greater_than_zero,
    median_censored,
    pooled_enrichment,
    significant,
    welch_greater,
)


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
    assert math.isnan(median_censored([]))


def test_velocity_gradient_and_interstrain_share():
    x0 = np.array([[100.0, 40], [200, 40], [300, 40], [400, 40], [500, 40]])
    # expansion from the centre x = 300: speed proportional to the distance
    x1 = x0 + np.array([[-2.0, 0], [-1, 0], [0, 0], [1, 0], [2, 0]])
    g = velocity_gradient(x0, x1, 2.0, (300, 40), 0.0)
    assert g == pytest.approx(1 / 200, rel=0.02)
    assert velocity_gradient(x0, x0, 2.0, (300, 40)) == 0.0
    assert velocity_gradient(x0[:1], x1[:1], 2.0, (300, 40)) == 0.0
    strain = np.array([0, 0, 1, 1])
    ra, rb = np.array([0, 1, 2, 0]), np.array([1, 2, 3, -1])
    assert interstrain_share(strain, ra, rb) == pytest.approx(1 / 3)
    region = np.array([0, 0, 1, 1])
    assert interstrain_share(strain, ra, rb, region) == 0.0
    assert math.isnan(interstrain_share(strain, ra[:0], rb[:0]))


def test_cell_pairs_drop_walls_and_self_contacts():
    a, b = cell_pairs(np.array([0, 1, -1, 2]), np.array([1, 1, 3, -1]))
    assert a.tolist() == [0] and b.tolist() == [1]


def test_statistical_helpers():
    rng = np.random.default_rng(0)
    a, b = rng.normal(1.0, 0.1, 15), rng.normal(0.5, 0.1, 15)
    assert welch_greater(a, b) < 1e-6 and welch_greater(b, a) > 0.99
    assert math.isnan(welch_greater([1.0], b))
    assert welch_greater([2.0, 2.0], [1.0, 1.0]) == 0.0
    assert mean_greater_than_zero(a) < 1e-6 and math.isnan(mean_greater_than_zero([1.0]))
    assert mann_whitney_greater(a, b) < 1e-4 and math.isnan(mann_whitney_greater([], b))
    assert significant(0.01) and not significant(0.05) and not significant(math.nan)
