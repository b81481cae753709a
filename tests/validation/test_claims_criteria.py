"""The criteria of experiments 1-3 can fail: their helpers on synthetic data, and
each row against a synthetic wrong model (a frozen channel, a copied program
state, a program that does not oscillate, transconjugants that do not spread)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conjugation_env.sim import Simulator, scene_from_mapping
from conjugation_env.validation.experiments import channel, conjugation, oscillator
from conjugation_env.validation.stats import (
    mean_crossings,
    ols_slope,
    paired_greater,
    share_above,
)


# --------------------------------------------------------------------------
# stats helpers
# --------------------------------------------------------------------------
def test_paired_greater_detects_a_shift_and_drops_ties_and_nans():
    rng = np.random.default_rng(0)
    b = rng.normal(size=20)
    res = paired_greater(b + 1.0, b)
    assert res["p"] < 1e-4 and res["n"] == 20 and res["n_greater"] == 20
    assert paired_greater(b, b + 1.0)["p"] > 0.99
    same = paired_greater(b, b)
    assert math.isnan(same["p"]) and same["n"] == 0 and same["n_pairs"] == 20
    a = b.copy()
    a[:5] = np.nan
    assert paired_greater(a, b)["n_pairs"] == 15
    with pytest.raises(ValueError, match="expected pairs"):
        paired_greater([1, 2], [1])


def test_share_above_by_replicate_bootstrap():
    trials = np.full(30, 4)
    high = share_above(np.full(30, 3), trials, 0.5, rng=1, n_boot=999)
    assert high["share"] == 0.75 and high["p"] == pytest.approx(1 / 1000)
    low = share_above(np.full(30, 1), trials, 0.5, rng=1, n_boot=999)
    assert low["p"] == 1.0
    none = share_above([0, 0], [0, 0], 0.5)
    assert math.isnan(none["share"]) and math.isnan(none["p"]) and none["replicates"] == 0
    with pytest.raises(ValueError, match="0 <= hits <= trials"):
        share_above([3], [2], 0.5)
    with pytest.raises(ValueError, match=r"threshold=1.5: expected a fraction in \[0, 1\]"):
        share_above([1], [2], 1.5)


def test_ols_slope_and_mean_crossings():
    x = np.arange(10.0)
    assert ols_slope(x, 3 * x + 1) == pytest.approx(3)
    assert math.isnan(ols_slope([1, 1], [2, 3]))
    t = np.linspace(0, 4, 400, endpoint=False)  # four periods
    assert mean_crossings(np.sin(2 * np.pi * t + 0.1)) == 8
    assert mean_crossings(np.ones(50)) == 0


# --------------------------------------------------------------------------
# 1. conjugation: the spreading rows fail when transconjugants do not spread
# --------------------------------------------------------------------------
def _plain_replicate(arm: str, seed: int, by_t: int, by_d: int, distance: float
                     ) -> dict:
    events = ([{"minutes": 150.0, "donor_role": 0, "next_to_t": False,
                "donor_distance": 12.0}] * by_d
              + [{"minutes": 300.0, "donor_role": 2, "next_to_t": True,
                  "donor_distance": 25.0}] * by_t)
    null = np.ones(19)
    return {"arm": arm, "seed": seed, "first_t": 150.0 if events else math.nan,
            "events": events, "counts": {"transconjugant": len(events)},
            "t_minutes": [0.0], "transconjugants": [0],
            "t_donor_distance": [distance] * len(events),
            "enrich_all": {"observed": 1, "expected": 1.0, "ratio": 1.0, "p": 0.5,
                           "null": null}}


def _conjugation_rows(paper_by_t: int, paper_distance: float) -> dict:
    results = {}
    for s in range(12):
        results[("paper", s)] = _plain_replicate("paper", s, paper_by_t, 2,
                                                 paper_distance + 0.1 * s)
        results[("equal", s)] = _plain_replicate("equal", s, 0, 2, 14.0 + 0.1 * s)
        results[("no_donate", s)] = _plain_replicate("no_donate", s, 0, 2, 14.0)
    m = conjugation._measure({a: [results[(a, s)] for s in range(12)]
                              for a in conjugation.ARMS}, 0)
    return {r["id"]: r["result"] for r in conjugation._rows(m, 12)}


def test_conjugation_rows_pass_only_when_transconjugants_spread_the_plasmid():
    assert _conjugation_rows(3, 30.0) == {"1a": "PASS", "1b": "PASS", "1d": "PASS",
                                          "1e": "PASS"}
    wrong = _conjugation_rows(0, 14.0)  # transconjugants as the control: no spreading
    assert wrong["1b"] == wrong["1d"] == wrong["1e"] == "FAIL"


def test_conjugation_arms():
    assert conjugation.arm_overrides("paper") == {}
    assert conjugation.arm_overrides("equal") == {"p_t1": 0.001, "p_t2": 0.001}
    assert conjugation.arm_overrides("no_donate") == {"transconjugants_donate": False}
    with pytest.raises(ValueError, match="arm='x': expected one of paper, equal"):
        conjugation.arm_overrides("x")


# --------------------------------------------------------------------------
# 2. channel: a frozen colony fails the mass balance, a random one the ordering
# --------------------------------------------------------------------------
def _channel_replicate(b: float, mu: float, order_late: float, k: int) -> dict:
    t = np.arange(0.0, 601.0, 10.0)
    density = np.minimum(0.9, 0.1 + 0.004 * t) + 0.01 * k
    order = np.full(len(t), order_late)
    order[0] = 0.62
    return {"minutes": t, "total": 10 + t // 10, "washed_out": np.zeros(len(t)),
            "density": density, "order_cos": order, "order_nematic": order - 0.3,
            "b": b, "mu": mu}


def _channel_rows(b: float, mu: float, order_late: float) -> dict:
    runs = {pl: [_channel_replicate(b, mu, order_late + 0.01 * k, k) for k in range(4)]
            for pl in channel.PLACEMENTS}
    per = channel._per_placement(runs, 600.0)
    return {r["id"]: r["result"] for r in channel._rows(per, "4 x 3")}


def test_channel_rows_fail_for_a_frozen_or_unaligned_colony():
    assert _channel_rows(0.003, 0.0032, 0.85) == {"2a": "PASS", "2b": "PASS",
                                                  "2c": "PASS"}
    assert _channel_rows(0.0003, 0.0032, 0.85)["2b"] == "FAIL"  # cells barely move out
    assert _channel_rows(0.003, 0.0032, 0.60)["2c"] == "FAIL"  # no alignment


def test_area_growth_of_a_free_cell_and_its_daughters():
    scene = scene_from_mapping({
        "name": "one", "effects": ["growth", "division"], "domain": {"width": 300,
                                                                      "height": 300},
        "populations": [{"strain": "a", "role": "recipient", "count": 1,
                         "region": [140, 140, 160, 160]}]})
    sim = Simulator(scene, seed=0)
    ids0, area0 = sim.cells.id.copy(), channel._areas(sim)
    gt = sim.params.length * sim.params.growth_speed
    sim.run(2 * gt + sim.params.growth_speed)  # just past two doublings, free
    assert sim.cells.n >= 3
    grown = channel._area_growth(ids0, area0, sim)
    assert grown == pytest.approx(math.log(channel._areas(sim).sum() / area0.sum()))
    assert grown > math.log(2.5)


# --------------------------------------------------------------------------
# 3. oscillator: a copied state or a silent program fails
# --------------------------------------------------------------------------
def _oscillator_replicate(t_std: float, donor_x: np.ndarray, max_x: np.ndarray) -> dict:
    t = np.arange(len(donor_x), dtype=float)
    n_t = (t >= 500).astype(int) * 5
    return {"seed": 0, "first_t": 500.0, "minutes": t, "max_x": max_x, "donor_x": donor_x,
            "donor_spread": np.zeros(len(t)), "donor_std": np.zeros(len(t)),
            "t_std": np.where(n_t >= 2, t_std, np.nan), "n_t": n_t, "n_d": np.full(len(t), 20)}


def _oscillator_rows(t_std: float, donor_x: np.ndarray, max_x: np.ndarray) -> dict:
    m = oscillator._measure([_oscillator_replicate(t_std, donor_x, max_x)] * 3)
    return {r["id"]: r["result"] for r in oscillator._rows(m)}


def test_oscillator_rows_fail_for_a_copied_state_or_a_silent_program():
    t = np.arange(1000.0)
    x = 38 + 38 * np.sin(2 * np.pi * t / 74)
    asynchronous = np.where(t >= 500, 76.0, x)  # after conjugation: a cell always high
    assert _oscillator_rows(20.0, x, asynchronous) == {"3a": "PASS", "3b": "PASS",
                                                       "3c": "PASS", "3d": "PASS"}
    copied = _oscillator_rows(0.0, x, x)  # transconjugants copy the donors' state
    assert copied["3b"] == copied["3d"] == "FAIL"
    silent = np.zeros(1000)
    assert _oscillator_rows(0.0, silent, silent)["3a"] == "FAIL"
