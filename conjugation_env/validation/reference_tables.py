"""The reference code's tables (package data) and the criterion that compares a run with them.

The tables are ``conjugation_env/validation/reference/*`` (their provenance in the
README there): per statistic and sample time the mean, sd (n - 1), min and max
over the reference's replicates (``*_summary.csv``), the per-run scalars
(``*_scalars_summary.csv``) and every replicate (``*_replicates.csv.gz``).  They
are read with :mod:`importlib.resources`, never from outside the package.

:class:`Band` is the distribution of one statistic over replicates at each time
(the reference's, or a run's from :func:`band_of`).  :func:`judge` applies the
criterion at every time both have a value:

    the run's mean m_p lies within the reference's [min, max], and
    |m_p - m_r| <= 2 sqrt(s_p^2/n_p + s_r^2/n_r) + 0.1 |m_r|

(s_p taken as 0 with a single replicate; the reference's values are printed to 6
significant digits, so both tests allow a relative 1e-5 for that rounding).  t = 0
is never judged (it is the placement, before any iteration); where the
reference's sd is 0 its [min, max] is one value, which the run's mean must then
equal.

A statistic is judged over all its times by :func:`passes`: the criterion must
hold at a share of the judged times at least ``min(self share, 0.95) - 0.05``,
where the self share (:func:`self_check`) is the lowest share of times at which
the reference holds the same criterion against itself (one half of its
replicates against the other).  With a band of 2 standard errors at each of up
to 400 sample times, "at every time" fails a model identical to the reference
by chance (11 of the pipe's 30 series fail it against themselves); calibrated on
the reference's own chance failures, the verdict fails a model that misses at
more times than the reference misses against itself.  A scalar (one judged
value) must hold.
"""

from __future__ import annotations

import csv
import gzip
import io
import math
from dataclasses import dataclass
from functools import cache
from importlib import resources

import numpy as np

__all__ = ["Band", "Verdict", "summary", "scalars", "replicates", "band_of", "judge",
           "holds", "self_check", "passes", "required_share", "fmt_band", "KINDS"]

#: The share of times a statistic must hold: the reference's own share against itself,
#: at most CAP, less SLACK (see the module docstring).
CAP, SLACK = 0.95, 0.05

#: The reference's experiments: (replicates, minutes, sample interval in minutes).
KINDS = {"pipe": (12, 900.0, 5.0), "surface": (20, 400.0, 1.0)}
#: Relative allowance for the reference tables' 6 significant digits.
ROUNDING = 1e-5


@dataclass(frozen=True)
class Band:
    """One statistic over replicates at times ``t`` (minutes): ``mean``, ``sd``
    (n - 1; NaN below 2 values), ``lo``, ``hi`` (min, max) and ``n`` (replicates
    with a value), arrays of one length; ``n_inf``: how many of the values are
    infinite (an event that never came: the mean is then infinite too)."""

    t: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    n: np.ndarray
    n_inf: np.ndarray | None = None

    def at(self, t: float) -> int | None:
        """The index of time ``t`` (None if it is not a sample time)."""
        k = np.flatnonzero(np.abs(self.t - t) < 1e-6)
        return int(k[0]) if len(k) else None


def _read(name: str) -> list[dict[str, str]]:
    """The rows of the package data file ``name`` (a ``.gz`` is decompressed)."""
    data = (resources.files(__package__) / "reference" / name).read_bytes()
    if name.endswith(".gz"):
        data = gzip.decompress(data)
    return list(csv.DictReader(io.StringIO(data.decode("utf-8"))))


def _num(text: str | None) -> float:
    return float(text) if text not in (None, "") else math.nan


def _check_kind(kind: str) -> None:
    if kind not in KINDS:
        raise ValueError(f"kind={kind!r}: expected one of {', '.join(map(repr, KINDS))}")


@cache
def summary(kind: str) -> dict[str, Band]:
    """The reference's per-time table of ``kind`` (``"pipe"`` or ``"surface"``):
    ``{statistic: Band}``."""
    _check_kind(kind)
    rows = _read(f"{kind}_summary.csv")
    t = np.array([_num(r["t"]) for r in rows])
    n_rep = np.array([_num(r["n_rep"]) for r in rows])
    names = [k[:-5] for k in rows[0] if k.endswith("_mean")]
    out = {}
    for s in names:
        col = {f: np.array([_num(r.get(f"{s}_{f}")) for r in rows])
               for f in ("mean", "sd", "min", "max", "n")}
        n = np.where(np.isfinite(col["n"]), col["n"], n_rep)
        out[s] = Band(t, col["mean"], col["sd"], col["min"], col["max"], n)
    return out


@cache
def scalars(kind: str) -> dict[str, Band]:
    """The reference's per-run scalars of ``kind``: ``{name: Band}`` of one value
    (``t`` NaN)."""
    _check_kind(kind)
    out = {}
    for r in _read(f"{kind}_scalars_summary.csv"):
        out[r["stat"]] = Band(*(np.array([_num(r.get(f))]) for f in (
            "t", "mean", "sd", "min", "max", "n")))
    return out


@cache
def replicates(kind: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Every replicate of ``kind``: the times and ``{statistic: (replicates, times)}``
    (replicates in seed order)."""
    _check_kind(kind)
    rows = _read(f"{kind}_replicates.csv.gz")
    seeds = sorted({int(r["seed"]) for r in rows})
    t = np.array(sorted({_num(r["t"]) for r in rows}))
    skip = {"exp", "seed", "t"}
    names = [k for k in rows[0] if k not in skip]
    out = {k: np.full((len(seeds), len(t)), np.nan) for k in names}
    row_of = {s: i for i, s in enumerate(seeds)}
    col_of = {float(x): j for j, x in enumerate(t)}
    for r in rows:
        i, j = row_of[int(r["seed"])], col_of[_num(r["t"])]
        for k in names:
            out[k][i, j] = _num(r[k])
    return t, out


def band_of(t: np.ndarray, values: np.ndarray) -> Band:
    """The :class:`Band` of ``values`` ((replicates, times); NaN: no value) at ``t``."""
    v = np.asarray(values, dtype=float).reshape(-1, len(t))
    ok = np.isfinite(v) | np.isinf(v)
    n = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(ok, v, 0.0)
        mean = np.where(n > 0, w.sum(axis=0) / np.maximum(n, 1), np.nan)
        dev = np.where(ok, v - mean, 0.0)
        sd = np.where(n > 1, np.sqrt((dev * dev).sum(axis=0) / np.maximum(n - 1, 1)), np.nan)
    lo = np.where(n > 0, np.where(ok, v, np.inf).min(axis=0), np.nan)
    hi = np.where(n > 0, np.where(ok, v, -np.inf).max(axis=0), np.nan)
    return Band(np.asarray(t, dtype=float), mean, sd, lo, hi, n.astype(float),
                np.isinf(v).sum(axis=0).astype(float))


def holds(m_p: float, s_p: float, n_p: float, m_r: float, s_r: float, n_r: float,
          lo: float, hi: float) -> tuple[bool, float]:
    """Whether the criterion holds at one time, and how badly it misses (0 when the
    run's mean equals the reference's; above 1: outside the tolerance or the
    range).  See the module docstring."""
    if not math.isfinite(m_p):
        return False, math.inf
    s_p = s_p if (n_p >= 2 and math.isfinite(s_p)) else 0.0
    s_r = s_r if math.isfinite(s_r) else 0.0
    slack = ROUNDING * max(abs(m_r), abs(lo), abs(hi)) + 1e-12
    tol = 2.0 * math.sqrt(s_p ** 2 / max(n_p, 1.0) + s_r ** 2 / max(n_r, 1.0)) + 0.1 * abs(m_r)
    diff = abs(m_p - m_r)
    miss = max(lo - m_p, m_p - hi, 0.0)
    ok = diff <= tol + slack and miss <= slack
    width = max(hi - lo, tol, 1e-12)
    badness = max(diff / max(tol, 1e-300) if diff > slack else 0.0,
                  1.0 + miss / width if miss > slack else 0.0)
    return ok, badness


@dataclass(frozen=True)
class Verdict:
    """The criterion at every judged time: ``t`` (minutes), ``ok`` per time,
    ``worst`` the index of the worst time (a failing one if any; None if no time
    was judged)."""

    t: np.ndarray
    ok: np.ndarray
    worst: int | None

    @property
    def passed(self) -> bool:
        """At least one time judged, and the criterion holds at all of them."""
        return len(self.ok) > 0 and bool(self.ok.all())

    @property
    def share(self) -> float:
        """Share of the judged times where it holds (NaN if none)."""
        return float(self.ok.mean()) if len(self.ok) else math.nan


def judge(ref: Band, run: Band, t_max: float = math.inf, skip_zero: bool = True) -> Verdict:
    """The criterion at every time of ``ref`` up to ``t_max`` where both have a value
    (t = 0 left out when ``skip_zero``)."""
    times, oks, bad = [], [], []
    for k, t in enumerate(ref.t):
        if (skip_zero and abs(t) < 1e-9) or t > t_max + 1e-9 or not math.isfinite(ref.mean[k]):
            continue
        j = run.at(t) if math.isfinite(t) else 0
        if j is None or run.n[j] == 0:
            continue
        ok, badness = holds(run.mean[j], run.sd[j], run.n[j], ref.mean[k], ref.sd[k],
                            ref.n[k], ref.lo[k], ref.hi[k])
        times.append(t)
        oks.append(ok)
        bad.append(badness)
    ok_arr, bad_arr = np.array(oks, dtype=bool), np.array(bad, dtype=float)
    worst = None
    if len(ok_arr):
        pool = np.flatnonzero(~ok_arr) if (~ok_arr).any() else np.arange(len(ok_arr))
        worst = int(pool[np.argmax(bad_arr[pool])])
    return Verdict(np.array(times, dtype=float), ok_arr, worst)


def self_check(kind: str, t_max: float = math.inf) -> dict[str, tuple[float, bool]]:
    """The criterion on the reference against itself: the mean of its first half of
    replicates judged against the mean, sd and n of its second half and the range of
    all of them, and the second half against the first.  (Halves' means lie within
    the whole range, so this measures how often the tolerance test alone fails a
    model identical to the reference by chance: a band of 2 standard errors of the
    difference, as with 12 replicates against 12.)  ``{statistic: (lowest share of
    times that hold, whether both halves pass)}``."""
    t, reps = replicates(kind)
    out = {}
    for name, v in reps.items():
        half = len(v) // 2
        a, b, whole = band_of(t, v[:half]), band_of(t, v[half:]), band_of(t, v)
        checks = [judge(Band(y.t, y.mean, y.sd, whole.lo, whole.hi, y.n), x, t_max)
                  for x, y in ((a, b), (b, a))]
        out[name] = (min(c.share for c in checks), all(c.passed for c in checks))
    return out


def required_share(self_share: float | None) -> float:
    """The share of judged times a statistic must hold (1 for a scalar: no self share)."""
    if self_share is None or not math.isfinite(self_share):
        return 1.0
    return min(self_share, CAP) - SLACK


def passes(verdict: Verdict, self_share: float | None) -> bool:
    """The statistic's verdict over all its judged times (see the module docstring)."""
    if len(verdict.ok) == 0:
        return False
    return verdict.share >= required_share(self_share) - 1e-12


def fmt_band(band: Band, k: int | None, digits: int = 4) -> str:
    """``"mean ± sd [min, max]"`` of ``band`` at index ``k`` ("n/a" without a value)."""
    if k is None or not (band.n[k] > 0) or not (math.isfinite(band.mean[k])
                                                 or math.isinf(band.mean[k])):
        return "n/a"

    def g(x: float) -> str:
        return f"{x:.{digits}g}" if math.isfinite(x) else ("inf" if x > 0 else "n/a")

    if band.n_inf is not None and band.n_inf[k] > 0:
        return (f"inf ({band.n_inf[k]:.0f} of {band.n[k]:.0f} without one) "
                f"[{g(band.lo[k])}, {g(band.hi[k])}]")
    sd = g(band.sd[k]) if math.isfinite(band.sd[k]) else "0"
    return f"{g(band.mean[k])} ± {sd} [{g(band.lo[k])}, {g(band.hi[k])}]"
