"""Compare policies' final conjugation frequencies Y: per-policy summary and paired tests.

Input rows are :mod:`training.evaluate`'s episode records (``policy``, ``seed``,
``final_Y`` = T/(R+T) at the end of the episode, ``return``).

:func:`summarise`
    per policy: n, mean and sd of the final Y, t-based 95 % CI, gain over the
    reference (absolute and %), one-sided Welch t-test p and Mann-Whitney U p
    for "greater than the reference"; mean and sd of the return, and where the
    rows have them (strains_v0) the mean returns of the donor strains and of the
    recipient strains, the two sides of the competitive game.
:func:`pairwise`
    each policy against each reference, paired by env seed: every policy runs
    the same seeds, and the same seed gives the same trajectory until the
    policies' actions differ, so paired differences are far less noisy than
    the unpaired comparison: mean difference with its t-based 95 % CI, wins /
    ties / losses, one-sided paired t-test p and Wilcoxon signed-rank p for
    "greater than the reference".

p-values are None where undefined (the reference itself, fewer than two
episodes, zero variance, every difference zero).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["summarise", "pairwise", "markdown_table", "pairwise_table", "REFERENCE",
           "GROUP_COLUMNS",
           "SUMMARY_COLUMNS", "PAIRWISE_COLUMNS"]

#: The policy every other is compared with: the model left alone.
REFERENCE = "untouched"
SUMMARY_COLUMNS = ("policy", "n", "mean_Y", "sd_Y", "ci95_low", "ci95_high", "gain_Y",
                   "gain_pct", "welch_p", "mannwhitney_p", "mean_return", "sd_return",
                   "mean_return_donors", "mean_return_recipients")
#: Episode columns of an env with agent groups (strains_v0's donor and recipient
#: strains: the mean over the group's agents of each agent's summed rewards); empty
#: ("") for a single-agent env.
GROUP_COLUMNS = {"donors": "return_donors", "recipients": "return_recipients"}
#: Episode columns of group returns -> their summary means.
_GROUP_MEANS = {column: f"mean_{column}" for column in GROUP_COLUMNS.values()}
PAIRWISE_COLUMNS = ("policy", "reference", "n", "mean_diff", "ci95_low", "ci95_high", "wins",
                    "ties", "losses", "paired_t_p", "wilcoxon_p")


def _finite(x: float | None) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def summarise(rows: Sequence[dict[str, Any]], policies: Sequence[str],
              reference: str = REFERENCE) -> list[dict[str, Any]]:
    """One summary row per policy (columns :data:`SUMMARY_COLUMNS`); p-values
    are None for the reference itself and where undefined (e.g. zero variance),
    the group return means (strains_v0's donor and recipient strains) None where
    the episodes have no such group."""
    from scipy import stats

    by = {p: np.array([r["final_Y"] for r in rows if r["policy"] == p]) for p in policies}
    rets = {p: np.array([r["return"] for r in rows if r["policy"] == p]) for p in policies}
    ref = by[reference]
    out = []
    for p in policies:
        y, n = by[p], len(by[p])
        mean = float(y.mean())
        sd = float(y.std(ddof=1)) if n > 1 else 0.0
        half = float(stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n)) if n > 1 else 0.0
        gain = mean - float(ref.mean())
        welch = mwu = None
        if p != reference and n > 1 and len(ref) > 1:
            if sd > 0 or ref.std() > 0:
                welch = _finite(stats.ttest_ind(y, ref, equal_var=False,
                                                alternative="greater").pvalue)
            mwu = _finite(stats.mannwhitneyu(y, ref, alternative="greater").pvalue)
        out.append({"policy": p, "n": n, "mean_Y": mean, "sd_Y": sd,
                    "ci95_low": mean - half, "ci95_high": mean + half, "gain_Y": gain,
                    "gain_pct": _finite(100.0 * gain / ref.mean()) if ref.mean() > 0 else None,
                    "welch_p": welch, "mannwhitney_p": mwu,
                    "mean_return": float(rets[p].mean()),
                    "sd_return": float(rets[p].std(ddof=1)) if n > 1 else 0.0,
                    **_group_means(rows, p)})
    return out


def _group_means(rows: Sequence[dict[str, Any]], policy: str) -> dict[str, float | None]:
    """The mean of each group-return column over ``policy``'s episodes (None where
    its episodes have no value there: a single-agent env, or no such group)."""
    out = {}
    for column, mean in _GROUP_MEANS.items():
        vals = [r.get(column, "") for r in rows if r["policy"] == policy]
        out[mean] = (float(np.mean([float(v) for v in vals]))
                     if vals and all(v not in ("", None) for v in vals) else None)
    return out


def pairwise(rows: Sequence[dict[str, Any]], policies: Sequence[str],
             references: Sequence[str], column: str = "final_Y") -> list[dict[str, Any]]:
    """Each policy against each reference, paired by env seed (columns
    :data:`PAIRWISE_COLUMNS`): d = final Y(policy) - final Y(reference) per seed
    (``column="return"``: the same for the episode's return, the env's objective
    where it charges costs, e.g. strains_v0's burden).

    p-values are one-sided ("policy greater"), None where undefined (fewer than
    two pairs, or every difference zero).
    """
    from scipy import stats

    y = {(r["policy"], r["seed"]): float(r[column]) for r in rows}
    out = []
    for ref in references:
        for p in policies:
            if p == ref:
                continue
            seeds = sorted(s for (q, s) in y if q == p and (ref, s) in y)
            d = np.array([y[p, s] - y[ref, s] for s in seeds])
            n = len(d)
            mean = float(d.mean()) if n else float("nan")
            half = 0.0
            t_p = w_p = None
            if n > 1:
                sd = float(d.std(ddof=1))
                half = float(stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n))
                if np.any(d != 0):
                    if sd > 0:
                        t_p = _finite(stats.ttest_1samp(d, 0.0, alternative="greater").pvalue)
                    w_p = _finite(stats.wilcoxon(d, alternative="greater").pvalue)
            out.append({"policy": p, "reference": ref, "n": n, "mean_diff": mean,
                        "ci95_low": mean - half, "ci95_high": mean + half,
                        "wins": int((d > 0).sum()), "ties": int((d == 0).sum()),
                        "losses": int((d < 0).sum()), "paired_t_p": t_p, "wilcoxon_p": w_p})
    return out


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def markdown_table(summary: Sequence[dict[str, Any]],
                   labels: Mapping[str, str] | None = None) -> str:
    """The :func:`summarise` rows as a Markdown table; ``labels`` (policy -> text)
    names rows in place of the policy (e.g. ``tuned-schedule = schedule:220``,
    ``oracle (upper bound)``)."""
    labels = labels or {}
    groups = any(s.get(m) is not None for s in summary for m in _GROUP_MEANS.values())
    head = ("| policy | n | final Y mean ± sd | 95 % CI | gain vs untouched | Welch p (>) "
            "| Mann-Whitney p (>) | return mean ± sd |"
            + (" donor strains' return | recipient strains' return |" if groups else ""))
    lines = [head, "|" + "---|" * (10 if groups else 8)]
    for s in summary:
        gain = _fmt(s["gain_Y"]) + (f" ({s['gain_pct']:+.1f} %)" if s["gain_pct"] is not None
                                    else "")
        name = labels.get(s["policy"], s["policy"])
        line = (f"| {name} | {s['n']} | {s['mean_Y']:.4f} ± {s['sd_Y']:.4f} "
                f"| [{s['ci95_low']:.4f}, {s['ci95_high']:.4f}] | {gain} "
                f"| {_fmt(s['welch_p'])} | {_fmt(s['mannwhitney_p'])} "
                f"| {s['mean_return']:.4f} ± {s['sd_return']:.4f} |")
        if groups:
            line += "".join(f" {_fmt(s.get(m))} |" for m in _GROUP_MEANS.values())
        lines.append(line)
    return "\n".join(lines) + "\n"


def pairwise_table(pairs: Sequence[dict[str, Any]],
                   labels: Mapping[str, str] | None = None, quantity: str = "ΔY") -> str:
    """The :func:`pairwise` rows as a Markdown table (``labels`` as :func:`markdown_table`'s,
    for policies and references alike; ``quantity`` heads the difference column)."""
    labels = labels or {}
    head = (f"| policy | vs | n | mean {quantity} (paired) | 95 % CI | wins/ties/losses "
            "| paired t p (>) | Wilcoxon p (>) |")
    lines = [head, "|" + "---|" * 8]
    for s in pairs:
        policy = labels.get(s["policy"], s["policy"])
        ref = labels.get(s["reference"], s["reference"])
        lines.append(f"| {policy} | {ref} | {s['n']} | {s['mean_diff']:+.4f} "
                     f"| [{s['ci95_low']:+.4f}, {s['ci95_high']:+.4f}] "
                     f"| {s['wins']}/{s['ties']}/{s['losses']} | {_fmt(s['paired_t_p'])} "
                     f"| {_fmt(s['wilcoxon_p'])} |")
    return "\n".join(lines) + "\n"
