"""2. Channel biomechanics (``channel:test1/test2/test3``: a channel 600 x 75 open
at both ends, one strain, no plasmid).

Claims (paper, Results: Biomechanical properties, Fig. 2D-I):

* "Density graphs (Figures 2D and 2E) show the increasing curve as the
  channel becomes more populated (results vary depending on which area is
  considered for monitoring)."
* "Velocity gradients (Figures 2F and 2G) depict the differential velocity
  across the longitudinal axis of the channel with respect to the centre (we
  see negative values when the cells in the centre move faster than the
  rest)."
* "As time increases, we see that the cells tend to align themselves."

Set-up: the paper's parameters ("width=5, length=24, growth_speed=30"; Gt =
720 iterations = 100 min, 7.2 iterations per minute) and placements ("test1,
with more cells observed in the centre than at the edges; test2 with all
cells initially in the centre; test3 with all cells homogeneously spread
along the channel"), 12 cells each at random angles as in every reference
script (counts, regions and the channel's size are the scene's, ours: see
``scenes/channel.toml``); density monitored in the central third (area
fraction); 600 min, a sample every 10 min.  The paper's text gives no
magnitude for any of the three, and the reference code's pipe is another
set-up (65 high, length 15), so its figures are context only.

Criteria (decided before the runs; the plateau window is the last quarter of
the run, 450-600 min in the full run):

* 2a the density rises, and saturates once the channel is full (ours: a
  channel that fills stops filling).  PASS if, for each placement: the mean
  density over the plateau exceeds that over the first 10 % of the run in
  every replicate (pooled one-sided Welch p < 0.05); the channel is full
  before the plateau starts (the first sample at >= 80 % of the plateau's
  density, in every replicate); and over the plateau the replicates' mean
  density drifts by less than 5 % of its level (least-squares slope x the
  plateau's length).  A frozen colony fails the first, one that keeps
  compressing the second and third.
* 2b the velocity differential along the axis is the colony's growth (ours:
  mass balance).  In a full channel that washes out at both ends, cells move
  out from the centre with axial speed v_x = a + b (x - 300); where the
  density is steady, the outflow of a stretch of channel equals the growth
  inside it, so b = mu, the growth rate of the cells' area there (1/min): a
  frozen colony, or one that grows without pushing its cells out, fails.
  Both over the plateau, on windows of 5 growth periods (150 iterations,
  20.8 min: whole periods, so that every window holds the same growth
  steps) from each sample, for the cells with |x - 300| < 250 at the
  window's start (the reference's ``vel_b`` region): b, one least-squares
  fit per replicate over the displacements of the cells alive at both ends
  (a grown cell is the same cell, daughters are new cells); mu, the mean
  over windows of ln(area of their living descendants / their area) / 20.8
  min.  PASS if, for each placement, mean b / mean mu lies in [0.7, 1.3].
  Context: the reference pipe gives b = 0.0030/min against a production
  rate of 0.0034-0.0038 cells per cell per minute over the whole channel at
  600-900 min (ratio about 0.8).  Our sign: b > 0 when cells move faster
  toward the ends (the paper plots the differential relative to the
  centre).
* 2c cells align over time: the ordering, mean |cos| of the angle to the
  axis (random angles: 2/pi = 0.637), from t = 0 (random angles) to the last
  20 % of the run.  PASS if it rises in every replicate of every placement
  and a pooled one-sided paired Wilcoxon test gives p < 0.05.  Context: the
  reference pipe rises in 12 of 12 replicates, from 0.54-0.74 at t = 0 to
  0.79-0.92 at 600 min.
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
from ...sim.metrics import Positions, matched_centres, sample_metrics, tracked_positions
from ...sim.params import rod_area
from ...sim.simulator import Simulator
from ..registry import Evaluation, Experiment, Task, register, run_seconds, seeds, select
from ..report import band, mean_sd, pyplot, row, save_figure
from ..stats import nan_mean, ols_slope, paired_greater, significant, welch_greater

__all__ = ["Sizes", "FULL", "QUICK", "PLACEMENTS", "simulate", "tasks", "evaluate",
           "describe"]

PLACEMENTS = ("test1", "test2", "test3")
FIGURE = "channel.png"
#: Seconds for a run of so many simulated minutes on an idle 2-core machine.
REFERENCE_COST = (0.4, 600.0)
#: Metrics kept at every sample.
SAMPLED = ("minutes", "total", "washed_out", "density", "order_cos", "order_nematic")
#: Fractions of the run: the plateau (last quarter), the early density window
#: (first 10 %) and the late ordering window (last 20 %).
PLATEAU, EARLY, LATE = 0.25, 0.10, 0.20
#: A channel is full at its first sample with this share of the plateau's density.
FULL_SHARE = 0.8
#: Largest drift of the density over the plateau, as a share of its level.
DRIFT = 0.05
#: Accepted range of b / mu (mass balance, ±30 %).
BALANCE = (0.7, 1.3)
#: Growth periods (``growth_speed`` iterations each) per displacement window.
PERIODS = 5
#: Half-width (lattice units) about the centre of the cells in the velocity fit.
FIT_HALF_WIDTH = 250.0
#: Bin edges (lattice units along the axis) of the velocity profile (figure).
PROFILE_BINS = np.linspace(0.0, 600.0, 13)
EXPERIMENT_TEXT = "channel biomechanics (channel:test1-3)"
SOURCE = "paper, Results: Biomechanical properties (Fig. 2{})"


@dataclass(frozen=True)
class Sizes:
    """``replicates``: runs per placement; ``minutes``: simulated minutes per run
    (the run goes on one displacement window past it); ``sample``: minutes
    between samples."""

    replicates: int = 12
    minutes: float = 600.0
    sample: float = 10.0

    def __post_init__(self) -> None:
        integer("channel replicates", self.replicates, lo=1)
        for name in ("minutes", "sample"):
            number(f"channel {name}", getattr(self, name), lo=0, lo_open=True,
                   unit="minutes")


FULL = Sizes()
QUICK = Sizes(replicates=3)


class _Displacements:
    """Each plateau sample's cells within :data:`FIT_HALF_WIDTH` of the centre,
    followed ``w`` iterations on: the axial positions (window midpoints) and speeds
    (lattice units per minute) of those alive at both ends, and the growth rate
    of the cell area of all their descendants (1/min; :func:`_area_growth`)."""

    def __init__(self, w: int, w_minutes: float, centre: float) -> None:
        self.w, self.w_minutes, self.centre = w, w_minutes, centre
        self.pending: dict[int, tuple[Positions, np.ndarray]] = {}
        self.x: list[np.ndarray] = []
        self.v: list[np.ndarray] = []
        self.growth: list[float] = []

    def start(self, sim: Simulator) -> None:
        pos = tracked_positions(sim)
        inside = np.abs(pos.xy[:, 0] - self.centre) < FIT_HALF_WIDTH
        order = np.argsort(sim.cells.id)
        area = _areas(sim)[order]
        self.pending[sim.iteration + self.w] = (
            Positions(pos.ids[inside], pos.xy[inside], pos.minutes), area[inside])

    def __call__(self, sim: Simulator) -> None:
        started = self.pending.pop(sim.iteration, None)
        if started is None:
            return
        previous, area0 = started
        xy0, xy1 = matched_centres(previous, sim)
        self.x.append(0.5 * (xy0[:, 0] + xy1[:, 0]) - self.centre)
        self.v.append((xy1[:, 0] - xy0[:, 0]) / self.w_minutes)
        self.growth.append(_area_growth(previous.ids, area0, sim) / self.w_minutes)


def _areas(sim: Simulator) -> np.ndarray:
    """Each living cell's area (lattice units squared), in row order."""
    p = sim.params
    return np.asarray(rod_area(p.width, p.length + sim.cells.elongation, p.end_rounding),
                      dtype=float)


def _area_growth(ids0: np.ndarray, area0: np.ndarray, sim: Simulator) -> float:
    """ln(area of the living descendants of the cells ``ids0`` / their area
    ``area0`` then): the cells alive now are traced back through the ledger's
    parents to a cell of ``ids0`` (NaN without area then)."""
    if len(ids0) == 0 or area0.sum() <= 0:
        return math.nan
    parent = sim.ledger.column("parent")
    anc = sim.cells.id.copy()
    newest = ids0.max()
    for _ in range(64):  # generations since then (a few in 20 minutes)
        later = anc > newest
        if not later.any():
            break
        anc[later] = parent[anc[later]]
    mine = np.isin(anc, ids0)
    return float(math.log(_areas(sim)[mine].sum() / area0.sum())) if mine.any() else math.nan


def simulate(placement: str, seed: int, minutes: float, interval: float) -> dict[str, Any]:
    """One replicate: the :data:`SAMPLED` metrics every ``interval`` minutes; over
    the plateau's displacement windows, the velocity slope ``b`` (1/min), the
    mean growth rate ``mu`` of the fitted cells' area (1/min) and the binned mean
    axial speed (``profile``, lattice units/min, per :data:`PROFILE_BINS`)."""
    spec = RunSpec(f"channel:{placement}", seed=seed, minutes=minutes)
    sim = spec.simulator()
    p = sim.params
    w = PERIODS * p.growth_speed
    disp = _Displacements(w, w / p.iterations_per_minute, sim.scene.width / 2)
    out: dict[str, list[float]] = {k: [] for k in SAMPLED}
    last = sample_iteration(p, minutes)
    plateau_start = sample_iteration(p, (1 - PLATEAU) * minutes)

    def sample(s: Simulator) -> None:
        if s.iteration > last:
            return
        m = sample_metrics(s)
        for k in SAMPLED:
            out[k].append(float(m[k]))
        if s.iteration >= plateau_start:
            disp.start(s)

    run(sim, [Observer(sample, minutes=interval), Observer(disp, iterations=1)],
        until=max(spec.end_iteration(sim), last) + w)
    x = np.concatenate(disp.x) if disp.x else np.zeros(0)
    v = np.concatenate(disp.v) if disp.v else np.zeros(0)
    bins = np.digitize(x + disp.centre, PROFILE_BINS) - 1
    n_bins = len(PROFILE_BINS) - 1
    counts = np.bincount(bins, minlength=n_bins)[:n_bins]
    sums = np.bincount(bins, weights=v, minlength=n_bins)[:n_bins]
    profile = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    return {"seed": seed, "placement": placement, "b": ols_slope(x, v),
            "mu": nan_mean(disp.growth), "n_displacements": len(x), "profile": profile,
            **{k: np.asarray(val) for k, val in out.items()}}


def tasks(sizes: Sizes, seed_base: int) -> list[Task]:
    """One task per placement and replicate, keyed ``(placement, seed)``."""
    return [Task((pl, s), simulate, dict(placement=pl, seed=s, minutes=sizes.minutes,
                                         interval=sizes.sample),
                 run_seconds(REFERENCE_COST, sizes.minutes))
            for pl in PLACEMENTS for s in seeds(seed_base, sizes.replicates)]


# --------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------
def _window(t: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """The samples with ``lo <= t <= hi`` (minutes)."""
    return (t >= lo - 1e-9) & (t <= hi + 1e-9)


def _replicate_measures(r: dict[str, Any], minutes: float) -> dict[str, float]:
    """Early and plateau density, the time the channel is full, the production
    rate mu and the velocity slope b over the plateau, ordering at t = 0 and late."""
    t, dens = r["minutes"], r["density"]
    p0 = (1 - PLATEAU) * minutes
    plat = _window(t, p0, minutes)
    plateau = nan_mean(dens[plat])
    full = np.flatnonzero(dens >= FULL_SHARE * plateau)
    k0, k1 = (np.flatnonzero(plat)[[0, -1]] if plat.any() else (0, 0))
    made = r["total"] + r["washed_out"]  # cells produced since t = 0, plus the initial
    span, n_mean = t[k1] - t[k0], float(np.mean(r["total"][plat])) if plat.any() else 0.0
    prod = (made[k1] - made[k0]) / (n_mean * span) if span > 0 and n_mean > 0 else math.nan
    return {"dens_early": nan_mean(dens[_window(t, 0, EARLY * minutes)]),
            "plateau": plateau, "t_full": float(t[full[0]]) if len(full) else math.nan,
            "full_early": float(len(full) > 0 and t[full[0]] < p0),
            "mu": float(r["mu"]), "b": float(r["b"]), "ord0": float(r["order_cos"][0]),
            "prod": float(prod), "n_start": float(r["total"][k0]), "n_end": float(r["total"][k1]),
            "washed": float(r["washed_out"][k1] - r["washed_out"][k0]),
            "ord_late": nan_mean(r["order_cos"][_window(t, (1 - LATE) * minutes, minutes)]),
            "nem_late": nan_mean(r["order_nematic"][_window(t, (1 - LATE) * minutes, minutes)])}


def _per_placement(runs: dict[str, list[dict[str, Any]]], minutes: float
                   ) -> dict[str, dict[str, np.ndarray]]:
    """``{placement: {measure: values per replicate}}`` plus the placement's
    density drift over the plateau (``drift``, a share of the plateau's level)."""
    per: dict[str, dict[str, np.ndarray]] = {}
    for pl, reps in runs.items():
        if not reps:
            continue
        ms = [_replicate_measures(r, minutes) for r in reps]
        d = {k: np.array([m[k] for m in ms], dtype=float) for k in ms[0]}
        t = reps[0]["minutes"]
        n = min(len(r["density"]) for r in reps)
        mean_dens = np.mean([r["density"][:n] for r in reps], axis=0)
        plat = _window(t[:n], (1 - PLATEAU) * minutes, minutes)
        level = nan_mean(mean_dens[plat])
        span = PLATEAU * minutes
        d["drift"] = np.array(abs(ols_slope(t[:n][plat], mean_dens[plat])) * span / level
                              if level > 0 else math.nan)
        per[pl] = d
    return per


def _draw(runs: dict[str, list[dict[str, Any]]], per: dict[str, dict[str, np.ndarray]],
          sizes: Sizes, path: Path) -> None:
    """Density and ordering over time, the plateau's axial speed profile, and b
    against mu per replicate."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 4, figsize=(19, 4))
    p0 = (1 - PLATEAU) * sizes.minutes
    mids = 0.5 * (PROFILE_BINS[1:] + PROFILE_BINS[:-1])
    for pl, reps in runs.items():
        if not reps:
            continue
        t = reps[0]["minutes"]
        band(axes[0], t, [r["density"] for r in reps], pl)
        band(axes[1], t, [r["order_cos"] for r in reps], pl)
        axes[2].plot(mids, np.nanmean([r["profile"] for r in reps], axis=0), "o-", label=pl)
        axes[3].plot(per[pl]["mu"], per[pl]["b"], "o", label=pl)
    axes[0].axvspan(p0, sizes.minutes, color="grey", alpha=0.15, label="plateau window")
    axes[0].set(xlabel="minutes", ylabel="density (area fraction, central third)",
                title="density")
    axes[1].axhline(2 / math.pi, color="k", lw=0.6, ls=":", label="random angles (2/pi)")
    axes[1].set(xlabel="minutes", ylabel="mean |cos| to the axis", title="ordering")
    axes[2].axhline(0, color="k", lw=0.6)
    axes[2].set(xlabel="x (lattice units)", ylabel="mean axial speed (units/min)",
                title=f"axial speed over the plateau ({PERIODS} growth periods)")
    lim = np.nanmax([np.nanmax(per[pl]["mu"]) for pl in per] + [1e-3]) * 1.4
    xs = np.array([0.0, lim])
    axes[3].plot(xs, xs, color="k", lw=0.8, label="b = mu (mass balance)")
    axes[3].fill_between(xs, BALANCE[0] * xs, BALANCE[1] * xs, color="grey", alpha=0.15,
                         label="criterion ±30 %")
    axes[3].set(xlabel="production rate mu (1/min)", ylabel="velocity slope b (1/min)",
                title="mass balance over the plateau", xlim=(0, lim), ylim=(0, lim))
    for ax in axes:
        ax.legend(fontsize=7)
    fig.suptitle(f"channel (mean ± sd over {sizes.replicates} replicates)")
    fig.tight_layout()
    save_figure(fig, path)


def _rows(per: dict[str, dict[str, np.ndarray]], rep: str) -> list[dict[str, Any]]:
    pooled = {k: np.concatenate([per[pl][k] for pl in per]) for k in ("dens_early",
                                                                     "plateau", "ord0",
                                                                     "ord_late")}
    p_d = welch_greater(pooled["plateau"], pooled["dens_early"])
    ratio = {pl: nan_mean(per[pl]["b"]) / nan_mean(per[pl]["mu"]) for pl in per}
    test_o = paired_greater(pooled["ord_late"], pooled["ord0"])
    ok_a = bool(per) and significant(p_d) and all(
        np.all(d["plateau"] > d["dens_early"]) and np.all(d["full_early"] == 1)
        and float(d["drift"]) < DRIFT for d in per.values())
    ok_b = bool(per) and all(np.isfinite(r) and BALANCE[0] <= r <= BALANCE[1]
                             for r in ratio.values())
    ok_c = bool(per) and significant(test_o["p"]) and all(
        np.all(d["ord_late"] > d["ord0"]) for d in per.values())
    return [
        row("2a", EXPERIMENT_TEXT, "Density graphs (Figures 2D and 2E) show the increasing "
            "curve as the channel becomes more populated", "; ".join(
                f"{pl} {nan_mean(d['dens_early']):.2f} -> {nan_mean(d['plateau']):.2f}, full at "
                f"{nan_mean(d['t_full']):.0f} min, drift {float(d['drift']):.1%}"
                for pl, d in per.items()),
            "each placement: plateau (last 25 %) > first 10 % in every replicate (pooled "
            "Welch p < 0.05); full (80 % of the plateau) before the plateau in every "
            "replicate; mean density drifts < 5 % over the plateau", ok_a, p_d, rep,
            FIGURE, SOURCE.format("D/E") + "; saturation: ours"),
        row("2b", EXPERIMENT_TEXT, "Velocity gradients (Figures 2F and 2G) depict the "
            "differential velocity across the longitudinal axis of the channel with respect "
            "to the centre", "; ".join(
                f"{pl} b {nan_mean(d['b']):.4f}/min vs mu {nan_mean(d['mu']):.4f}/min "
                f"(ratio {ratio[pl]:.2f})" for pl, d in per.items()),
            "each placement: slope b of v_x = a + b (x - 300) over the plateau / production "
            "rate mu (same window) in [0.7, 1.3] (mass balance, ±30 %)", ok_b,
            replicates=rep, figure=FIGURE,
            source=SOURCE.format("F/G") + "; magnitude: ours (mass balance)"),
        row("2c", EXPERIMENT_TEXT, "As time increases, we see that the cells tend to align "
            "themselves.", "; ".join(
                f"{pl} {nan_mean(d['ord0']):.3f} -> {nan_mean(d['ord_late']):.3f} (rises in "
                f"{int(np.sum(d['ord_late'] > d['ord0']))}/{len(d['ord0'])})"
                for pl, d in per.items()) + "; reference pipe 0.54-0.74 -> 0.79-0.92",
            "mean |cos| to the axis over the last 20 % > at t = 0 (random angles) in every "
            "replicate of every placement, pooled paired Wilcoxon p < 0.05", ok_c,
            test_o["p"], rep, FIGURE, SOURCE.format("H/I")),
    ]


def evaluate(sizes: Sizes, results: Mapping[tuple[Any, ...], Any], out: Path) -> Evaluation:
    """Rows 2a-2c, the figure and the per-placement measures."""
    runs = {pl: select(results, pl) for pl in PLACEMENTS}
    per = _per_placement(runs, sizes.minutes)
    _draw(runs, per, sizes, out / FIGURE)
    note = "**2. Channel.** Per placement (mean ± sd over replicates): " + "; ".join(
        f"{pl}: density {mean_sd(d['dens_early'], 2)} -> {mean_sd(d['plateau'], 2)}, full at "
        f"{mean_sd(d['t_full'], 0)} min; b {mean_sd(d['b'], 4)}/min, mu "
        f"{mean_sd(d['mu'], 4)}/min (the whole colony's production "
        f"{mean_sd(d['prod'], 4)} cells per cell per min; N {nan_mean(d['n_start']):.0f} -> "
        f"{nan_mean(d['n_end']):.0f} over the plateau, {nan_mean(d['washed']):.0f} washed out); "
        f"ordering {mean_sd(d['ord0'], 3)} -> "
        f"{mean_sd(d['ord_late'], 3)}, nematic order late {mean_sd(d['nem_late'], 3)}"
        for pl, d in per.items()) + "."
    return Evaluation(_rows(per, f"{sizes.replicates} x 3 placements"), [note])


def describe(sizes: Sizes) -> str:
    """The parameter choices of a run with ``sizes``."""
    return (f"2. `channel:test1-3`, {sizes.minutes:g} min, {sizes.replicates} replicates "
            f"each, samples every {sizes.sample:g} min; cells start at random angles. Plateau: "
            f"the last {PLATEAU:.0%} of the run. Speeds from displacements of tracked cells "
            f"over {PERIODS} growth periods (body velocities are 0 in this model: pymunk "
            "moves the cells by its positional correction). Sign: our b is > 0 when cells "
            "move faster toward the ends. The mass-balance and saturation criteria are ours.")


EXPERIMENT = register(Experiment(
    name="channel", number=2, ids=("2a", "2b", "2c"), full=FULL, quick=QUICK,
    tasks=tasks, evaluate=evaluate, describe=describe, claims=__doc__ or ""))
