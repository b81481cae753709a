"""The criteria helpers: pure functions on measured numbers (no simulation, no files).

Event times (:func:`first_transconjugant_time`, :func:`median_censored`),
contact statistics (:func:`contact_enrichment`, :func:`pooled_enrichment`,
:func:`interstrain_share`, :func:`cell_pairs`) and the one-sided tests the
criteria use at :data:`ALPHA` (:func:`welch_greater`,
:func:`mann_whitney_greater`, :func:`mean_greater_than_zero`,
:func:`significant`).  Times are simulated minutes; contacts are the row
pairs of ``world.contacts()`` (``-1`` = a wall).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import stats

__all__ = ["ALPHA", "first_transconjugant_time", "median_censored", "cell_pairs",
           "contact_enrichment", "pooled_enrichment", "interstrain_share", "welch_greater",
           "mann_whitney_greater", "mean_greater_than_zero", "significant",
           "paired_greater", "share_above", "ols_slope", "mean_crossings", "nan_mean",
           "fisher_greater"]

#: Significance level of every one-sided test.
ALPHA = 0.05


def first_transconjugant_time(minutes: Sequence[float], transconjugants: Sequence[float]
                              ) -> float:
    """First time (minutes) at which the series of transconjugants (or of cumulative
    conjugation events) is positive; NaN if it never is."""
    minutes = np.asarray(minutes, dtype=float)
    hit = np.flatnonzero(np.asarray(transconjugants) > 0)
    return float(minutes[hit[0]]) if len(hit) else math.nan


def median_censored(times: Sequence[float]) -> float:
    """Median of event times where NaN means "no event in the run" (later than
    any observed time, so +inf); inf if at least half the replicates had none."""
    t = np.asarray(times, dtype=float)
    if len(t) == 0:
        return math.nan
    return float(np.median(np.where(np.isnan(t), np.inf, t)))


def cell_pairs(ra: np.ndarray, rb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cell-cell contacts among contact rows ``ra, rb``: wall contacts (``-1``)
    and self-contacts dropped."""
    ra, rb = np.asarray(ra, dtype=np.int64), np.asarray(rb, dtype=np.int64)
    keep = (ra >= 0) & (rb >= 0) & (ra != rb)
    return ra[keep], rb[keep]


def contact_enrichment(labels: np.ndarray, ra: np.ndarray, rb: np.ndarray,
                       rng: np.random.Generator | int = 0, n_permutations: int = 999,
                       pool: np.ndarray | None = None) -> dict[str, Any]:
    """Join-count test: are labelled cells' contacts enriched in labelled cells?

    ``labels``: boolean per cell row; ``ra, rb``: contact rows (``-1`` = wall,
    dropped).  Observed = contacts joining two labelled cells; the null
    permutes the labels among the cells of ``pool`` (default: all), keeping
    the others fixed.  Returns observed, expected (mean of the null), ratio
    (observed/expected, NaN when expected is 0), one-sided p =
    (1 + #null >= observed)/(1 + n) and the null sample.
    """
    labels = np.asarray(labels, dtype=bool)
    ra, rb = cell_pairs(ra, rb)
    rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
    observed = int(np.count_nonzero(labels[ra] & labels[rb]))
    pool_rows = np.flatnonzero(np.ones(len(labels), dtype=bool) if pool is None
                               else np.asarray(pool, dtype=bool))
    null = np.zeros(n_permutations)
    if len(pool_rows) and len(ra):
        tiled = np.tile(labels, (n_permutations, 1))
        tiled[:, pool_rows] = rng.permuted(np.tile(labels[pool_rows], (n_permutations, 1)),
                                           axis=1)
        null = np.count_nonzero(tiled[:, ra] & tiled[:, rb], axis=1).astype(float)
    expected = float(null.mean()) if n_permutations else math.nan
    ratio = observed / expected if expected > 0 else math.nan
    p = (1 + int(np.count_nonzero(null >= observed))) / (1 + n_permutations)
    return {"observed": observed, "expected": expected, "ratio": ratio, "p": p,
            "null": null}


def pooled_enrichment(results: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Pool :func:`contact_enrichment` results (same number of permutations):
    summed observed against the summed null (permutation k of every replicate)."""
    results = [r for r in results if len(r["null"])]
    if not results:
        return {"observed": 0.0, "expected": math.nan, "ratio": math.nan, "p": math.nan}
    observed = float(sum(r["observed"] for r in results))
    null = np.sum([np.asarray(r["null"], dtype=float) for r in results], axis=0)
    expected = float(null.mean())
    return {"observed": observed, "expected": expected,
            "ratio": observed / expected if expected > 0 else math.nan,
            "p": (1 + int(np.count_nonzero(null >= observed))) / (1 + len(null))}


def interstrain_share(strain: np.ndarray, ra: np.ndarray, rb: np.ndarray,
                      region: np.ndarray | None = None) -> float:
    """Share of cell-cell contacts joining two strains (NaN without contacts);
    ``region``: an integer label per cell (-1 = outside), only contacts between
    two cells with the same label >= 0 count."""
    ra, rb = cell_pairs(ra, rb)
    strain = np.asarray(strain)
    if region is not None:
        region = np.asarray(region)
        keep = (region[ra] >= 0) & (region[ra] == region[rb])
        ra, rb = ra[keep], rb[keep]
    if len(ra) == 0:
        return math.nan
    return float(np.count_nonzero(strain[ra] != strain[rb]) / len(ra))


def _finite(a: Sequence[float]) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return a[np.isfinite(a)]


def welch_greater(a: Sequence[float], b: Sequence[float]) -> float:
    """One-sided Welch t-test p for mean(a) > mean(b); NaN with < 2 values in
    a group; with no variance at all, 0 or 1 by the sign of the difference."""
    a, b = _finite(a), _finite(b)
    if len(a) < 2 or len(b) < 2:
        return math.nan
    if np.var(a) == 0 and np.var(b) == 0:
        return 0.0 if a.mean() > b.mean() else 1.0
    return float(stats.ttest_ind(a, b, equal_var=False, alternative="greater").pvalue)


def mann_whitney_greater(a: Sequence[float], b: Sequence[float]) -> float:
    """One-sided Mann-Whitney U p for a > b (NaN with an empty group)."""
    a, b = _finite(a), _finite(b)
    if len(a) == 0 or len(b) == 0:
        return math.nan
    return float(stats.mannwhitneyu(a, b, alternative="greater").pvalue)


def mean_greater_than_zero(a: Sequence[float]) -> float:
    """One-sided one-sample t-test p for mean(a) > 0 (NaN with < 2 values)."""
    a = _finite(a)
    if len(a) < 2:
        return math.nan
    if np.var(a) == 0:
        return 0.0 if a.mean() > 0 else 1.0
    return float(stats.ttest_1samp(a, 0.0, alternative="greater").pvalue)


def significant(p: float) -> bool:
    """Whether a p-value is below :data:`ALPHA` (NaN: not significant)."""
    return bool(np.isfinite(p) and p < ALPHA)


# --------------------------------------------------------------------------
# paired controls, shares over replicates, slopes and oscillations
# (the conjugation, channel and oscillator experiments)
# --------------------------------------------------------------------------
def paired_greater(a: Sequence[float], b: Sequence[float]) -> dict[str, float]:
    """One-sided Wilcoxon signed-rank test for ``a > b`` on paired values (the
    same seed in two conditions).  Pairs with a NaN are dropped, and so are
    equal pairs (``zero_method="wilcox"``).  Returns ``n_pairs`` (finite
    pairs), ``n`` (those that differ), ``n_greater`` (those with a > b) and
    ``p`` (NaN without a pair that differs)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"paired_greater: {a.size} and {b.size} values; expected pairs")
    finite = np.isfinite(a) & np.isfinite(b)
    d = a[finite] - b[finite]
    nz = d[d != 0]
    p = (math.nan if len(nz) == 0 else
         float(stats.wilcoxon(nz, alternative="greater", zero_method="wilcox").pvalue))
    return {"n_pairs": float(len(d)), "n": float(len(nz)),
            "n_greater": float(np.count_nonzero(nz > 0)), "p": p}


def share_above(hits: Sequence[float], trials: Sequence[float], threshold: float,
                rng: np.random.Generator | int = 0, n_boot: int = 9999) -> dict[str, float]:
    """Is the pooled share ``sum(hits) / sum(trials)`` over replicates above
    ``threshold`` (a fraction in [0, 1])?  One-sided replicate bootstrap:
    resample the replicates with replacement ``n_boot`` times; ``p`` = (1 +
    resamples whose pooled share <= threshold) / (1 + n_boot).  Replicates
    without a trial are dropped; share and p are NaN without any trial."""
    hits, trials = np.asarray(hits, dtype=float), np.asarray(trials, dtype=float)
    if hits.shape != trials.shape or np.any(hits > trials) or np.any(hits < 0):
        raise ValueError("share_above: expected 0 <= hits <= trials, one pair per replicate")
    if not 0.0 <= threshold <= 1.0:
        raise ValueError(f"share_above: threshold={threshold!r}: expected a fraction in "
                         "[0, 1]")
    keep = trials > 0
    hits, trials = hits[keep], trials[keep]
    if len(trials) == 0:
        return {"share": math.nan, "p": math.nan, "hits": 0.0, "trials": 0.0,
                "replicates": 0.0}
    rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
    pick = rng.integers(0, len(trials), size=(n_boot, len(trials)))
    boot = hits[pick].sum(axis=1) / trials[pick].sum(axis=1)
    return {"share": float(hits.sum() / trials.sum()),
            "p": (1 + int(np.count_nonzero(boot <= threshold))) / (1 + n_boot),
            "hits": float(hits.sum()), "trials": float(trials.sum()),
            "replicates": float(len(trials))}


def nan_mean(values: Any) -> float:
    """Mean of ``values`` ignoring NaN; NaN (without numpy's warning) when no value is
    finite."""
    v = np.asarray(values, dtype=float)
    return float(np.nanmean(v)) if np.isfinite(v).any() else math.nan


def ols_slope(x: Sequence[float], y: Sequence[float]) -> float:
    """Least-squares slope of ``y`` against ``x`` over the finite pairs (NaN with
    fewer than two distinct ``x``)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if len(x) < 2 or np.ptp(x) == 0:
        return math.nan
    x0 = x - x.mean()
    return float(x0 @ (y - y.mean()) / (x0 @ x0))


def mean_crossings(series: Sequence[float]) -> int:
    """How many times the finite values of ``series`` cross their own mean (an
    oscillation of k full periods crosses it about 2k times; 0 for a constant)."""
    s = _finite(series)
    if len(s) < 2 or np.ptp(s) == 0:
        return 0
    side = np.sign(s - s.mean())
    side = side[side != 0]
    return int(np.count_nonzero(side[1:] != side[:-1]))


# --------------------------------------------------------------------------
# counts of cases (the geometry experiment's section; imported by name)
# --------------------------------------------------------------------------
def fisher_greater(k_a: int, n_a: int, k_b: int, n_b: int) -> float:
    """One-sided Fisher exact p that the share of cases ``k_a / n_a`` is greater than
    ``k_b / n_b`` (counts of cases with an event among ``n`` cases each); NaN when a
    group is empty; a count outside ``[0, n]`` is an error."""
    for name, k, n in (("k_a", k_a, n_a), ("k_b", k_b, n_b)):
        if not (0 <= int(k) <= int(n)):
            raise ValueError(f"fisher_greater: {name}={k!r}: expected a count in "
                             f"[0, {n}]")
    if n_a == 0 or n_b == 0:
        return math.nan
    table = [[int(k_a), int(n_a) - int(k_a)], [int(k_b), int(n_b) - int(k_b)]]
    return float(stats.fisher_exact(table, alternative="greater").pvalue)
