"""Validation suite: the paper's claims re-measured on this simulator (issue 8).

``conjugation-env validate [--quick] [--out DIR] [--seed-base S]`` calls
:func:`run_validation`, which runs five experiments of the paper
(Goñi-Moreno & Amos, "Discrete modelling of bacterial conjugation dynamics",
sections *Validation*, *Internal cell program*, *Effects of mixing*) on the
shipped scenes, judges each claim by a criterion fixed in advance, writes
figures and a summary table (``summary.csv``, ``summary.md``, raw numbers in
``results.json``) under ``out``, prints the table and returns its rows.

A claim the simulator does not reproduce is reported as FAIL, with its
figures; no criterion is tuned to pass.  Every replicate ``k`` (0, 1, ...) of
every condition uses seed ``seed_base + k`` (the same seeds across the
conditions of one experiment: common random numbers; the tests still treat
the conditions as independent samples).  Replicates run in a process pool of
two workers by default (``--workers N``; ``--backend ray [--address ADDR]``
sends them to Ray, see :mod:`conjugation_env.parallel`); results do not depend
on the number of workers or the backend.

Statistics: one-sided tests at alpha = 0.05 (scipy.stats): Welch's t-test
for "A > B" between conditions (Mann-Whitney U reported beside it), a
one-sample t-test for "mean > 0", label permutations for the clustering.

Experiments, parameters and criteria
------------------------------------
1. Conjugation dynamics (scene ``plain``, shipped with the paper's P. putida
   parameters: width 5, length 15, growth_speed 30, p_d 0.001, p_t1 0.02,
   p_t2 0.05, c_time 450; 20 donors beside 20 recipients; 300 min).

   * 1a first transconjugant (paper: 160 min): the first iteration with a
     conjugation event, in minutes.  PASS if the median over replicates lies in
     [80, 320] min (a factor 2 either side of 160; a replicate without any
     transconjugant counts as later than the run).
   * 1b transconjugants cluster: at the end of the run, on the graph of
     cell-cell contacts (``world.contacts()``, wall contacts dropped), the
     number of transconjugant-transconjugant contacts against the number
     expected when the role labels are permuted among the living cells (999
     permutations, seeded by the replicate's seed).  Enrichment ratio =
     observed / mean permuted.  PASS if the pooled ratio (sums over
     replicates) > 1 with pooled permutation p < 0.05.
   * 1c (stricter, supplementary) the same with the labels permuted among the
     recipient lineage (recipients + transconjugants) only, so that the
     donor/recipient segregation of the two starting patches cannot create
     the enrichment by itself.

2. Channel biomechanics (``channel:test1/test2/test3``, the paper's width 5,
   length 24, growth_speed 30; 600 min; samples every 10 min).

   * 2a density (monitored central third, area fraction) rises: the mean
     over the last 20 % of the run exceeds the mean over the first 10 % in
     every replicate of every placement, and pooled one-sided Welch p < 0.05.
   * 2b velocity grows toward the open ends: the least-squares slope of the
     axial speed against the distance from the channel centre (1/min; > 0 =
     faster toward the ends, i.e. the paper's negative gradient "w.r.t. the
     centre" convention reversed) averaged over the samples once the channel is
     full (the first sample whose density reaches 80 % of the run's maximum).
     PASS if the mean over replicates is > 0 for each placement and a pooled
     one-sample t-test (per-replicate means) gives p < 0.05.
     DEVIATION: the speed is measured from the displacement of tracked cells
     (same ids) over 2 min after each sample, because the body velocities are
     identically zero in this model: cells move only by pymunk's positional
     (bias) correction of overlaps created by growth, which Chipmunk does not
     keep in the body velocity (the metrics' ``velocity_gradient`` column is
     measured the same way, from displacements between samples).
   * 2c ordering (mean |cos| of the angle to the channel axis) rises over
     time: the mean over the last 20 % of the run exceeds the mean over an
     early window, in every placement (mean over replicates), pooled Welch
     p < 0.05.  DEVIATION: the shipped scene places every cell along the axis
     (orientation 0), so the order is 1 at t = 0 by construction; the early
     window is therefore the 60 min after the population first reaches four
     times its initial count (two doublings: the imposed initial alignment is
     gone), not t = 0.  The comparison with t = 0 is printed in the notes.

3. Oscillator (``cross``: 5 oscillator donors in the left arm, 5 recipients in
   the right, conjugation parameters as in 1, network_steps 18, Gt 450;
   1000 min; program state sampled every minute).

   * 3a donors synchronous before conjugation: the spread (max - min) of x
     over the donors is < 1e-9 at every sample before the first
     transconjugant, in every replicate.
   * 3b after conjugation starts, transconjugants are out of phase while
     donors stay synchronous: in every replicate that reached >= 2
     transconjugants (at least one must), the time-mean standard deviation
     of x across transconjugants is >= 10 % of the donors' oscillation
     amplitude (max - min of the donors' x over the run), and the donors'
     spread stays < 1e-9 for the whole run.
   * 3c conjugation starts near 550 min: median first-transconjugant time in
     [275, 1100] min (factor 2; no transconjugant counts as later than the run).
   * 3d the max-x profile (Fig. 3C): "after conjugation there is always a
     cell with the maximum level": the share of samples at which the largest
     x over all cells is below 10 % of the donors' amplitude (a trough of the
     synchronous population) is lower after the first transconjugant than
     before it, in every replicate with a transconjugant (at least one).

4. Mixing (``mixing:1x3``, ``mixing:1x2``, Fig. 5C: closed chamber, D/R =
   50 %, transconjugants never donate; Y = T/(R+T) at 560 min; "mixed" =
   the shipped ``_mixed`` variants' shuffle, :meth:`Simulator.mix`, at 420
   min, scheduled with ``schedule_mix``; 15 replicates per condition in the
   full run, 4 with ``--quick``).

   * 4a/4b mixed > untouched for 1x3 and for 1x2; 4c/4d 1x2 > 1x3 (untouched,
     and mixed).  PASS: higher mean and one-sided Welch p < 0.05.
   * MODEL SUBTLETY, reported, not hidden: iterations per minute = Gt/real_Gt
     = length*growth_speed/real_Gt, so 1x3 cells (length 30) run 9 iterations
     (conjugation trials, physics steps) per minute and 1x2 cells (length 20)
     only 6: per minute, a 1x3 donor makes 1.5 times as many trials.  The main
     rows use the scenes as shipped.  Supplementary rows S4e/S4f repeat the
     1x2 comparison with growth_speed 45 (Gt = 900 iterations, 9 per minute,
     same doubling time of 100 min) so that both sizes get the same
     iterations per minute.

5. Geometry (``pipe``, ``pipe_columns``, ``pipe_zigzag``: three strains, 600
   min; ``traps:weak`` (flow 10) and ``traps:strong`` (flow 150): two traps,
   three strains each, 600 min; samples every 5 min).

   * 5a/5b inter-strain contact higher with columns / zig-zags than in the
     plain pipe: the time mean of ``interstrain_contacts`` (share of cell-cell
     contacts that join two strains, :func:`mixing_indices`); Welch p < 0.05.
   * 5c "in both experiments (unlike the plain pipe) the three strains are in
     contact at some point": the share of replicates in which the two outer
     strains (A and C, which start 300 units apart with B between them) ever
     touch is higher with columns and with zig-zags than in the plain pipe.
   * 5d strong trap flow mixes the strains more than weak flow: the time mean
     of the within-trap inter-strain contact share (contacts between two cells
     whose centres lie in the same trap; cells that left a trap for the main
     channel meet the other trap's strains there, which says nothing about
     mixing in a trap; the whole-population index is reported beside it);
     Welch p < 0.05.
   * 5e weak flow can lose a strain: in at least one replicate, a strain with
     cells in a trap at the start has none in that trap (x within the trap's
     walls, y above the channel) at the end.  Strain counts per trap are
     listed in ``summary.md``.
   * 5f strong flow avoids the loss ("we can avoid missing one strain"):
     fewer (replicate, trap) cases with a missing strain than with weak flow.

Run sizes: :data:`FULL` and :data:`QUICK` (see :class:`ValidationConfig`);
tests pass a tiny configuration through the private ``_config`` argument.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from .sim import DONOR, TRANSCONJUGANT, Simulator, load_scene
from .sim.io import atomic_path, atomic_write_text
from .sim.metrics import mixing_indices, sample_metrics
from .sim.metrics import velocity_gradient as velocity_gradient_from_displacement

__all__ = ["run_validation", "ValidationConfig", "FULL", "QUICK", "ROW_KEYS",
           "first_transconjugant_time", "contact_enrichment", "pooled_enrichment",
           "velocity_gradient_from_displacement", "interstrain_share", "welch_greater",
           "mean_greater_than_zero", "median_censored"]

#: Keys of every result row (the columns of ``summary.csv``).
ROW_KEYS = ("id", "experiment", "claim", "measured", "criterion", "result", "p_value",
            "replicates", "figure")
ALPHA = 0.05
EXPERIMENTS = ("conjugation", "channel", "oscillator", "mixing", "geometry")
CHANNEL_PLACEMENTS = ("test1", "test2", "test3")
PIPES = ("pipe", "pipe_columns", "pipe_zigzag")
TRAP_FLOWS = ("weak", "strong")
#: The two traps of ``traps.toml``: (x0, y0, x1, y1), from the wall centrelines
#: x = 115/245 and 355/485 and the channel's upper wall y = 65..70.
TRAP_REGIONS = ((115.0, 65.0, 245.0, 200.0), (355.0, 65.0, 485.0, 200.0))
#: Supplementary mixing condition: 1x2 cells with 9 iterations per minute.
SUPPLEMENTARY_GROWTH_SPEED = 45
#: Approximate seconds per run on a 2-core machine at the paper's durations
#: (used only for the printed runtime estimate).
_REF_COST = {"plain": (0.7, 300), "channel": (1.8, 600), "cross": (5.0, 1000),
             "mixing:1x3": (2.2, 560), "mixing:1x2": (1.3, 560), "mixing:1x2:gs": (1.8, 560),
             "pipe": (1.1, 600), "traps:weak": (1.8, 600), "traps:strong": (2.5, 600)}


@dataclass(frozen=True)
class ValidationConfig:
    """Sizes and durations of one validation run (minutes are simulated minutes)."""

    name: str
    plain_replicates: int
    channel_replicates: int
    cross_replicates: int
    mixing_replicates: int
    pipe_replicates: int
    trap_replicates: int
    workers: int = 2
    experiments: tuple[str, ...] = EXPERIMENTS
    plain_minutes: float = 300.0
    n_permutations: int = 999
    channel_minutes: float = 600.0
    channel_sample: float = 10.0
    velocity_window: float = 2.0
    cross_minutes: float = 1000.0
    mixing_minutes: float = 560.0
    mixing_mix_at: float = 420.0
    mixing_supplementary: bool = True
    pipe_minutes: float = 600.0
    trap_minutes: float = 600.0
    geometry_sample: float = 5.0


#: The full run: 15 mixing replicates per condition as in the paper.
FULL = ValidationConfig(name="full", plain_replicates=40, channel_replicates=8,
                        cross_replicates=8, mixing_replicates=15, pipe_replicates=12,
                        trap_replicates=12)
#: ``--quick``: a few replicates each (a smoke run; small samples lose power).
QUICK = ValidationConfig(name="quick", plain_replicates=8, channel_replicates=2,
                         cross_replicates=2, mixing_replicates=4, pipe_replicates=3,
                         trap_replicates=3)


# ==========================================================================
# Criteria helpers (pure functions, unit-tested)
# ==========================================================================
def first_transconjugant_time(minutes: Sequence[float], transconjugants: Sequence[float]
                              ) -> float:
    """First time at which the series of transconjugants (or of cumulative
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


def _pair_rows(ra: np.ndarray, rb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
    ra, rb = _pair_rows(ra, rb)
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
    ra, rb = _pair_rows(ra, rb)
    strain = np.asarray(strain)
    if region is not None:
        region = np.asarray(region)
        keep = (region[ra] >= 0) & (region[ra] == region[rb])
        ra, rb = ra[keep], rb[keep]
    if len(ra) == 0:
        return math.nan
    return float(np.count_nonzero(strain[ra] != strain[rb]) / len(ra))


def welch_greater(a: Sequence[float], b: Sequence[float]) -> float:
    """One-sided Welch t-test p for mean(a) > mean(b); NaN with < 2 values in
    a group; with no variance at all, 0 or 1 by the sign of the difference."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if len(a) < 2 or len(b) < 2:
        return math.nan
    if np.var(a) == 0 and np.var(b) == 0:
        return 0.0 if a.mean() > b.mean() else 1.0
    return float(stats.ttest_ind(a, b, equal_var=False, alternative="greater").pvalue)


def mann_whitney_greater(a: Sequence[float], b: Sequence[float]) -> float:
    """One-sided Mann-Whitney U p for a > b (NaN with an empty group)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if len(a) == 0 or len(b) == 0:
        return math.nan
    return float(stats.mannwhitneyu(a, b, alternative="greater").pvalue)


def mean_greater_than_zero(a: Sequence[float]) -> float:
    """One-sided one-sample t-test p for mean(a) > 0 (NaN with < 2 values)."""
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    if len(a) < 2:
        return math.nan
    if np.var(a) == 0:
        return 0.0 if a.mean() > 0 else 1.0
    return float(stats.ttest_1samp(a, 0.0, alternative="greater").pvalue)


def _verdict(ok: bool) -> str:
    return "PASS" if bool(ok) else "FAIL"


def _sig(p: float) -> bool:
    return bool(np.isfinite(p) and p < ALPHA)


def _fmt_p(p: float) -> str:
    if not np.isfinite(p):
        return "n/a"
    return f"{p:.2g}" if p >= 1e-4 else f"{p:.1e}"


def _ms(a: Sequence[float], digits: int = 3) -> str:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    if len(a) == 0:
        return "n/a"
    sd = a.std(ddof=1) if len(a) > 1 else 0.0
    return f"{a.mean():.{digits}f} ± {sd:.{digits}f}"


def _row(rid: str, experiment: str, claim: str, measured: str, criterion: str, ok: bool,
         p_value: float = math.nan, replicates: str = "", figure: str = "") -> dict[str, Any]:
    return {"id": rid, "experiment": experiment, "claim": claim, "measured": measured,
            "criterion": criterion, "result": _verdict(ok),
            "p_value": "" if not np.isfinite(p_value) else float(p_value),
            "replicates": replicates, "figure": figure}


# ==========================================================================
# Simulation workers (top level: picklable for the process pool)
# ==========================================================================
def _sample_iterations(sim: Simulator, minutes: float, interval: float) -> list[int]:
    n = int(math.floor(minutes / interval + 1e-9))
    return sorted({sim.params.minutes_to_iterations(k * interval) for k in range(n + 1)})


def _run_plain(seed: int, minutes: float, n_permutations: int) -> dict[str, Any]:
    sim = Simulator(load_scene("plain"), seed=seed)
    n = sim.params.minutes_to_iterations(minutes)
    conj = np.zeros(n, dtype=np.int64)
    every = set(_sample_iterations(sim, minutes, 5.0))
    t_series, tc_series = [], []
    for i in range(n):
        sim.step()
        conj[i] = sim.conjugations
        if sim.iteration in every:
            t_series.append(sim.minutes)
            tc_series.append(int(np.count_nonzero(sim.cells.role == TRANSCONJUGANT)))
    ipm = sim.params.iterations_per_minute
    first = first_transconjugant_time(np.arange(1, n + 1) / ipm, conj)
    role = sim.cells.role.copy()
    ra, rb, _ = sim.world.contacts()
    rng = np.random.default_rng([seed, 8])
    t_lab = role == TRANSCONJUGANT
    all_cells = contact_enrichment(t_lab, ra, rb, rng, n_permutations)
    lineage = contact_enrichment(t_lab, ra, rb, rng, n_permutations,
                                 pool=role != DONOR)
    return {"seed": seed, "first_t": first, "counts": sim.counts(),
            "t_minutes": t_series, "transconjugants": tc_series,
            "enrich_all": all_cells, "enrich_lineage": lineage}


def _run_channel(placement: str, seed: int, minutes: float, interval: float,
                 window: float) -> dict[str, Any]:
    sim = Simulator(load_scene(f"channel:{placement}"), seed=seed)
    scene, p = sim.scene, sim.params
    n = p.minutes_to_iterations(minutes)
    w = max(1, p.minutes_to_iterations(window))
    w_minutes = w / p.iterations_per_minute
    centre = (scene.width / 2, scene.height / 2)
    samples = _sample_iterations(sim, minutes, interval)
    keys = ("minutes", "total", "density", "order_cos", "order_nematic", "velocity_gradient")
    out: dict[str, list[float]] = {k: [] for k in keys}
    out["vg_disp"] = []
    pending: dict[int, tuple[int, np.ndarray, np.ndarray]] = {}
    sample_set = set(samples)

    def visit() -> None:
        it = sim.iteration
        if it in sample_set:
            m = sample_metrics(sim)
            for k in keys:
                out[k].append(float(m[k]))
            out["vg_disp"].append(math.nan)
            pending[it + w] = (len(out["vg_disp"]) - 1, sim.cells.id.copy(),
                               sim.world.positions().copy())
        if it in pending:
            k, ids0, xy0 = pending.pop(it)
            _, i0, i1 = np.intersect1d(ids0, sim.cells.id, return_indices=True)
            out["vg_disp"][k] = velocity_gradient_from_displacement(
                xy0[i0], sim.world.positions()[i1], w_minutes, centre, scene.axis)

    visit()
    for _ in range(n + w):
        sim.step()
        visit()
    return {"seed": seed, "placement": placement, **{k: np.asarray(v) for k, v in out.items()}}


def _run_cross(seed: int, minutes: float) -> dict[str, Any]:
    sim = Simulator(load_scene("cross"), seed=seed)
    n = sim.params.minutes_to_iterations(minutes)
    every = set(_sample_iterations(sim, minutes, 1.0))
    conj = np.zeros(n, dtype=np.int64)
    cols: dict[str, list[float]] = {k: [] for k in (
        "minutes", "max_x", "donor_x", "donor_spread", "donor_std", "t_std", "n_t", "n_d")}

    def sample() -> None:
        x = sim.cells.program[:, 0]
        role = sim.cells.role
        d, t = x[role == DONOR], x[role == TRANSCONJUGANT]
        cols["minutes"].append(sim.minutes)
        cols["max_x"].append(float(x.max()) if len(x) else math.nan)
        cols["donor_x"].append(float(d[0]) if len(d) else math.nan)
        cols["donor_spread"].append(float(np.ptp(d)) if len(d) else math.nan)
        cols["donor_std"].append(float(d.std()) if len(d) else math.nan)
        cols["t_std"].append(float(t.std()) if len(t) >= 2 else math.nan)
        cols["n_t"].append(len(t))
        cols["n_d"].append(len(d))

    sample()
    for i in range(n):
        sim.step()
        conj[i] = sim.conjugations
        if sim.iteration in every:
            sample()
    first = first_transconjugant_time(np.arange(1, n + 1) / sim.params.iterations_per_minute,
                                      conj)
    return {"seed": seed, "first_t": first, **{k: np.asarray(v) for k, v in cols.items()}}


def _run_mixing(size: str, mixed: bool, seed: int, minutes: float, mix_at: float,
                growth_speed: int | None = None) -> dict[str, Any]:
    scene = load_scene(f"mixing:{size}")
    params = scene.build_parameters(None if growth_speed is None
                                    else {"growth_speed": growth_speed})
    sim = Simulator(scene, params=params, seed=seed)
    if mixed:
        sim.schedule_mix(mix_at)
    n = params.minutes_to_iterations(minutes)
    at = params.minutes_to_iterations(mix_at)
    y_before = math.nan
    for _ in range(n):
        if sim.iteration == at:
            y_before = sim.Y
        sim.step()
    return {"seed": seed, "size": size, "mixed": mixed, "growth_speed": params.growth_speed,
            "iterations_per_minute": params.iterations_per_minute, "Y": sim.Y,
            "Y_before_mix": y_before, "counts": sim.counts(), "last_mix": sim.last_mix}


def _trap_labels(xy: np.ndarray) -> np.ndarray:
    lab = np.full(len(xy), -1, dtype=np.int64)
    for k, (x0, y0, x1, y1) in enumerate(TRAP_REGIONS):
        inside = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
        lab[inside] = k
    return lab


def _trap_strain_counts(sim: Simulator) -> list[list[int]]:
    lab = _trap_labels(sim.world.positions())
    ns = len(sim.scene.strains)
    return [np.bincount(sim.cells.strain[lab == k], minlength=ns).astype(int).tolist()
            for k in range(len(TRAP_REGIONS))]


def _run_geometry(scene_name: str, seed: int, minutes: float, interval: float
                  ) -> dict[str, Any]:
    sim = Simulator(load_scene(scene_name), seed=seed)
    traps = scene_name.startswith("traps")
    n = sim.params.minutes_to_iterations(minutes)
    every = set(_sample_iterations(sim, minutes, interval))
    ns = len(sim.scene.strains)
    ever = np.zeros((ns, ns), dtype=bool)
    t_series, inter, in_trap = [], [], []
    start = _trap_strain_counts(sim) if traps else None
    for _ in range(n):
        sim.step()
        if sim.iteration not in every:
            continue
        ra, rb, _ = sim.world.contacts()
        t_series.append(sim.minutes)
        inter.append(mixing_indices(sim, ra, rb)["interstrain_contacts"])
        a, b = _pair_rows(ra, rb)
        s = sim.cells.strain
        ever[s[a], s[b]] = True
        ever[s[b], s[a]] = True
        if traps:
            in_trap.append(interstrain_share(s, ra, rb, _trap_labels(sim.world.positions())))
    out = {"seed": seed, "scene": scene_name, "strains": list(sim.scene.strains),
           "minutes": np.asarray(t_series), "interstrain": np.asarray(inter),
           "ever": ever, "counts": sim.counts()}
    if traps:
        out.update(in_trap=np.asarray(in_trap), trap_start=start,
                   trap_end=_trap_strain_counts(sim))
    return out


# ==========================================================================
# Task list and the pool
# ==========================================================================
def _tasks(cfg: ValidationConfig, seed_base: int) -> list[tuple[tuple, Callable, dict, float]]:
    """(key, function, kwargs, estimated seconds) of every simulation."""
    tasks: list[tuple[tuple, Callable, dict, float]] = []

    def cost(ref: str, minutes: float) -> float:
        sec, ref_min = _REF_COST[ref]
        return sec * minutes / ref_min

    seeds = lambda n: [seed_base + k for k in range(n)]  # noqa: E731
    if "conjugation" in cfg.experiments:
        for s in seeds(cfg.plain_replicates):
            tasks.append((("plain", s), _run_plain,
                          dict(seed=s, minutes=cfg.plain_minutes,
                               n_permutations=cfg.n_permutations),
                          cost("plain", cfg.plain_minutes)))
    if "channel" in cfg.experiments:
        for pl in CHANNEL_PLACEMENTS:
            for s in seeds(cfg.channel_replicates):
                tasks.append((("channel", pl, s), _run_channel,
                              dict(placement=pl, seed=s, minutes=cfg.channel_minutes,
                                   interval=cfg.channel_sample, window=cfg.velocity_window),
                              cost("channel", cfg.channel_minutes)))
    if "oscillator" in cfg.experiments:
        for s in seeds(cfg.cross_replicates):
            tasks.append((("cross", s), _run_cross, dict(seed=s, minutes=cfg.cross_minutes),
                          cost("cross", cfg.cross_minutes)))
    if "mixing" in cfg.experiments:
        conds = [("1x3", None), ("1x2", None)]
        if cfg.mixing_supplementary:
            conds.append(("1x2", SUPPLEMENTARY_GROWTH_SPEED))
        for size, gs in conds:
            ref = f"mixing:{size}" + (":gs" if gs else "")
            for mixed in (False, True):
                for s in seeds(cfg.mixing_replicates):
                    tasks.append((("mixing", size, gs, mixed, s), _run_mixing,
                                  dict(size=size, mixed=mixed, seed=s,
                                       minutes=cfg.mixing_minutes, mix_at=cfg.mixing_mix_at,
                                       growth_speed=gs),
                                  cost(ref, cfg.mixing_minutes)))
    if "geometry" in cfg.experiments:
        for name in PIPES:
            for s in seeds(cfg.pipe_replicates):
                tasks.append((("geometry", name, s), _run_geometry,
                              dict(scene_name=name, seed=s, minutes=cfg.pipe_minutes,
                                   interval=cfg.geometry_sample),
                              cost("pipe", cfg.pipe_minutes)))
        for flow in TRAP_FLOWS:
            for s in seeds(cfg.trap_replicates):
                tasks.append((("geometry", f"traps:{flow}", s), _run_geometry,
                              dict(scene_name=f"traps:{flow}", seed=s,
                                   minutes=cfg.trap_minutes, interval=cfg.geometry_sample),
                              cost(f"traps:{flow}", cfg.trap_minutes)))
    return tasks


def _call(fn: Callable, kwargs: dict) -> Any:
    return fn(**kwargs)


def _run_tasks(tasks: list, workers: int | None, echo: Callable[[str], Any],
               backend: str = "process",
               address: str | None = None) -> dict[tuple, Any]:
    """Run every task (longest first) through :func:`conjugation_env.parallel.run_tasks`
    (``workers`` at a time, on ``backend``); raise ``RuntimeError`` naming the first
    simulation that failed (after the others have finished)."""
    from .parallel import run_tasks

    order = sorted(tasks, key=lambda t: -t[3])
    results: dict[tuple, Any] = {}
    errors: list[str] = []
    total, done, step = len(order), 0, max(1, len(order) // 10)
    t0 = time.perf_counter()
    for oc in run_tasks(_call, [{"fn": fn, "kwargs": kw} for _, fn, kw, _ in order],
                        backend=backend, workers=workers, address=address):
        key = order[oc.index][0]
        if oc.ok:
            results[key] = oc.value
        else:
            errors.append(f"simulation {key} failed: {oc.error}\n{oc.traceback}")
        done += 1
        if done % step == 0 or done == total:
            echo(f"  {done}/{total} simulations ({time.perf_counter() - t0:.0f} s)")
    if errors:
        raise RuntimeError(f"{len(errors)} of {total} validation simulations failed; "
                           f"the first: {errors[0]}")
    return results


# ==========================================================================
# Figures
# ==========================================================================
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> str:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    _plt().close(fig)
    return path.name


def _band(ax, t: np.ndarray, ys: list[np.ndarray], label: str, color=None) -> None:
    m = min(len(y) for y in ys)
    arr = np.array([y[:m] for y in ys], dtype=float)
    mean = np.nanmean(arr, axis=0)
    line, = ax.plot(t[:m], mean, label=label, color=color)
    if len(ys) > 1:
        sd = np.nanstd(arr, axis=0, ddof=1)
        ax.fill_between(t[:m], mean - sd, mean + sd, alpha=0.2, color=line.get_color())


# ==========================================================================
# Evaluation, experiment by experiment
# ==========================================================================
def _select(res: dict, *prefix: Any) -> list[Any]:
    """Results whose key starts with ``prefix``, in seed order (the key's last item)."""
    keys = [k for k in res if k[:len(prefix)] == prefix]
    return [res[k] for k in sorted(keys, key=lambda k: k[-1])]


def _eval_conjugation(cfg: ValidationConfig, res: dict, out: Path, notes: list[str]
                      ) -> list[dict[str, Any]]:
    reps = _select(res, "plain")
    n = len(reps)
    firsts = np.array([r["first_t"] for r in reps])
    med = median_censored(firsts)
    seen = firsts[np.isfinite(firsts)]
    fig_name = "conjugation_dynamics.png"
    # criteria
    ok_first = bool(np.isfinite(med) and 80 <= med <= 320)
    pooled = pooled_enrichment([r["enrich_all"] for r in reps])
    pooled_l = pooled_enrichment([r["enrich_lineage"] for r in reps])
    n_sig = sum(_sig(r["enrich_all"]["p"]) for r in reps if np.isfinite(r["enrich_all"]["ratio"]))
    n_sig_l = sum(_sig(r["enrich_lineage"]["p"]) for r in reps
                  if np.isfinite(r["enrich_lineage"]["ratio"]))
    n_valid = sum(np.isfinite(r["enrich_all"]["ratio"]) for r in reps)
    # figure
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    ax = axes[0]
    if len(seen):
        ax.hist(seen, bins=min(20, max(5, len(seen) // 2)), color="tab:green", alpha=0.8,
                label=f"{len(seen)} of {n} replicates")
    ax.axvspan(80, 320, color="grey", alpha=0.15, label="criterion [80, 320] min")
    ax.axvline(160, color="k", ls="--", label="paper: 160 min")
    if np.isfinite(med):
        ax.axvline(med, color="tab:red", label=f"median {med:.0f} min")
    ax.set(xlabel="time of the first transconjugant (min)", ylabel="replicates",
           title="plain: first transconjugant")
    ax.legend(fontsize=8)
    ax = axes[1]
    for r in reps:
        ax.plot(r["t_minutes"], r["transconjugants"], color="tab:green", alpha=0.3, lw=0.8)
    ax.set(xlabel="minutes", ylabel="transconjugants (living)", title="transconjugants")
    ax = axes[2]
    x = np.arange(n)
    for key, lab, off, col in (("enrich_all", "null: all living cells", -0.15, "tab:blue"),
                               ("enrich_lineage", "null: recipient lineage", 0.15,
                                "tab:orange")):
        ratios = np.array([r[key]["ratio"] for r in reps])
        ax.plot(x + off, ratios, "o", color=col, ms=4, label=lab)
    ax.axhline(1, color="k", lw=0.8)
    ax.set(xlabel="replicate", ylabel="T-T contacts: observed / permuted",
           title=f"clustering at {cfg.plain_minutes:g} min (pooled {pooled['ratio']:.2f})")
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, out / fig_name)
    listed = ", ".join("none" if not np.isfinite(t) else f"{t:.0f}" for t in firsts)
    notes.append(f"**1. Conjugation dynamics.** First-transconjugant times (min), seeds "
                 f"in order: {listed}. Final counts (mean over replicates): donors "
                 f"{np.mean([r['counts']['donor'] for r in reps]):.0f}, recipients "
                 f"{np.mean([r['counts']['recipient'] for r in reps]):.0f}, transconjugants "
                 f"{np.mean([r['counts']['transconjugant'] for r in reps]):.0f}.")
    rep = f"{n}"
    return [
        _row("1a", "conjugation dynamics (plain)", "the first transconjugant appears at about "
             "160 min", f"median {med:.0f} min (quartiles {np.nanpercentile(seen, 25):.0f}-"
             f"{np.nanpercentile(seen, 75):.0f}; {n - len(seen)} of {n} without one)"
             if len(seen) else f"no transconjugant in {n} replicates",
             "median first-transconjugant time in [80, 320] min (factor 2 of 160)",
             ok_first, replicates=rep, figure=fig_name),
        _row("1b", "conjugation dynamics (plain)", "new transconjugants appear next to "
             "transconjugants (clustering)", f"pooled enrichment {pooled['ratio']:.2f} "
             f"(observed {pooled['observed']:.0f} vs {pooled['expected']:.1f} T-T contacts); "
             f"{n_sig}/{n_valid} replicates p < 0.05",
             "pooled T-T contact enrichment > 1 with permutation p < 0.05 (labels permuted "
             "among living cells)", bool(pooled["ratio"] > 1 and _sig(pooled["p"])),
             pooled["p"], rep, fig_name),
        _row("1c", "conjugation dynamics (plain), supplementary", "clustering beyond the "
             "donor/recipient patch segregation", f"pooled enrichment {pooled_l['ratio']:.2f}; "
             f"{n_sig_l}/{n_valid} replicates p < 0.05",
             "as 1b, labels permuted among recipients + transconjugants only",
             bool(pooled_l["ratio"] > 1 and _sig(pooled_l["p"])), pooled_l["p"], rep,
             fig_name),
    ]


def _window_mean(t: np.ndarray, y: np.ndarray, lo: float, hi: float) -> float:
    sel = (t >= lo - 1e-9) & (t <= hi + 1e-9) & np.isfinite(y)
    return float(np.mean(y[sel])) if sel.any() else math.nan


def _eval_channel(cfg: ValidationConfig, res: dict, out: Path, notes: list[str]
                  ) -> list[dict[str, Any]]:
    T = cfg.channel_minutes
    per: dict[str, dict[str, list[float]]] = {}
    runs = {pl: _select(res, "channel", pl) for pl in CHANNEL_PLACEMENTS}
    for pl, reps in runs.items():
        d = per.setdefault(pl, {k: [] for k in ("dens_early", "dens_late", "vg",
                                                "ord_early", "ord_late", "ord0", "t_full",
                                                "t_4x")})
        for r in reps:
            t = r["minutes"]
            d["dens_early"].append(_window_mean(t, r["density"], 0, 0.1 * T))
            d["dens_late"].append(_window_mean(t, r["density"], 0.8 * T, T))
            full = np.flatnonzero(r["density"] >= 0.8 * np.nanmax(r["density"]))
            t_full = float(t[full[0]]) if len(full) else math.nan
            d["t_full"].append(t_full)
            after = t >= t_full if np.isfinite(t_full) else np.zeros(len(t), dtype=bool)
            d["vg"].append(float(np.nanmean(r["vg_disp"][after])) if np.isfinite(
                r["vg_disp"][after]).any() else math.nan)
            grown = np.flatnonzero(r["total"] >= 4 * r["total"][0])
            t4 = float(t[grown[0]]) if len(grown) else math.nan
            d["t_4x"].append(t4)
            d["ord_early"].append(_window_mean(t, r["order_cos"], t4, t4 + 60)
                                  if np.isfinite(t4) else math.nan)
            d["ord_late"].append(_window_mean(t, r["order_cos"], 0.8 * T, T))
            d["ord0"].append(float(r["order_cos"][0]))
    pool = lambda key: [v for pl in per for v in per[pl][key]]  # noqa: E731
    n = sum(len(v) for v in runs.values())
    rep = f"{cfg.channel_replicates} x 3 placements"
    fig_name = "channel.png"
    # figure
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for pl, reps in runs.items():
        if not reps:
            continue
        t = reps[0]["minutes"]
        _band(axes[0], t, [r["density"] for r in reps], pl)
        _band(axes[1], t, [r["vg_disp"] for r in reps], pl)
        _band(axes[2], t, [r["order_cos"] for r in reps], pl)
    axes[0].set(xlabel="minutes", ylabel="density (area fraction, central third)",
                title="density")
    axes[1].axhline(0, color="k", lw=0.6)
    axes[1].set(xlabel="minutes", ylabel="d|v_axis|/d(distance from centre) (1/min)",
                title="velocity gradient (from displacements)")
    axes[2].set(xlabel="minutes", ylabel="mean |cos| to the axis", title="ordering")
    for ax in axes:
        ax.legend(fontsize=8)
    fig.suptitle(f"channel (mean ± sd over {cfg.channel_replicates} replicates)")
    fig.tight_layout()
    _save(fig, out / fig_name)
    # rows
    dens_all = all(b > a for pl in per for a, b in zip(per[pl]["dens_early"],
                                                       per[pl]["dens_late"], strict=True))
    p_d = welch_greater(pool("dens_late"), pool("dens_early"))
    vg_means = {pl: np.nanmean(per[pl]["vg"]) if per[pl]["vg"] else math.nan for pl in per}
    p_v = mean_greater_than_zero(pool("vg"))
    ord_e = {pl: np.nanmean(per[pl]["ord_early"]) for pl in per}
    ord_l = {pl: np.nanmean(per[pl]["ord_late"]) for pl in per}
    p_o = welch_greater(pool("ord_late"), pool("ord_early"))
    notes.append("**2. Channel.** Per placement (mean over replicates): " + "; ".join(
        f"{pl}: density {np.nanmean(per[pl]['dens_early']):.2f} -> "
        f"{np.nanmean(per[pl]['dens_late']):.2f}, full at "
        f"{np.nanmean(per[pl]['t_full']):.0f} min, velocity gradient {vg_means[pl]:.2e}/min"
        f", order at t=0 "
        f"{np.nanmean(per[pl]['ord0']):.3f}, early window from "
        f"{np.nanmean(per[pl]['t_4x']):.0f} min {ord_e[pl]:.3f}, late {ord_l[pl]:.3f}"
        for pl in per) + ". Against t = 0 instead of the early window, the late ordering is "
        + ("lower" if all(ord_l[pl] < np.nanmean(per[pl]["ord0"]) for pl in per) else
           "not uniformly lower") + " than the imposed initial alignment.")
    exp = "channel biomechanics (channel:test1-3)"
    return [
        _row("2a", exp, "density rises as the channel fills", "; ".join(
            f"{pl} {np.nanmean(per[pl]['dens_early']):.2f} -> "
            f"{np.nanmean(per[pl]['dens_late']):.2f}" for pl in per),
            "late (last 20 %) > early (first 10 %) mean density in every replicate, pooled "
            "Welch p < 0.05", dens_all and _sig(p_d), p_d, rep, fig_name),
        _row("2b", exp, "velocity grows toward the open ends (relative to the centre)",
             "; ".join(f"{pl} {vg_means[pl]:.2e}/min" for pl in per),
             "mean slope of axial speed vs distance from the centre (from 2-min "
             "displacements) after the channel is full (density >= 80 % of its max) > 0 "
             "for each placement, pooled one-sample t p < 0.05",
             all(np.isfinite(v) and v > 0 for v in vg_means.values()) and _sig(p_v) and n > 0,
             p_v, rep, fig_name),
        _row("2c", exp, "cells align with the channel axis over time", "; ".join(
            f"{pl} {ord_e[pl]:.3f} -> {ord_l[pl]:.3f}" for pl in per),
            "mean |cos| over the last 20 % > over the 60 min after the population reached "
            "4x its initial count, for each placement, pooled Welch p < 0.05",
            all(ord_l[pl] > ord_e[pl] for pl in per) and _sig(p_o) and n > 0, p_o, rep,
            fig_name),
    ]


def _eval_oscillator(cfg: ValidationConfig, res: dict, out: Path, notes: list[str]
                     ) -> list[dict[str, Any]]:
    reps = _select(res, "cross")
    n = len(reps)
    rep = f"{n}"
    firsts = np.array([r["first_t"] for r in reps])
    med = median_censored(firsts)
    pre_spread, all_spread, amp, t_std, share_b, share_a = [], [], [], [], [], []
    for r in reps:
        t, ft = r["minutes"], r["first_t"]
        before = t < ft if np.isfinite(ft) else np.ones(len(t), dtype=bool)
        ds = r["donor_spread"]
        pre_spread.append(float(np.nanmax(ds[before])) if np.isfinite(ds[before]).any()
                          else math.nan)
        all_spread.append(float(np.nanmax(ds)) if np.isfinite(ds).any() else math.nan)
        a = float(np.nanmax(r["donor_x"]) - np.nanmin(r["donor_x"]))
        amp.append(a)
        two = r["n_t"] >= 2
        t_std.append(float(np.nanmean(r["t_std"][two])) if two.any() else math.nan)
        low = r["max_x"] < 0.1 * a
        share_b.append(float(np.mean(low[before])) if before.any() else math.nan)
        share_a.append(float(np.mean(low[~before])) if (~before).any() else math.nan)
    pre_spread, all_spread = np.array(pre_spread), np.array(all_spread)
    amp, t_std = np.array(amp), np.array(t_std)
    share_b, share_a = np.array(share_b), np.array(share_a)
    ok_a = n > 0 and bool(np.all(np.isfinite(pre_spread)) and np.all(pre_spread < 1e-9))
    with_two = np.isfinite(t_std)
    ok_b = bool(with_two.any() and np.all(t_std[with_two] >= 0.1 * amp[with_two])
                and np.all(np.isfinite(all_spread)) and np.all(all_spread < 1e-9))
    ok_c = bool(np.isfinite(med) and 275 <= med <= 1100)
    with_t = np.isfinite(firsts)
    ok_d = bool(with_t.any() and np.all(share_a[with_t] < share_b[with_t]))
    fig_name = "oscillator.png"
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    if reps:
        r = reps[0]
        ax = axes[0]
        ax.plot(r["minutes"], r["max_x"], color="tab:green", lw=0.8, label="max x over cells")
        ax.plot(r["minutes"], r["donor_x"], color="tab:red", lw=0.6, alpha=0.6,
                label="donors' x (all identical)")
        if np.isfinite(r["first_t"]):
            top = np.nanmax(r["max_x"])
            ax.annotate(f"first transconjugant {r['first_t']:.0f} min",
                        xy=(r["first_t"], top), xytext=(r["first_t"], 1.25 * top),
                        arrowprops=dict(arrowstyle="->", color="k"), ha="center")
            ax.set_ylim(0, 1.4 * top)
        ax.axvline(550, color="grey", ls="--", lw=0.8, label="paper: ~550 min")
        ax.set(ylabel="x", title=f"cross, seed {r['seed']}: max-x profile (Fig. 3C)")
        ax.legend(fontsize=8, loc="upper left")
        ax = axes[1]
        for k, r in enumerate(reps):
            ax.plot(r["minutes"], r["t_std"], color="tab:green", lw=0.8, alpha=0.7,
                    label="std of x across transconjugants" if k == 0 else None)
            ax.plot(r["minutes"], r["donor_std"], color="tab:red", lw=1.0,
                    label="std of x across donors" if k == 0 else None)
        ax2 = ax.twinx()
        for r in reps:
            ax2.plot(r["minutes"], r["n_t"], color="grey", lw=0.6, alpha=0.5)
        ax2.set_ylabel("transconjugants (grey)")
        ax.set(xlabel="minutes", ylabel="spread of x", title=f"x spread, {n} replicates")
        ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    _save(fig, out / fig_name)
    notes.append("**3. Oscillator.** First transconjugant (min) per seed: " + ", ".join(
        "none" if not np.isfinite(t) else f"{t:.0f}" for t in firsts) + "; donors' x "
        f"amplitude {_ms(amp, 1)}; time-mean std across transconjugants {_ms(t_std, 1)}; "
        f"share of samples with max x < 10 % of the amplitude before / after the first "
        f"transconjugant: {_ms(share_b, 2)} / {_ms(share_a, 2)}.")
    exp = "oscillator (cross)"
    fmt_max = lambda a: f"{np.nanmax(a):.1e}" if np.isfinite(a).any() else "n/a"  # noqa: E731
    return [
        _row("3a", exp, "donors run the oscillator in perfect synchrony before conjugation",
             f"largest donor spread of x before the first transconjugant: {fmt_max(pre_spread)}",
             "max - min of x over donors < 1e-9 at every sample before the first "
             "transconjugant, every replicate", ok_a, replicates=rep, figure=fig_name),
        _row("3b", exp, "after conjugation, transconjugants are asynchronous while donors "
             "stay synchronous", f"std across transconjugants {_ms(t_std, 1)} vs 10 % of "
             f"amplitude {np.nanmean(0.1 * amp):.1f}; donor spread over the run "
             f"{fmt_max(all_spread)}; {int(with_two.sum())}/{n} replicates with >= 2 T",
             "every replicate with >= 2 transconjugants (>= 1 such): time-mean std of x "
             "across them >= 10 % of the donors' amplitude, and donor spread < 1e-9 all run",
             ok_b, replicates=rep, figure=fig_name),
        _row("3c", exp, "conjugation starts near t = 550 min",
             f"median first transconjugant {med:.0f} min ({int((~with_t).sum())}/{n} "
             "without one)", "median in [275, 1100] min (factor 2 of 550)", ok_c,
             replicates=rep, figure=fig_name),
        _row("3d", exp, "max-x profile: after conjugation there is always a cell at a high x",
             f"share of samples with max x < 10 % of amplitude: before {_ms(share_b, 2)}, "
             f"after {_ms(share_a, 2)}", "share after the first transconjugant < share "
             "before, in every replicate with one (>= 1)", ok_d, replicates=rep,
             figure=fig_name),
    ]


def _eval_mixing(cfg: ValidationConfig, res: dict, out: Path, notes: list[str]
                 ) -> list[dict[str, Any]]:
    def ys(size: str, gs: int | None, mixed: bool) -> np.ndarray:
        return np.array([v["Y"] for v in _select(res, "mixing", size, gs, mixed)])

    groups = [("1x3", None), ("1x2", None)]
    if cfg.mixing_supplementary:
        groups.append(("1x2", SUPPLEMENTARY_GROWTH_SPEED))
    data = {(s, g, m): ys(s, g, m) for s, g in groups for m in (False, True)}
    n = cfg.mixing_replicates
    rep = f"{n} per condition"
    fig_name = "mixing.png"
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    labels = []
    rng = np.random.default_rng(0)
    for gi, (s, g) in enumerate(groups):
        labels.append(s if g is None else f"{s}\ngrowth_speed {g}\n(supplementary)")
        for mi, (m, col) in enumerate(((False, "tab:blue"), (True, "tab:red"))):
            y = data[(s, g, m)]
            x = gi + (mi - 0.5) * 0.38
            if len(y):
                sd = y.std(ddof=1) if len(y) > 1 else 0.0
                ax.bar(x, y.mean(), 0.36, yerr=sd, capsize=4, color=col, alpha=0.75,
                       hatch="//" if g else None,
                       label=("untouched" if not m else f"mixed at {cfg.mixing_mix_at:g} min")
                       if gi == 0 else None)
                ax.plot(x + rng.uniform(-0.08, 0.08, len(y)), y, "k.", ms=3)
    ax.set_xticks(range(len(groups)), labels)
    ax.set(ylabel=f"Y = T/(R+T) at {cfg.mixing_minutes:g} min",
           title=f"manual mixing (Fig. 5C): mean ± sd, {n} replicates each")
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, out / fig_name)

    def compare(rid: str, exp: str, claim: str, a: np.ndarray, b: np.ndarray, la: str, lb: str
                ) -> dict[str, Any]:
        p = welch_greater(a, b)
        u = mann_whitney_greater(a, b)
        ok = bool(len(a) and len(b) and a.mean() > b.mean() and _sig(p))
        return _row(rid, exp, claim, f"{la} {_ms(a)} vs {lb} {_ms(b)} (Mann-Whitney p "
                    f"{_fmt_p(u)})", f"mean({la}) > mean({lb}), one-sided Welch p < 0.05", ok,
                    p, rep, fig_name)

    exp = "mixing (mixing:1x3, mixing:1x2)"
    rows = [
        compare("4a", exp, "mixing at 420 min raises Y (1x3)", data[("1x3", None, True)],
                data[("1x3", None, False)], "mixed", "untouched"),
        compare("4b", exp, "mixing at 420 min raises Y (1x2)", data[("1x2", None, True)],
                data[("1x2", None, False)], "mixed", "untouched"),
        compare("4c", exp, "smaller cells (1x2) give higher Y than 1x3 (untouched)",
                data[("1x2", None, False)], data[("1x3", None, False)], "1x2", "1x3"),
        compare("4d", exp, "smaller cells (1x2) give higher Y than 1x3 (mixed)",
                data[("1x2", None, True)], data[("1x3", None, True)], "1x2", "1x3"),
    ]
    if cfg.mixing_supplementary:
        g = SUPPLEMENTARY_GROWTH_SPEED
        sup = f"mixing, supplementary: 1x2 with growth_speed {g} (9 iterations/min like 1x3)"
        rows += [
            compare("S4e", sup, "smaller cells give higher Y (untouched), equal iterations "
                    "per minute", data[("1x2", g, False)], data[("1x3", None, False)],
                    "1x2", "1x3"),
            compare("S4f", sup, "smaller cells give higher Y (mixed), equal iterations per "
                    "minute", data[("1x2", g, True)], data[("1x3", None, True)], "1x2", "1x3"),
        ]
    ipm = {(k[1], k[2]): v["iterations_per_minute"] for k, v in res.items() if k[0] == "mixing"}
    before = {(s, g): [v["Y_before_mix"] for v in _select(res, "mixing", s, g, True)]
              for s, g in groups}
    notes.append("**4. Mixing.** Iterations per minute: " + ", ".join(
        f"{s}{'' if g is None else f' (growth_speed {g})'} {ipm.get((s, g), math.nan):g}"
        for s, g in groups) + ". Y (mean ± sd): " + "; ".join(
        f"{s}{'' if g is None else f'/gs{g}'} {'mixed' if m else 'untouched'} {_ms(v)}"
        for (s, g, m), v in data.items()) + f". Y just before the mix at "
        f"{cfg.mixing_mix_at:g} min in the mixed runs: " + "; ".join(
            f"{s}{'' if g is None else f'/gs{g}'} {_ms(v)}" for (s, g), v in before.items())
        + ".")
    return rows


def _eval_geometry(cfg: ValidationConfig, res: dict, out: Path, notes: list[str]
                   ) -> list[dict[str, Any]]:
    runs = {name: _select(res, "geometry", name)
            for name in (*PIPES, *(f"traps:{f}" for f in TRAP_FLOWS))}
    mean_ic = {name: np.array([np.nanmean(r["interstrain"]) for r in reps])
               for name, reps in runs.items()}
    trap_ic = {f: np.array([np.nanmean(r["in_trap"]) if np.isfinite(r["in_trap"]).any()
                            else math.nan for r in runs[f"traps:{f}"]]) for f in TRAP_FLOWS}

    def ac_share(name: str) -> float:
        reps = runs[name]
        if not reps:
            return math.nan
        strains = reps[0]["strains"]
        a, c = strains.index("A"), strains.index("C")
        return float(np.mean([r["ever"][a, c] for r in reps]))

    ac = {name: ac_share(name) for name in PIPES}
    losses: dict[str, list[str]] = {}
    loss_count: dict[str, int] = {}
    count_lines = []
    for f in TRAP_FLOWS:
        lost, cnt = [], 0
        for r in runs[f"traps:{f}"]:
            for k, (s0, s1) in enumerate(zip(r["trap_start"], r["trap_end"], strict=True)):
                present = [j for j, c in enumerate(s0) if c > 0]
                gone = [r["strains"][j] for j in present if s1[j] == 0]
                if gone:
                    cnt += 1
                    lost.append(f"seed {r['seed']} trap {k + 1}: {', '.join(gone)}")
                count_lines.append(f"| {f} | {r['seed']} | {k + 1} | " + ", ".join(
                    f"{r['strains'][j]} {s0[j]}->{s1[j]}" for j in present) + " |")
        losses[f], loss_count[f] = lost, cnt
    fig_name = "geometry.png"
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    rng = np.random.default_rng(0)

    def bars(ax, names, values, title, ylabel):
        for i, v in enumerate(values):
            v = v[np.isfinite(v)]
            if len(v):
                ax.bar(i, v.mean(), 0.6, yerr=v.std(ddof=1) if len(v) > 1 else 0, capsize=4,
                       alpha=0.75)
                ax.plot(i + rng.uniform(-0.1, 0.1, len(v)), v, "k.", ms=3)
        ax.set_xticks(range(len(names)), names)
        ax.set(title=title, ylabel=ylabel)

    bars(axes[0, 0], PIPES, [mean_ic[p] for p in PIPES],
         "pipes: time-mean inter-strain contact share", "share of contacts between strains")
    for name in PIPES:
        if runs[name]:
            _band(axes[0, 1], runs[name][0]["minutes"], [r["interstrain"] for r in runs[name]],
                  name)
    for f in TRAP_FLOWS:
        if runs[f"traps:{f}"]:
            _band(axes[0, 1], runs[f"traps:{f}"][0]["minutes"],
                  [r["in_trap"] for r in runs[f"traps:{f}"]], f"traps:{f} (within trap)")
    axes[0, 1].set(xlabel="minutes", ylabel="inter-strain contact share",
                   title="inter-strain contacts over time (mean ± sd)")
    axes[0, 1].legend(fontsize=8)
    bars(axes[1, 0], [f"traps:{f}\nwithin traps" for f in TRAP_FLOWS]
         + [f"traps:{f}\nall cells" for f in TRAP_FLOWS],
         [trap_ic[f] for f in TRAP_FLOWS] + [mean_ic[f"traps:{f}"] for f in TRAP_FLOWS],
         "traps: time-mean inter-strain contact share", "share of contacts between strains")
    ax = axes[1, 1]
    for i, f in enumerate(TRAP_FLOWS):
        mins = [min(s1[j] for j, c in enumerate(s0) if c > 0)
                for r in runs[f"traps:{f}"]
                for s0, s1 in zip(r["trap_start"], r["trap_end"], strict=True)]
        ax.plot(i + rng.uniform(-0.15, 0.15, len(mins)), mins, "o", ms=4)
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xticks(range(len(TRAP_FLOWS)), [f"traps:{f}" for f in TRAP_FLOWS])
    ax.set(title=f"smallest strain count in a trap at {cfg.trap_minutes:g} min "
                 "(0 = a strain lost)", ylabel="cells")
    fig.tight_layout()
    _save(fig, out / fig_name)
    rep_p = f"{cfg.pipe_replicates} per scene"
    rep_t = f"{cfg.trap_replicates} per flow"
    p_col = welch_greater(mean_ic["pipe_columns"], mean_ic["pipe"])
    p_zz = welch_greater(mean_ic["pipe_zigzag"], mean_ic["pipe"])
    p_tr = welch_greater(trap_ic["strong"], trap_ic["weak"])
    notes.append("**5. Geometry.** Time-mean inter-strain contact share: " + "; ".join(
        f"{nm} {_ms(v)}" for nm, v in mean_ic.items()) + "; within traps: " + "; ".join(
        f"{f} {_ms(v)}" for f, v in trap_ic.items()) + ". Replicates where strains A and C "
        "ever touched: " + ", ".join(f"{nm} {v:.0%}" for nm, v in ac.items()) + ". Lost "
        "strains: " + "; ".join(f"{f}: {', '.join(v) if v else 'none'}"
                                for f, v in losses.items()) + ".")
    if count_lines:
        notes.append("Strain counts per trap (start -> end):\n\n| flow | seed | trap | "
                     "strains |\n|---|---|---|---|\n" + "\n".join(count_lines))

    def comp(a, b):
        return bool(len(a) and len(b) and np.nanmean(a) > np.nanmean(b))

    exp_p = "geometry (pipe, pipe_columns, pipe_zigzag)"
    exp_t = "geometry (traps:weak, traps:strong)"
    return [
        _row("5a", exp_p, "columns raise inter-strain contact", f"columns "
             f"{_ms(mean_ic['pipe_columns'])} vs pipe {_ms(mean_ic['pipe'])}",
             "time-mean interstrain_contacts: columns > pipe, one-sided Welch p < 0.05",
             comp(mean_ic["pipe_columns"], mean_ic["pipe"]) and _sig(p_col), p_col, rep_p,
             fig_name),
        _row("5b", exp_p, "zig-zag walls raise inter-strain contact", f"zig-zag "
             f"{_ms(mean_ic['pipe_zigzag'])} vs pipe {_ms(mean_ic['pipe'])}",
             "time-mean interstrain_contacts: zig-zag > pipe, one-sided Welch p < 0.05",
             comp(mean_ic["pipe_zigzag"], mean_ic["pipe"]) and _sig(p_zz), p_zz, rep_p,
             fig_name),
        _row("5c", exp_p, "with columns and zig-zags (unlike the plain pipe) all three "
             "strains are in contact at some point", ", ".join(
                 f"{nm} {v:.0%}" for nm, v in ac.items()) + " of replicates with an A-C "
             "contact", "share of replicates with any A-C contact: columns > pipe and "
             "zig-zag > pipe", bool(ac["pipe_columns"] > ac["pipe"]
                                    and ac["pipe_zigzag"] > ac["pipe"]),
             replicates=rep_p, figure=fig_name),
        _row("5d", exp_t, "strong flow (turbulence) mixes the strains in the traps more than "
             "weak flow", f"within-trap share strong {_ms(trap_ic['strong'])} vs weak "
             f"{_ms(trap_ic['weak'])} (all cells: strong {_ms(mean_ic['traps:strong'])} vs "
             f"weak {_ms(mean_ic['traps:weak'])})", "time-mean within-trap inter-strain "
             "contact share: strong > weak, one-sided Welch p < 0.05",
             comp(trap_ic["strong"], trap_ic["weak"]) and _sig(p_tr), p_tr, rep_t, fig_name),
        _row("5e", exp_t, "with weak flow a strain can go missing from a trap",
             f"weak: {loss_count['weak']} of {2 * len(runs['traps:weak'])} (replicate, trap) "
             f"with a lost strain", "in >= 1 replicate a strain present in a trap at the "
             "start is absent from it at the end (weak flow)", loss_count["weak"] >= 1,
             replicates=rep_t, figure=fig_name),
        _row("5f", exp_t, "strong flow avoids losing a strain",
             f"strong: {loss_count['strong']} vs weak: {loss_count['weak']} (replicate, trap) "
             "with a lost strain", "fewer (replicate, trap) losses with strong than with "
             "weak flow", loss_count["strong"] < loss_count["weak"], replicates=rep_t,
             figure=fig_name),
    ]


_EVALUATORS = {"conjugation": _eval_conjugation, "channel": _eval_channel,
               "oscillator": _eval_oscillator, "mixing": _eval_mixing,
               "geometry": _eval_geometry}


# ==========================================================================
# Output
# ==========================================================================
def _notes_for(cfg: ValidationConfig, seed_base: int) -> list[str]:
    return [
        f"Run `{cfg.name}`: seeds {seed_base} + k for replicate k (the same seeds in every "
        "condition of an experiment); one-sided tests at alpha = 0.05; every scene and its "
        "parameters as shipped unless stated.",
        f"1. `plain`, {cfg.plain_minutes:g} min, {cfg.plain_replicates} replicates; the "
        "paper's P. putida parameters (width 5, length 15, growth_speed 30, p_d 0.001, "
        "p_t1 0.02, p_t2 0.05, c_time 450), the rest DiSCUS defaults; 4.5 iterations/min. "
        "The paper gives one time (160 min) without spread: the window [80, 320] min is "
        f"our choice. Clustering at {cfg.plain_minutes:g} min, {cfg.n_permutations} "
        "permutations per replicate.",
        f"2. `channel:test1-3`, {cfg.channel_minutes:g} min, {cfg.channel_replicates} "
        f"replicates each, samples every {cfg.channel_sample:g} min. Deviation: speeds from "
        f"{cfg.velocity_window:g}-min displacements of tracked cells, because body "
        "velocities are identically 0 in this model (pymunk moves the cells only by its "
        "positional correction). "
        "Deviation: the scene starts with every cell along the axis, so the ordering's early "
        "window starts once the population has grown 4x, not at t = 0. Sign: our gradient is "
        "> 0 when cells move faster toward the ends (the paper plots it relative to the "
        "centre, negative).",
        f"3. `cross`, {cfg.cross_minutes:g} min, {cfg.cross_replicates} replicates, program "
        "sampled every minute; network_steps 18, Gt 450 as in the paper.",
        f"4. `mixing:1x3` / `mixing:1x2`, {cfg.mixing_minutes:g} min, mixed at "
        f"{cfg.mixing_mix_at:g} min (Simulator.mix, as the shipped _mixed variants), "
        f"{cfg.mixing_replicates} replicates per condition. Model subtlety: iterations per "
        "minute = length*growth_speed/real_Gt, 9 for 1x3 and 6 for 1x2, so a 1x3 donor makes "
        "1.5x more conjugation trials (and physics steps) per minute; rows S4e/S4f repeat the "
        f"size comparison with 1x2 at growth_speed {SUPPLEMENTARY_GROWTH_SPEED} (9 "
        "iterations/min, same 100-min doubling).",
        f"5. pipes {cfg.pipe_minutes:g} min and traps {cfg.trap_minutes:g} min, "
        f"{cfg.pipe_replicates} / {cfg.trap_replicates} replicates, samples every "
        f"{cfg.geometry_sample:g} min; trap regions x 115-245 and 355-485, y >= 65 (from "
        "traps.toml). The traps' mixing index counts contacts within one trap (cells that "
        "leave a trap meet the other trap's strains in the main channel); the "
        "whole-population index is reported beside it.",
    ]


def _write_outputs(rows: list[dict[str, Any]], out: Path, cfg: ValidationConfig,
                   seed_base: int, notes: list[str], elapsed: float) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(ROW_KEYS), lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow(r)
    atomic_write_text(out / "summary.csv", buf.getvalue())
    esc = lambda s: str(s).replace("|", "\\|").replace("\n", " ")  # noqa: E731
    lines = [f"# Validation against the paper ({cfg.name} run)", "",
             f"{sum(r['result'] == 'PASS' for r in rows)} PASS, "
             f"{sum(r['result'] == 'FAIL' for r in rows)} FAIL; wall time {elapsed:.0f} s. "
             "A FAIL is a claim this simulator does not reproduce under the stated criterion.",
             "", "| id | experiment | paper's claim | measured | criterion | result |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append("| " + " | ".join(esc(r[k]) for k in (
            "id", "experiment", "claim", "measured", "criterion")) + f" | **{r['result']}** |")
    figures = sorted({r["figure"] for r in rows if r["figure"]})
    lines += ["", "Figures: " + ", ".join(f"[{f}]({f})" for f in figures), "",
              "## Parameter choices and deviations from the paper", ""]
    lines += [f"- {n}" for n in _notes_for(cfg, seed_base)]
    lines += ["", "## Measurements", ""]
    for n in notes:
        lines += [n, ""]
    atomic_write_text(out / "summary.md", "\n".join(lines) + "\n")


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items() if k != "null"}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return None if not np.isfinite(v) else float(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    return v


def _echo_table(rows: list[dict[str, Any]], echo: Callable[[str], Any]) -> None:
    echo(f"{'id':4s} {'result':6s} experiment / measured / criterion")
    for r in rows:
        echo(f"{r['id']:4s} {r['result']:6s} {r['experiment']}: {r['claim']}")
        echo(f"{'':11s}measured:  {r['measured']}")
        echo(f"{'':11s}criterion: {r['criterion']}")


def estimate_seconds(cfg: ValidationConfig, seed_base: int = 0) -> float:
    """Rough wall-clock estimate (s) of a run with ``cfg`` on an idle 2-core machine."""
    tasks = _tasks(cfg, seed_base)
    return sum(t[3] for t in tasks) / max(1, min(cfg.workers, len(tasks) or 1)) + 5.0


def run_validation(quick: bool, out: Path, seed_base: int = 1000,
                   echo: Callable[[str], Any] = print, *,
                   workers: int | None = None, backend: str = "process",
                   address: str | None = None,
                   _config: ValidationConfig | None = None) -> list[dict[str, Any]]:
    """Run the validation experiments; write figures, ``summary.csv``,
    ``summary.md`` and ``results.json`` under ``out``; print the table with
    ``echo``; return the result rows (dicts with :data:`ROW_KEYS`).

    ``quick``: :data:`QUICK` sizes instead of :data:`FULL`.  ``workers``,
    ``backend``, ``address``: where the simulations run (see
    :func:`conjugation_env.parallel.run_tasks`; default: the configuration's
    two local processes; the results do not depend on it).  ``_config``
    (private, for tests): a :class:`ValidationConfig` used instead of both.
    """
    cfg = _config if _config is not None else (QUICK if quick else FULL)
    cfg = replace(cfg, workers=(max(1, min(2, cfg.workers)) if workers is None
                                else int(workers)))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    tasks = _tasks(cfg, seed_base)
    est = estimate_seconds(cfg, seed_base)
    echo(f"validation ({cfg.name}): {len(tasks)} simulations on {cfg.workers} "
         f"{backend} worker(s), "
         f"estimated {est / 60:.1f} min on an idle 2-core machine; output in {out}")
    # on a Ray cluster without --workers: as many at once as the cluster has CPUs
    pool = None if (backend == "ray" and address and workers is None) else cfg.workers
    results = _run_tasks(tasks, pool, echo, backend=backend, address=address)
    rows: list[dict[str, Any]] = []
    notes: list[str] = []
    with warnings.catch_warnings():  # empty slices in degenerate (tiny) runs give NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        for name in EXPERIMENTS:
            if name in cfg.experiments:
                rows += _EVALUATORS[name](cfg, results, out, notes)
    elapsed = time.perf_counter() - t0
    _write_outputs(rows, out, cfg, seed_base, notes, elapsed)
    raw = {"config": asdict(cfg), "seed_base": seed_base, "elapsed_s": elapsed,
           "rows": rows, "results": [{"key": list(k), **v} for k, v in sorted(
               results.items(), key=lambda kv: str(kv[0]))]}
    atomic_write_text(out / "results.json", json.dumps(_jsonable(raw), indent=1) + "\n")
    _echo_table(rows, echo)
    echo(f"{sum(r['result'] == 'PASS' for r in rows)} PASS, "
         f"{sum(r['result'] == 'FAIL' for r in rows)} FAIL in {elapsed:.0f} s "
         f"(estimate was {est:.0f} s); summary in {out / 'summary.md'}")
    return rows
