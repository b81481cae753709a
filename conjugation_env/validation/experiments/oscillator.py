"""3. Oscillator (``cross``: 20 oscillator donors in the left arm of a cross-shaped
channel, 20 recipients in the right; 1000 min; program state sampled every
minute).

Claims (paper, Results: Internal cell "program", Fig. 3B/C):

* "As the equations for the oscillator have no stochasticity, every cell of
  the donor strain shows exactly the same state of the circuit as every
  other cell." and "Before conjugation starts, all cells in the consortia
  display perfect synchrony."
* "That is why we clearly observe different green intensities within the
  community. This asynchronous behaviour happens only in the
  transconjugants, while the circuits inside the donors always run
  synchronously (due to deterministic equations)."
* "When conjugation starts (at around t ≃ 550)" (Fig. 3C: "the point in
  time when conjugation starts (t ≃ 550 min)").
* "After conjugation (shown with an arrow on the graph) there is always a
  cell with the maximum level of activator, which demonstrates high
  asynchrony."

Set-up: the scene ``cross``, the reference script's cross (arms 56 wide
inside, 20 + 20 cells at birth length; packed blocks instead of its
overlapping random start: see ``scenes/cross.toml``); "All parameter values
regarding cell dimensions or conjugation probabilities are the same as in
Figures 2B and 2C" (width 5, length 15, p_d 0.001, p_t1 0.02, p_t2 0.05),
c_time 10 as in the reference script, "network_steps=18 and Gt=450".  The
cells are placed at t = 0 (the paper's 250 min is its first snapshot).  The
donors start from the zero state, as transconjugants do; alone, the
oscillator's x peaks near 76 with a period of about 74 min and spends about
60 % of each period at or above half its peak (its deterministic waveform
at these settings).

Criteria (decided before the runs; x is the activator, species 0):

* 3a donors in perfect synchrony before conjugation, and oscillating: the
  spread (max - min) of x over the donors is < 1e-9 at every sample before
  the first transconjugant, and the donors' x crosses its own mean at least
  4 times over the run (two periods; a program that does not oscillate
  fails), in every replicate.
* 3b transconjugants asynchronous, donors synchronous: in every replicate
  that reached >= 2 transconjugants (at least one must), the time-mean
  standard deviation of x across the transconjugants is >= 10 % of the
  donors' amplitude (max - min of their x over the run), and the donors'
  spread stays < 1e-9 for the whole run.  A model that copied the donor's
  state into the transconjugant would give 0.
* 3c conjugation starts at about 550 min: the median first-transconjugant
  time lies in [385, 715] min (±30 % of 550; a replicate without one
  counts as later than the run).
* 3d always a cell at the maximum level after conjugation: in every
  replicate with a transconjugant (at least one), the share of samples from
  the first transconjugant on at which the largest x over all cells is at
  least half the donors' peak x is >= 0.9, and higher than the same share
  before it (the synchronous population: about 0.6).  "The maximum level"
  read as half the peak, and "always" as 90 % of the samples: ours.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...checks import integer, number
from ...runs import Observer, RunSpec, run
from ...sim import DONOR, TRANSCONJUGANT
from ...sim.simulator import Simulator
from ..registry import Evaluation, Experiment, Task, register, run_seconds, seeds, select
from ..report import format_times, mean_sd, pyplot, row, save_figure
from ..stats import first_transconjugant_time, mean_crossings, median_censored

__all__ = ["Sizes", "FULL", "QUICK", "simulate", "tasks", "evaluate", "describe"]

SCENE = "cross"
FIGURE = "oscillator.png"
#: Seconds for a run of so many simulated minutes on an idle 2-core machine.
REFERENCE_COST = (2.0, 1000.0)
#: Minutes between the samples of the program state.
SAMPLE_MINUTES = 1.0
#: Largest donor spread of x that counts as synchrony.
SYNCHRONY = 1e-9
#: The paper's conjugation start and the accepted window, ±30 % (minutes).
PAPER_START, WINDOW = 550.0, (385.0, 715.0)
#: Fewest crossings of its mean by the donors' x over a run (two periods).
CROSSINGS = 4
#: 3d: "the maximum level" (share of the donors' peak) and "always" (share of samples).
HIGH, ALWAYS = 0.5, 0.9
SOURCE = "paper, Results: Internal cell \"program\" (Fig. 3{})"
#: The program series of every sample.
COLUMNS = ("minutes", "max_x", "donor_x", "donor_spread", "donor_std", "t_std", "n_t", "n_d")
EXPERIMENT_TEXT = "oscillator (cross)"


@dataclass(frozen=True)
class Sizes:
    """``replicates``: runs; ``minutes``: simulated minutes per run."""

    replicates: int = 12
    minutes: float = 1000.0

    def __post_init__(self) -> None:
        integer("oscillator replicates", self.replicates, lo=1)
        number("oscillator minutes", self.minutes, lo=0, lo_open=True, unit="minutes")


FULL = Sizes()
QUICK = Sizes(replicates=3)


def _program_sample(sim: Simulator, cols: dict[str, list[float]]) -> None:
    """Append the oscillator's x (species 0) read-outs of this iteration to ``cols``."""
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


def simulate(seed: int, minutes: float) -> dict[str, Any]:
    """One replicate: the first-transconjugant time (minutes, NaN if none) and the
    :data:`COLUMNS` every minute."""
    spec = RunSpec(SCENE, seed=seed, minutes=minutes)
    sim = spec.simulator()
    events: list[int] = []  # cumulative conjugations after each iteration
    cols: dict[str, list[float]] = {k: [] for k in COLUMNS}
    n = spec.end_iteration(sim)
    run(sim, [Observer(lambda s: events.append(s.conjugations), iterations=1, at_start=False),
              Observer(lambda s: _program_sample(s, cols), minutes=SAMPLE_MINUTES)], until=n)
    first = first_transconjugant_time(np.arange(1, n + 1) / sim.params.iterations_per_minute,
                                      events)
    return {"seed": seed, "first_t": first, **{k: np.asarray(v) for k, v in cols.items()}}


def tasks(sizes: Sizes, seed_base: int) -> list[Task]:
    """One task per replicate, keyed ``(seed,)``."""
    return [Task((s,), simulate, dict(seed=s, minutes=sizes.minutes),
                 run_seconds(REFERENCE_COST, sizes.minutes))
            for s in seeds(seed_base, sizes.replicates)]


# --------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------
def _nanmax(a: np.ndarray) -> float:
    return float(np.nanmax(a)) if np.isfinite(a).any() else math.nan


def _replicate_measures(r: dict[str, Any]) -> dict[str, float]:
    """Donor spread before conjugation and over the run, the donors' mean crossings,
    amplitude and peak, the time-mean std across transconjugants, and the shares of
    samples with a cell at >= :data:`HIGH` of the peak before / after the first
    transconjugant."""
    t, ft = r["minutes"], r["first_t"]
    before = t < ft if np.isfinite(ft) else np.ones(len(t), dtype=bool)
    ds, dx = r["donor_spread"], r["donor_x"]
    peak = _nanmax(dx)
    two = r["n_t"] >= 2
    high = r["max_x"] >= HIGH * peak
    return {"pre_spread": _nanmax(ds[before]), "all_spread": _nanmax(ds),
            "crossings": float(mean_crossings(dx)), "amp": peak - float(np.nanmin(dx)),
            "peak": peak,
            "t_std": float(np.nanmean(r["t_std"][two])) if two.any() else math.nan,
            "high_b": float(np.mean(high[before])) if before.any() else math.nan,
            "high_a": float(np.mean(high[~before])) if (~before).any() else math.nan}


KEYS = ("pre_spread", "all_spread", "crossings", "amp", "peak", "t_std", "high_b", "high_a")


def _measure(reps: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-replicate measures as arrays, the first times and their censored median."""
    per = [_replicate_measures(r) for r in reps]
    m: dict[str, Any] = {k: np.array([p[k] for p in per], dtype=float) for k in KEYS}
    m["firsts"] = np.array([r["first_t"] for r in reps], dtype=float)
    m["median"] = median_censored(m["firsts"])
    m["n"] = len(reps)
    return m


def _draw_profile(ax: Any, r: dict[str, Any]) -> None:
    """One replicate's max-x profile and donors' x (Fig. 3C)."""
    ax.plot(r["minutes"], r["max_x"], color="tab:green", lw=0.8, label="max x over cells")
    ax.plot(r["minutes"], r["donor_x"], color="tab:red", lw=0.6, alpha=0.6,
            label="donors' x (all identical)")
    if np.isfinite(r["first_t"]):
        top = np.nanmax(r["max_x"])
        ax.annotate(f"first transconjugant {r['first_t']:.0f} min",
                    xy=(r["first_t"], top), xytext=(r["first_t"], 1.25 * top),
                    arrowprops=dict(arrowstyle="->", color="k"), ha="center")
        ax.set_ylim(0, 1.4 * top)
    ax.axvspan(*WINDOW, color="grey", alpha=0.12, label="criterion [385, 715] min")
    ax.axvline(PAPER_START, color="grey", ls="--", lw=0.8, label="paper: ~550 min")
    ax.axhline(HIGH * np.nanmax(r["donor_x"]), color="k", ls=":", lw=0.6,
               label="half the donors' peak")
    ax.set(ylabel="x", title=f"cross, seed {r['seed']}: max-x profile (Fig. 3C)")
    ax.legend(fontsize=8, loc="upper left")


def _draw(reps: list[dict[str, Any]], path: Path) -> None:
    """The first replicate's profile above every replicate's spread of x."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    if reps:
        _draw_profile(axes[0], reps[0])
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
        ax.set(xlabel="minutes", ylabel="spread of x", title=f"x spread, {len(reps)} replicates")
        ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    save_figure(fig, path)


def _fmt_max(a: np.ndarray) -> str:
    return f"{np.nanmax(a):.1e}" if np.isfinite(a).any() else "n/a"


def _fmt_min(a: np.ndarray) -> str:
    return f"{np.nanmin(a):.2f}" if np.isfinite(a).any() else "n/a"


def _rows(m: dict[str, Any]) -> list[dict[str, Any]]:
    n, rep, med = m["n"], f"{m['n']}", m["median"]
    pre, whole, amp, t_std = m["pre_spread"], m["all_spread"], m["amp"], m["t_std"]
    with_two, with_t = np.isfinite(t_std), np.isfinite(m["firsts"])
    ok_a = n > 0 and bool(np.all(np.isfinite(pre)) and np.all(pre < SYNCHRONY)
                          and np.all(m["crossings"] >= CROSSINGS))
    ok_b = bool(with_two.any() and np.all(t_std[with_two] >= 0.1 * amp[with_two])
                and np.all(np.isfinite(whole)) and np.all(whole < SYNCHRONY))
    ok_c = bool(np.isfinite(med) and WINDOW[0] <= med <= WINDOW[1])
    ha, hb = m["high_a"][with_t], m["high_b"][with_t]
    ok_d = bool(with_t.any() and np.all(ha >= ALWAYS) and np.all(ha > hb))
    seen = m["firsts"][with_t]
    return [
        row("3a", EXPERIMENT_TEXT, "Before conjugation starts, all cells in the consortia "
            "display perfect synchrony.", "largest donor spread of x before the first "
            f"transconjugant {_fmt_max(pre)}; donors' x crosses its mean "
            f"{np.min(m['crossings']):.0f}-{np.max(m['crossings']):.0f} times",
            "max - min of x over donors < 1e-9 at every sample before the first "
            "transconjugant, and the donors' x crosses its mean >= 4 times, every replicate",
            ok_a, replicates=rep, figure=FIGURE, source=SOURCE.format("C")),
        row("3b", EXPERIMENT_TEXT, "This asynchronous behaviour happens only in the "
            "transconjugants, while the circuits inside the donors always run synchronously",
            f"std across transconjugants {mean_sd(t_std, 1)} vs 10 % of amplitude "
            f"{np.nanmean(0.1 * amp):.1f}; donor spread over the run {_fmt_max(whole)}; "
            f"{int(with_two.sum())}/{n} replicates with >= 2 T",
            "every replicate with >= 2 transconjugants (>= 1 such): time-mean std of x "
            "across them >= 10 % of the donors' amplitude, and donor spread < 1e-9 all run",
            ok_b, replicates=rep, figure=FIGURE, source=SOURCE.format("B")),
        row("3c", EXPERIMENT_TEXT, "When conjugation starts (at around t ≃ 550)",
            f"median first transconjugant {med:.0f} min (range {np.min(seen):.0f}-"
            f"{np.max(seen):.0f}; {int((~with_t).sum())}/{n} without one)" if len(seen)
            else f"no transconjugant in {n} replicates",
            "median in [385, 715] min (±30 % of 550)", ok_c, replicates=rep, figure=FIGURE,
            source=SOURCE.format("B/C")),
        row("3d", EXPERIMENT_TEXT, "After conjugation (shown with an arrow on the graph) "
            "there is always a cell with the maximum level of activator",
            f"share of samples with a cell at >= half the donors' peak: after the first "
            f"transconjugant {mean_sd(ha, 2)} (min {_fmt_min(ha)}), before {mean_sd(hb, 2)}",
            "every replicate with a transconjugant (>= 1): share after >= 0.9 and > share "
            "before (max x over cells >= half the donors' peak x; ours: 'always' = 90 %)",
            ok_d, replicates=rep, figure=FIGURE, source=SOURCE.format("C")),
    ]


def evaluate(sizes: Sizes, results: Mapping[tuple[Any, ...], Any], out: Path) -> Evaluation:
    """Rows 3a-3d, the figure and the per-seed first times."""
    reps = select(results)
    m = _measure(reps)
    _draw(reps, out / FIGURE)
    final = np.array([r["n_t"][-1] for r in reps], dtype=float)
    note = ("**3. Oscillator.** First transconjugant (min) per seed: "
            + format_times(m["firsts"]) + f"; transconjugants at the end "
            f"{mean_sd(final, 0)}; donors' x peak {mean_sd(m['peak'], 1)}, amplitude "
            f"{mean_sd(m['amp'], 1)}, mean crossings {mean_sd(m['crossings'], 0)}; time-mean "
            f"std across transconjugants {mean_sd(m['t_std'], 1)}; share of samples with a "
            f"cell at >= half the donors' peak before / after the first transconjugant: "
            f"{mean_sd(m['high_b'], 2)} / {mean_sd(m['high_a'], 2)}.")
    return Evaluation(_rows(m), [note])


def describe(sizes: Sizes) -> str:
    """The parameter choices of a run with ``sizes``."""
    return (f"3. `cross`, {sizes.minutes:g} min, {sizes.replicates} replicates, program "
            "sampled every minute; the reference script's cross (arms 56 wide, 20 donors "
            "+ 20 recipients, c_time 10), packed blocks instead of its overlapping start; "
            "network_steps 18, Gt 450 as in the paper; cells placed at t = 0. Window of 3c: "
            "±30 % of the paper's 550 min.")


EXPERIMENT = register(Experiment(
    name="oscillator", number=3, ids=("3a", "3b", "3c", "3d"), full=FULL, quick=QUICK,
    tasks=tasks, evaluate=evaluate, describe=describe, claims=__doc__ or ""))
