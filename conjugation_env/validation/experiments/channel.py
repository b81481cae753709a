"""2. Channel biomechanics (``channel:test1/test2/test3``, the paper's width 5,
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
  (same ids) over 2 min after each sample (the first iteration at or after
  2 min: 15 iterations, 2.08 min, at 7.2 iterations per minute)
  (:func:`conjugation_env.sim.metrics.velocity_gradient_since`), because the
  body velocities are identically zero in this model: cells move only by
  pymunk's positional (bias) correction of overlaps created by growth, which
  Chipmunk does not keep in the body velocity (the metrics'
  ``velocity_gradient`` column is measured the same way, from displacements
  between samples).
* 2c ordering (mean |cos| of the angle to the channel axis) rises over
  time: the mean over the last 20 % of the run exceeds the mean over an
  early window, in every placement (mean over replicates), pooled Welch
  p < 0.05.  DEVIATION: the shipped scene places every cell along the axis
  (orientation 0), so the order is 1 at t = 0 by construction; the early
  window is therefore the 60 min after the population first reaches four
  times its initial count (two doublings: the imposed initial alignment is
  gone), not t = 0.  The comparison with t = 0 is printed in the notes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...checks import integer, number
from ...runs import Observer, RunSpec, run, sample_iteration
from ...sim.metrics import Positions, sample_metrics, tracked_positions, velocity_gradient_since
from ...sim.simulator import Simulator
from ..registry import Evaluation, Experiment, Task, register, run_seconds, seeds, select
from ..report import band, pyplot, row, save_figure
from ..stats import mean_greater_than_zero, significant, welch_greater

__all__ = ["Sizes", "FULL", "QUICK", "PLACEMENTS", "simulate", "tasks", "evaluate",
           "describe"]

PLACEMENTS = ("test1", "test2", "test3")
FIGURE = "channel.png"
#: Seconds for a run of so many simulated minutes on an idle 2-core machine.
REFERENCE_COST = (1.8, 600.0)
#: Metrics kept at every sample.
SAMPLED = ("minutes", "total", "density", "order_cos", "order_nematic", "velocity_gradient")
#: Per-replicate measures of :func:`_replicate_measures`.
MEASURES = ("dens_early", "dens_late", "vg", "ord_early", "ord_late", "ord0", "t_full", "t_4x")
EXPERIMENT_TEXT = "channel biomechanics (channel:test1-3)"


@dataclass(frozen=True)
class Sizes:
    """``replicates``: runs per placement; ``minutes``: simulated minutes per run;
    ``sample``: minutes between samples; ``window``: minutes over which a
    sample's displacement speeds are measured (the run goes on that long past
    ``minutes``)."""

    replicates: int = 8
    minutes: float = 600.0
    sample: float = 10.0
    window: float = 2.0

    def __post_init__(self) -> None:
        integer("channel replicates", self.replicates, lo=1)
        for name in ("minutes", "sample", "window"):
            number(f"channel {name}", getattr(self, name), lo=0, lo_open=True,
                   unit="minutes")


FULL = Sizes()
QUICK = Sizes(replicates=2)


def simulate(placement: str, seed: int, minutes: float, interval: float,
             window: float) -> dict[str, Any]:
    """One replicate: the :data:`SAMPLED` metrics every ``interval`` minutes and
    ``vg_disp``, each sample's velocity gradient from the displacements over the
    next ``window`` minutes (1/min; the window ends
    :func:`~conjugation_env.runs.sample_iteration` of ``window`` iterations later,
    at least one)."""
    spec = RunSpec(f"channel:{placement}", seed=seed, minutes=minutes)
    sim = spec.simulator()
    p = sim.params
    w = max(1, sample_iteration(p, window))  # iterations from a sample to its window's end
    w_minutes = w / p.iterations_per_minute
    out: dict[str, list[float]] = {k: [] for k in (*SAMPLED, "vg_disp")}
    pending: dict[int, tuple[int, Positions]] = {}  # window end -> (sample, centres)
    end = spec.end_iteration(sim)
    last = min(end, sample_iteration(p, minutes))  # the run goes on for the last window

    def sample(s: Simulator) -> None:
        if s.iteration > last:
            return
        m = sample_metrics(s)
        for k in SAMPLED:
            out[k].append(float(m[k]))
        out["vg_disp"].append(math.nan)
        pending[s.iteration + w] = (len(out["vg_disp"]) - 1, tracked_positions(s))

    def window_end(s: Simulator) -> None:
        if s.iteration in pending:
            k, previous = pending.pop(s.iteration)
            out["vg_disp"][k] = velocity_gradient_since(previous, s, w_minutes)

    run(sim, [Observer(sample, minutes=interval), Observer(window_end, iterations=1)],
        until=end + w)
    return {"seed": seed, "placement": placement, **{k: np.asarray(v) for k, v in out.items()}}


def tasks(sizes: Sizes, seed_base: int) -> list[Task]:
    """One task per placement and replicate, keyed ``(placement, seed)``."""
    return [Task((pl, s), simulate, dict(placement=pl, seed=s, minutes=sizes.minutes,
                                         interval=sizes.sample, window=sizes.window),
                 run_seconds(REFERENCE_COST, sizes.minutes))
            for pl in PLACEMENTS for s in seeds(seed_base, sizes.replicates)]


# --------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------
def _window_mean(t: np.ndarray, y: np.ndarray, lo: float, hi: float) -> float:
    """Mean of the finite ``y`` with ``lo <= t <= hi`` (NaN if none)."""
    sel = (t >= lo - 1e-9) & (t <= hi + 1e-9) & np.isfinite(y)
    return float(np.mean(y[sel])) if sel.any() else math.nan


def _replicate_measures(r: dict[str, Any], minutes: float) -> dict[str, float]:
    """Early and late density and ordering, the mean velocity gradient once full,
    the time the channel is full and the time the population reached 4x."""
    t, T = r["minutes"], minutes
    full = np.flatnonzero(r["density"] >= 0.8 * np.nanmax(r["density"]))
    t_full = float(t[full[0]]) if len(full) else math.nan
    after = t >= t_full if np.isfinite(t_full) else np.zeros(len(t), dtype=bool)
    vg = r["vg_disp"][after]
    grown = np.flatnonzero(r["total"] >= 4 * r["total"][0])
    t4 = float(t[grown[0]]) if len(grown) else math.nan
    return {"dens_early": _window_mean(t, r["density"], 0, 0.1 * T),
            "dens_late": _window_mean(t, r["density"], 0.8 * T, T),
            "vg": float(np.nanmean(vg)) if np.isfinite(vg).any() else math.nan,
            "ord_early": (_window_mean(t, r["order_cos"], t4, t4 + 60) if np.isfinite(t4)
                          else math.nan),
            "ord_late": _window_mean(t, r["order_cos"], 0.8 * T, T),
            "ord0": float(r["order_cos"][0]), "t_full": t_full, "t_4x": t4}


def _per_placement(runs: dict[str, list[dict[str, Any]]], minutes: float
                   ) -> dict[str, dict[str, list[float]]]:
    """``{placement: {measure: [value per replicate]}}``."""
    per: dict[str, dict[str, list[float]]] = {}
    for pl, reps in runs.items():
        d = per.setdefault(pl, {k: [] for k in MEASURES})
        for r in reps:
            for k, v in _replicate_measures(r, minutes).items():
                d[k].append(v)
    return per


def _draw(runs: dict[str, list[dict[str, Any]]], sizes: Sizes, path: Path) -> None:
    """Density, velocity gradient and ordering over time, per placement."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for pl, reps in runs.items():
        if not reps:
            continue
        t = reps[0]["minutes"]
        band(axes[0], t, [r["density"] for r in reps], pl)
        band(axes[1], t, [r["vg_disp"] for r in reps], pl)
        band(axes[2], t, [r["order_cos"] for r in reps], pl)
    axes[0].set(xlabel="minutes", ylabel="density (area fraction, central third)",
                title="density")
    axes[1].axhline(0, color="k", lw=0.6)
    axes[1].set(xlabel="minutes", ylabel="d|v_axis|/d(distance from centre) (1/min)",
                title="velocity gradient (from displacements)")
    axes[2].set(xlabel="minutes", ylabel="mean |cos| to the axis", title="ordering")
    for ax in axes:
        ax.legend(fontsize=8)
    fig.suptitle(f"channel (mean ± sd over {sizes.replicates} replicates)")
    fig.tight_layout()
    save_figure(fig, path)


def _note(per: dict[str, dict[str, list[float]]], vg_means: dict[str, float],
          ord_e: dict[str, float], ord_l: dict[str, float]) -> str:
    return "**2. Channel.** Per placement (mean over replicates): " + "; ".join(
        f"{pl}: density {np.nanmean(per[pl]['dens_early']):.2f} -> "
        f"{np.nanmean(per[pl]['dens_late']):.2f}, full at "
        f"{np.nanmean(per[pl]['t_full']):.0f} min, velocity gradient {vg_means[pl]:.2e}/min"
        f", order at t=0 "
        f"{np.nanmean(per[pl]['ord0']):.3f}, early window from "
        f"{np.nanmean(per[pl]['t_4x']):.0f} min {ord_e[pl]:.3f}, late {ord_l[pl]:.3f}"
        for pl in per) + ". Against t = 0 instead of the early window, the late ordering is " + (
        "lower" if all(ord_l[pl] < np.nanmean(per[pl]["ord0"]) for pl in per) else
        "not uniformly lower") + " than the imposed initial alignment."


def evaluate(sizes: Sizes, results: Mapping[tuple[Any, ...], Any], out: Path) -> Evaluation:
    """Rows 2a-2c, the figure and the per-placement measures."""
    runs = {pl: select(results, pl) for pl in PLACEMENTS}
    per = _per_placement(runs, sizes.minutes)

    def pool(key: str) -> list[float]:
        return [v for pl in per for v in per[pl][key]]

    n = sum(len(v) for v in runs.values())
    rep = f"{sizes.replicates} x 3 placements"
    _draw(runs, sizes, out / FIGURE)
    dens_all = all(b > a for pl in per for a, b in zip(per[pl]["dens_early"],
                                                       per[pl]["dens_late"], strict=True))
    p_d = welch_greater(pool("dens_late"), pool("dens_early"))
    vg_means = {pl: np.nanmean(per[pl]["vg"]) if per[pl]["vg"] else math.nan for pl in per}
    p_v = mean_greater_than_zero(pool("vg"))
    ord_e = {pl: np.nanmean(per[pl]["ord_early"]) for pl in per}
    ord_l = {pl: np.nanmean(per[pl]["ord_late"]) for pl in per}
    p_o = welch_greater(pool("ord_late"), pool("ord_early"))
    rows = [
        row("2a", EXPERIMENT_TEXT, "density rises as the channel fills", "; ".join(
            f"{pl} {np.nanmean(per[pl]['dens_early']):.2f} -> "
            f"{np.nanmean(per[pl]['dens_late']):.2f}" for pl in per),
            "late (last 20 %) > early (first 10 %) mean density in every replicate, pooled "
            "Welch p < 0.05", dens_all and significant(p_d), p_d, rep, FIGURE),
        row("2b", EXPERIMENT_TEXT, "velocity grows toward the open ends (relative to the "
            "centre)", "; ".join(f"{pl} {vg_means[pl]:.2e}/min" for pl in per),
            "mean slope of axial speed vs distance from the centre (from 2-min "
            "displacements) after the channel is full (density >= 80 % of its max) > 0 "
            "for each placement, pooled one-sample t p < 0.05",
            all(np.isfinite(v) and v > 0 for v in vg_means.values()) and significant(p_v)
            and n > 0, p_v, rep, FIGURE),
        row("2c", EXPERIMENT_TEXT, "cells align with the channel axis over time", "; ".join(
            f"{pl} {ord_e[pl]:.3f} -> {ord_l[pl]:.3f}" for pl in per),
            "mean |cos| over the last 20 % > over the 60 min after the population reached "
            "4x its initial count, for each placement, pooled Welch p < 0.05",
            all(ord_l[pl] > ord_e[pl] for pl in per) and significant(p_o) and n > 0, p_o, rep,
            FIGURE),
    ]
    return Evaluation(rows, [_note(per, vg_means, ord_e, ord_l)])


def describe(sizes: Sizes) -> str:
    """The parameter choices of a run with ``sizes``."""
    return (f"2. `channel:test1-3`, {sizes.minutes:g} min, {sizes.replicates} "
            f"replicates each, samples every {sizes.sample:g} min. Deviation: speeds from "
            f"{sizes.window:g}-min displacements of tracked cells, because body "
            "velocities are identically 0 in this model (pymunk moves the cells only by its "
            "positional correction). "
            "Deviation: the scene starts with every cell along the axis, so the ordering's "
            "early window starts once the population has grown 4x, not at t = 0. Sign: our "
            "gradient is > 0 when cells move faster toward the ends (the paper plots it "
            "relative to the centre, negative).")


EXPERIMENT = register(Experiment(
    name="channel", number=2, ids=("2a", "2b", "2c"), full=FULL, quick=QUICK,
    tasks=tasks, evaluate=evaluate, describe=describe, claims=__doc__ or ""))
