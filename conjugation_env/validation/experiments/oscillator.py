"""3. Oscillator (``cross``: 5 oscillator donors in the left arm, 5 recipients in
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
from ..stats import first_transconjugant_time, median_censored

__all__ = ["Sizes", "FULL", "QUICK", "simulate", "tasks", "evaluate", "describe"]

SCENE = "cross"
FIGURE = "oscillator.png"
#: Seconds for a run of so many simulated minutes on an idle 2-core machine.
REFERENCE_COST = (5.0, 1000.0)
#: Minutes between the samples of the program state.
SAMPLE_MINUTES = 1.0
#: Largest donor spread of x that counts as synchrony.
SYNCHRONY = 1e-9
#: The program series of every sample.
COLUMNS = ("minutes", "max_x", "donor_x", "donor_spread", "donor_std", "t_std", "n_t", "n_d")
EXPERIMENT_TEXT = "oscillator (cross)"


@dataclass(frozen=True)
class Sizes:
    """``replicates``: runs; ``minutes``: simulated minutes per run."""

    replicates: int = 8
    minutes: float = 1000.0

    def __post_init__(self) -> None:
        integer("oscillator replicates", self.replicates, lo=1)
        number("oscillator minutes", self.minutes, lo=0, lo_open=True, unit="minutes")


FULL = Sizes()
QUICK = Sizes(replicates=2)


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
    """Donor spread before conjugation and over the run, the donors' amplitude, the
    time-mean std across transconjugants, the trough shares before / after."""
    t, ft = r["minutes"], r["first_t"]
    before = t < ft if np.isfinite(ft) else np.ones(len(t), dtype=bool)
    ds = r["donor_spread"]
    amp = float(np.nanmax(r["donor_x"]) - np.nanmin(r["donor_x"]))
    two = r["n_t"] >= 2
    low = r["max_x"] < 0.1 * amp
    return {"pre_spread": _nanmax(ds[before]), "all_spread": _nanmax(ds), "amp": amp,
            "t_std": float(np.nanmean(r["t_std"][two])) if two.any() else math.nan,
            "share_b": float(np.mean(low[before])) if before.any() else math.nan,
            "share_a": float(np.mean(low[~before])) if (~before).any() else math.nan}


def _measure(reps: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-replicate measures as arrays, the first times and their censored median."""
    per = [_replicate_measures(r) for r in reps]
    keys = ("pre_spread", "all_spread", "amp", "t_std", "share_b", "share_a")
    m: dict[str, Any] = {k: np.array([p[k] for p in per], dtype=float) for k in keys}
    m["firsts"] = np.array([r["first_t"] for r in reps])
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
    ax.axvline(550, color="grey", ls="--", lw=0.8, label="paper: ~550 min")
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


def _rows(m: dict[str, Any]) -> list[dict[str, Any]]:
    n, rep, med = m["n"], f"{m['n']}", m["median"]
    pre, whole, amp, t_std = m["pre_spread"], m["all_spread"], m["amp"], m["t_std"]
    with_two, with_t = np.isfinite(t_std), np.isfinite(m["firsts"])
    ok_a = n > 0 and bool(np.all(np.isfinite(pre)) and np.all(pre < SYNCHRONY))
    ok_b = bool(with_two.any() and np.all(t_std[with_two] >= 0.1 * amp[with_two])
                and np.all(np.isfinite(whole)) and np.all(whole < SYNCHRONY))
    ok_c = bool(np.isfinite(med) and 275 <= med <= 1100)
    ok_d = bool(with_t.any() and np.all(m["share_a"][with_t] < m["share_b"][with_t]))
    b, a = mean_sd(m["share_b"], 2), mean_sd(m["share_a"], 2)
    return [
        row("3a", EXPERIMENT_TEXT, "donors run the oscillator in perfect synchrony before "
            "conjugation", "largest donor spread of x before the first transconjugant: "
            f"{_fmt_max(pre)}", "max - min of x over donors < 1e-9 at every sample before "
            "the first transconjugant, every replicate", ok_a, replicates=rep, figure=FIGURE),
        row("3b", EXPERIMENT_TEXT, "after conjugation, transconjugants are asynchronous "
            "while donors stay synchronous", f"std across transconjugants {mean_sd(t_std, 1)} "
            f"vs 10 % of amplitude {np.nanmean(0.1 * amp):.1f}; donor spread over the run "
            f"{_fmt_max(whole)}; {int(with_two.sum())}/{n} replicates with >= 2 T",
            "every replicate with >= 2 transconjugants (>= 1 such): time-mean std of x "
            "across them >= 10 % of the donors' amplitude, and donor spread < 1e-9 all run",
            ok_b, replicates=rep, figure=FIGURE),
        row("3c", EXPERIMENT_TEXT, "conjugation starts near t = 550 min",
            f"median first transconjugant {med:.0f} min ({int((~with_t).sum())}/{n} "
            "without one)", "median in [275, 1100] min (factor 2 of 550)", ok_c,
            replicates=rep, figure=FIGURE),
        row("3d", EXPERIMENT_TEXT, "max-x profile: after conjugation there is always a cell "
            "at a high x", f"share of samples with max x < 10 % of amplitude: before {b}, "
            f"after {a}", "share after the first transconjugant < share before, in every "
            "replicate with one (>= 1)", ok_d, replicates=rep, figure=FIGURE),
    ]


def evaluate(sizes: Sizes, results: Mapping[tuple[Any, ...], Any], out: Path) -> Evaluation:
    """Rows 3a-3d, the figure and the per-seed first times."""
    reps = select(results)
    m = _measure(reps)
    _draw(reps, out / FIGURE)
    note = ("**3. Oscillator.** First transconjugant (min) per seed: "
            + format_times(m["firsts"]) + "; donors' x "
        f"amplitude {mean_sd(m['amp'], 1)}; time-mean std across transconjugants "
        f"{mean_sd(m['t_std'], 1)}; share of samples with max x < 10 % of the amplitude "
        f"before / after the first transconjugant: {mean_sd(m['share_b'], 2)} / "
        f"{mean_sd(m['share_a'], 2)}.")
    return Evaluation(_rows(m), [note])


def describe(sizes: Sizes) -> str:
    """The parameter choices of a run with ``sizes``."""
    return (f"3. `cross`, {sizes.minutes:g} min, {sizes.replicates} replicates, program "
            "sampled every minute; network_steps 18, Gt 450 as in the paper.")


EXPERIMENT = register(Experiment(
    name="oscillator", number=3, ids=("3a", "3b", "3c", "3d"), full=FULL, quick=QUICK,
    tasks=tasks, evaluate=evaluate, describe=describe, claims=__doc__ or ""))
