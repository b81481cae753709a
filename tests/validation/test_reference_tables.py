"""The reference's tables as package data and the side-by-side criterion
(conjugation_env.validation.reference_tables) on made-up tables."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conjugation_env.validation.reference_tables import (
    Band,
    band_of,
    fmt_band,
    holds,
    judge,
    replicates,
    scalars,
    self_check,
    summary,
)


def band(t, mean, sd, lo, hi, n):
    return Band(*(np.asarray(v, dtype=float) for v in (t, mean, sd, lo, hi, n)))


def test_the_tables_are_package_data():
    pipe, surface = summary("pipe"), summary("surface")
    assert pipe["N"].t[0] == 0 and pipe["N"].t[-1] == 900 and len(pipe["N"].t) == 181
    assert pipe["N"].mean[0] == 20 and pipe["N"].n[0] == 12
    assert np.isnan(pipe["vel_b"].mean[0]) and pipe["vel_b"].n[1] == 12
    assert surface["T"].t[-1] == 400 and surface["T"].n[0] == 20
    assert scalars("pipe")["t_full"].mean[0] == pytest.approx(360.833)
    assert scalars("surface")["first_T_time"].lo[0] == pytest.approx(32.4444)
    t, reps = replicates("pipe")
    assert reps["N"].shape == (12, 181)
    # the replicates agree with the summary
    np.testing.assert_allclose(np.nanmean(reps["density"], axis=0), pipe["density"].mean,
                               rtol=1e-5)
    with pytest.raises(ValueError, match="kind='channel'"):
        summary("channel")


def test_holds_on_made_up_numbers():
    # within the range and within 2 standard errors (+ 10 % of the mean)
    assert holds(10.5, 1.0, 12, 10.0, 1.0, 12, 8.0, 12.0)[0]
    # the same distance, but outside the reference's range
    assert not holds(10.5, 1.0, 12, 10.0, 1.0, 12, 8.0, 10.4)[0]
    # inside the range but too far: tolerance 2 sqrt(1/12 + 1/12) + 1 = 1.816
    ok, bad = holds(11.9, 1.0, 12, 10.0, 1.0, 12, 8.0, 12.0)
    assert not ok and bad > 1
    assert holds(11.8, 1.0, 12, 10.0, 1.0, 12, 8.0, 12.0)[0]
    # no spread in the reference: its one value must be met (to its 6 digits)
    assert holds(15.0, 0.0, 12, 15.0, 0.0, 12, 15.0, 15.0)[0]
    assert not holds(14.97, 0.05, 12, 15.0, 0.0, 12, 15.0, 15.0)[0]
    # one replicate: its sd counts as 0
    assert holds(10.1, math.nan, 1, 10.0, 1.0, 12, 8.0, 12.0)[0]
    # an event that never came
    assert holds(math.inf, math.nan, 12, 10.0, 1.0, 12, 8.0, 12.0) == (False, math.inf)


def test_judge_skips_t0_and_late_times_and_names_the_worst():
    ref = band([0, 5, 10, 15], [1, 2, 3, 4], [0.1] * 4, [0, 1, 2, 3], [2, 3, 4, 5], [12] * 4)
    run = band([0, 5, 10, 15], [9, 2, 3.9, 9], [0.1] * 4, [0] * 4, [9] * 4, [4] * 4)
    v = judge(ref, run, t_max=10)
    np.testing.assert_array_equal(v.t, [5, 10])
    np.testing.assert_array_equal(v.ok, [True, False])
    assert v.worst == 1 and not v.passed and v.share == 0.5
    assert judge(ref, run, t_max=5).passed
    empty = judge(ref, band([0], [1], [0], [1], [1], [0]))
    assert not empty.passed and empty.worst is None and math.isnan(empty.share)


def test_band_of_and_its_text():
    b = band_of(np.array([0.0, 5.0]), np.array([[1.0, np.nan], [3.0, 4.0]]))
    np.testing.assert_allclose(b.mean, [2.0, 4.0])
    np.testing.assert_allclose(b.sd[:1], [math.sqrt(2)])
    assert math.isnan(b.sd[1]) and list(b.n) == [2, 1]
    assert fmt_band(b, 0) == "2 ± 1.414 [1, 3]"
    assert fmt_band(b, 1) == "4 ± 0 [4, 4]" and fmt_band(b, None) == "n/a"


def test_self_check_gives_a_share_per_statistic():
    checked = self_check("surface", t_max=100)
    assert set(checked) >= {"N", "T", "Y", "mean_length"}
    assert all(0 <= share <= 1 for share, _ in checked.values())
    assert checked["N"] == (1.0, True)


def test_the_verdict_is_calibrated_on_the_reference_s_own_chance_failures():
    from conjugation_env.validation.reference_tables import Verdict, passes, required_share

    def verdict(held: int, of: int) -> Verdict:
        ok = np.arange(of) < held
        return Verdict(np.arange(1.0, of + 1.0), ok, int(np.argmin(ok)) if held < of else 0)

    assert required_share(1.0) == pytest.approx(0.90)   # capped at 95 %, less 5 points
    assert required_share(0.80) == pytest.approx(0.75)  # a noisy statistic: its own share
    assert required_share(None) == 1.0                  # a scalar must hold
    assert passes(verdict(91, 100), 1.0) and not passes(verdict(89, 100), 1.0)
    assert passes(verdict(76, 100), 0.8) and not passes(verdict(70, 100), 0.8)
    assert passes(verdict(1, 1), None) and not passes(verdict(0, 1), None)
    assert not passes(Verdict(np.zeros(0), np.zeros(0, dtype=bool), None), 1.0)
