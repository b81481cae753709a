"""1. Conjugation dynamics (scene ``plain``, shipped with the paper's P. putida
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
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...checks import integer, number
from ...runs import Observer, RunSpec, run
from ...sim import DONOR, TRANSCONJUGANT
from ..registry import Evaluation, Experiment, Task, register, run_seconds, seeds, select
from ..report import format_times, pyplot, row, save_figure
from ..stats import (
    contact_enrichment,
    first_transconjugant_time,
    median_censored,
    pooled_enrichment,
    significant,
)

__all__ = ["Sizes", "FULL", "QUICK", "simulate", "tasks", "evaluate", "describe"]

SCENE = "plain"
FIGURE = "conjugation_dynamics.png"
#: Seconds for a run of so many simulated minutes on an idle 2-core machine.
REFERENCE_COST = (0.7, 300.0)
#: Minutes between the samples of the transconjugant curve (the figure).
SAMPLE_MINUTES = 5.0
#: The paper's first-transconjugant time and the accepted window (minutes).
PAPER_FIRST, WINDOW = 160.0, (80.0, 320.0)
EXPERIMENT_TEXT = "conjugation dynamics (plain)"


@dataclass(frozen=True)
class Sizes:
    """``replicates``: runs (seeds ``seed_base + k``); ``minutes``: simulated minutes
    per run; ``n_permutations``: label permutations per replicate (1b, 1c)."""

    replicates: int = 40
    minutes: float = 300.0
    n_permutations: int = 999

    def __post_init__(self) -> None:
        integer("conjugation replicates", self.replicates, lo=1)
        number("conjugation minutes", self.minutes, lo=0, lo_open=True, unit="minutes")
        integer("conjugation n_permutations", self.n_permutations, lo=1)


FULL = Sizes()
QUICK = Sizes(replicates=8)


def simulate(seed: int, minutes: float, n_permutations: int) -> dict[str, Any]:
    """One replicate: the first-transconjugant time (minutes, NaN if none), the
    transconjugant curve, the final counts and the two clustering tests."""
    spec = RunSpec(SCENE, seed=seed, minutes=minutes)
    sim = spec.simulator()
    events: list[int] = []  # cumulative conjugations after each iteration
    t_series: list[float] = []
    tc_series: list[int] = []

    def sample(s: Any) -> None:
        t_series.append(s.minutes)
        tc_series.append(int(np.count_nonzero(s.cells.role == TRANSCONJUGANT)))

    n = spec.end_iteration(sim)
    run(sim, [Observer(lambda s: events.append(s.conjugations), iterations=1, at_start=False),
              Observer(sample, minutes=SAMPLE_MINUTES, at_start=False)], until=n)
    first = first_transconjugant_time(np.arange(1, n + 1) / sim.params.iterations_per_minute,
                                      events)
    role = sim.cells.role.copy()
    ra, rb, _ = sim.world.contacts()
    rng = np.random.default_rng([seed, 8])
    t_lab = role == TRANSCONJUGANT
    all_cells = contact_enrichment(t_lab, ra, rb, rng, n_permutations)
    lineage = contact_enrichment(t_lab, ra, rb, rng, n_permutations, pool=role != DONOR)
    return {"seed": seed, "first_t": first, "counts": sim.counts(),
            "t_minutes": t_series, "transconjugants": tc_series,
            "enrich_all": all_cells, "enrich_lineage": lineage}


def tasks(sizes: Sizes, seed_base: int) -> list[Task]:
    """One task per replicate, keyed ``(seed,)``."""
    return [Task((s,), simulate, dict(seed=s, minutes=sizes.minutes,
                                      n_permutations=sizes.n_permutations),
                 run_seconds(REFERENCE_COST, sizes.minutes))
            for s in seeds(seed_base, sizes.replicates)]


# --------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------
def _measure(reps: list[dict[str, Any]]) -> dict[str, Any]:
    """The numbers the criteria judge."""
    firsts = np.array([r["first_t"] for r in reps])
    valid = [r for r in reps if np.isfinite(r["enrich_all"]["ratio"])]
    return {
        "n": len(reps), "firsts": firsts, "median": median_censored(firsts),
        "seen": firsts[np.isfinite(firsts)],
        "pooled": pooled_enrichment([r["enrich_all"] for r in reps]),
        "pooled_lineage": pooled_enrichment([r["enrich_lineage"] for r in reps]),
        "n_sig": sum(significant(r["enrich_all"]["p"]) for r in valid),
        "n_sig_lineage": sum(significant(r["enrich_lineage"]["p"]) for r in reps
                             if np.isfinite(r["enrich_lineage"]["ratio"])),
        "n_valid": len(valid)}


def _draw(reps: list[dict[str, Any]], m: dict[str, Any], sizes: Sizes, path: Path) -> None:
    """First-transconjugant histogram, transconjugant curves, enrichment ratios."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    ax, seen, med = axes[0], m["seen"], m["median"]
    if len(seen):
        ax.hist(seen, bins=min(20, max(5, len(seen) // 2)), color="tab:green", alpha=0.8,
                label=f"{len(seen)} of {m['n']} replicates")
    ax.axvspan(*WINDOW, color="grey", alpha=0.15, label="criterion [80, 320] min")
    ax.axvline(PAPER_FIRST, color="k", ls="--", label="paper: 160 min")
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
    x = np.arange(m["n"])
    for key, lab, off, col in (("enrich_all", "null: all living cells", -0.15, "tab:blue"),
                               ("enrich_lineage", "null: recipient lineage", 0.15,
                                "tab:orange")):
        ratios = np.array([r[key]["ratio"] for r in reps])
        ax.plot(x + off, ratios, "o", color=col, ms=4, label=lab)
    ax.axhline(1, color="k", lw=0.8)
    ax.set(xlabel="replicate", ylabel="T-T contacts: observed / permuted",
           title=f"clustering at {sizes.minutes:g} min (pooled {m['pooled']['ratio']:.2f})")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def _rows(m: dict[str, Any]) -> list[dict[str, Any]]:
    n, seen, med = m["n"], m["seen"], m["median"]
    pooled, pooled_l, rep = m["pooled"], m["pooled_lineage"], f"{n}"
    ok_first = bool(np.isfinite(med) and WINDOW[0] <= med <= WINDOW[1])
    return [
        row("1a", EXPERIMENT_TEXT, "the first transconjugant appears at about "
            "160 min", f"median {med:.0f} min (quartiles {np.nanpercentile(seen, 25):.0f}-"
            f"{np.nanpercentile(seen, 75):.0f}; {n - len(seen)} of {n} without one)"
            if len(seen) else f"no transconjugant in {n} replicates",
            "median first-transconjugant time in [80, 320] min (factor 2 of 160)",
            ok_first, replicates=rep, figure=FIGURE),
        row("1b", EXPERIMENT_TEXT, "new transconjugants appear next to "
            "transconjugants (clustering)", f"pooled enrichment {pooled['ratio']:.2f} "
            f"(observed {pooled['observed']:.0f} vs {pooled['expected']:.1f} T-T contacts); "
            f"{m['n_sig']}/{m['n_valid']} replicates p < 0.05",
            "pooled T-T contact enrichment > 1 with permutation p < 0.05 (labels permuted "
            "among living cells)", bool(pooled["ratio"] > 1 and significant(pooled["p"])),
            pooled["p"], rep, FIGURE),
        row("1c", "conjugation dynamics (plain), supplementary", "clustering beyond the "
            "donor/recipient patch segregation", f"pooled enrichment {pooled_l['ratio']:.2f}; "
            f"{m['n_sig_lineage']}/{m['n_valid']} replicates p < 0.05",
            "as 1b, labels permuted among recipients + transconjugants only",
            bool(pooled_l["ratio"] > 1 and significant(pooled_l["p"])), pooled_l["p"], rep,
            FIGURE),
    ]


def evaluate(sizes: Sizes, results: Mapping[tuple[Any, ...], Any], out: Path) -> Evaluation:
    """Rows 1a-1c, the figure and the per-seed first-transconjugant times."""
    reps = select(results)
    m = _measure(reps)
    _draw(reps, m, sizes, out / FIGURE)
    listed = format_times(m["firsts"])
    note = (f"**1. Conjugation dynamics.** First-transconjugant times (min), seeds "
            f"in order: {listed}. Final counts (mean over replicates): donors "
            f"{np.mean([r['counts']['donor'] for r in reps]):.0f}, recipients "
            f"{np.mean([r['counts']['recipient'] for r in reps]):.0f}, transconjugants "
            f"{np.mean([r['counts']['transconjugant'] for r in reps]):.0f}.")
    return Evaluation(_rows(m), [note])


def describe(sizes: Sizes) -> str:
    """The parameter choices of a run with ``sizes``."""
    return (f"1. `plain`, {sizes.minutes:g} min, {sizes.replicates} replicates; the "
            "paper's P. putida parameters (width 5, length 15, growth_speed 30, p_d 0.001, "
            "p_t1 0.02, p_t2 0.05, c_time 450), the rest DiSCUS defaults; 4.5 iterations/min. "
            "The paper gives one time (160 min) without spread: the window [80, 320] min is "
            f"our choice. Clustering at {sizes.minutes:g} min, {sizes.n_permutations} "
            "permutations per replicate.")


EXPERIMENT = register(Experiment(
    name="conjugation", number=1, ids=("1a", "1b", "1c"), full=FULL, quick=QUICK,
    tasks=tasks, evaluate=evaluate, describe=describe, claims=__doc__ or ""))
