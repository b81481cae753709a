"""1. Conjugation dynamics (scene ``plain``: 20 donors beside 20 recipients on an
open surface, the paper's P. putida parameters).

Claims (paper, Results: Conjugation dynamics, Fig. 2A-C):

* "After the first transconjugant appears (160 minutes), the newly-formed
  transconjugants appear  -most probably - in the immediate neighbourhood."
* "It is important to note that the differential probabilities of
  conjugation of donors and transconjugants (higher in the latter) causes
  directional spreading of the DNA information."

Set-up: the scene ``plain`` as shipped: the paper's parameters ("width=5,
length=15, growth_speed=30, p_d=0.001, p_t1=0.02, p_t2=0.05 and
c_time=450"), the rest DiSCUS defaults; 20 donors in x 220-300, 20
recipients in x 300-380, y 240-360, random angles, birth length, as the
reference code's surface runs (``reference/README.md``); transconjugants
donate.  400 min per run, as the reference surface runs (the paper gives no
duration).  Three arms on the same seeds (common random numbers: the arms
follow the same trajectory until a transconjugant's trial first succeeds in
one of them):

* ``paper``: as shipped;
* ``equal`` (mechanism control, ours): p_t1 = p_t2 = p_d = 0.001, so that
  transconjugants conjugate no more often than donors;
* ``no_donate`` (control, ours): transconjugants never donate
  (``transconjugants_donate = false``, the paper's DemoConjugation1).

Each conjugation event is recorded after its iteration (the new pilus: its
donor's role, the new transconjugant's contacts and its distance from the
nearest donor, centre to centre, lattice units).

Criteria (decided before the runs):

* 1a first transconjugant: the time (min) of the first conjugation event,
  ``paper`` arm.  PASS if the median over replicates lies in [112, 208] min
  (±30 % of the paper's 160 min; a replicate without one counts as later
  than the run).  Context: the reference code's own surface runs give median
  143 min (quartiles 89-190, 20 replicates).
* 1b "in the immediate neighbourhood": every conjugation event after a
  replicate's first, ``paper`` arm: does the new transconjugant touch a
  transconjugant when it is made (its donor is one, or a cell it touches
  after that iteration's physics step is one that existed before)?
  "Most probably": PASS if the pooled share is > 0.5 with one-sided
  replicate-bootstrap p < 0.05 (:func:`~..stats.share_above`).
* 1d who spreads the plasmid: the share of a replicate's conjugation events
  whose donor is a transconjugant.  PASS if it is higher in ``paper`` than
  in ``equal``: pooled share larger and one-sided Wilcoxon signed-rank p <
  0.05 over the paired replicates (:func:`~..stats.paired_greater`).  (In
  ``no_donate`` it is 0 by construction.)
* 1e directional spreading: at the end of the run, the mean distance of the
  living transconjugants from the nearest donor (how far the plasmid has
  travelled away from the donors).  PASS if ``paper`` > ``equal``: mean over
  replicates larger and paired one-sided Wilcoxon p < 0.05.  The
  ``no_donate`` arm is reported beside it.

Rows 1b and 1c of the previous suite (transconjugant-transconjugant contact
enrichment at the end of the run against label permutations) are gone:
transconjugant daughters alone make transconjugants cluster, so they passed
with ``transconjugants_donate = false`` too.  The enrichment is still
measured in every arm and printed in the notes, to show it.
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
from ...sim import DONOR, TRANSCONJUGANT, load_scene
from ...sim.simulator import Simulator
from ..registry import Evaluation, Experiment, Task, register, run_seconds, seeds, select
from ..report import format_p, format_times, mean_sd, pyplot, row, save_figure
from ..stats import (
    contact_enrichment,
    median_censored,
    nan_mean,
    paired_greater,
    pooled_enrichment,
    share_above,
    significant,
)

__all__ = ["Sizes", "FULL", "QUICK", "ARMS", "simulate", "tasks", "evaluate", "describe"]

SCENE = "plain"
FIGURE = "conjugation_dynamics.png"
#: Seconds for a run of so many simulated minutes on an idle 2-core machine.
REFERENCE_COST = (0.4, 400.0)
#: Minutes between the samples of the transconjugant curve (the figure).
SAMPLE_MINUTES = 5.0
#: The paper's first-transconjugant time and the accepted window, ±30 % (minutes).
PAPER_FIRST, WINDOW = 160.0, (112.0, 208.0)
#: The reference code's surface runs: median (quartiles) of the first time (minutes).
REFERENCE_FIRST = (143.0, 89.0, 190.0)
#: "Most probably": the share of new transconjugants next to one must exceed this.
NEIGHBOURHOOD_SHARE = 0.5
#: The arms: the scene as shipped, and the two controls (parameter overrides
#: filled in by :func:`arm_overrides`).
ARMS = ("paper", "equal", "no_donate")
ARM_TEXT = {"paper": "paper's probabilities", "equal": "control p_t1 = p_t2 = p_d",
            "no_donate": "control: transconjugants never donate"}
EXPERIMENT_TEXT = "conjugation dynamics (plain)"
SOURCE = "paper, Results: Conjugation dynamics (Fig. 2B/C)"


@dataclass(frozen=True)
class Sizes:
    """``replicates``: runs per arm (seeds ``seed_base + k``); ``minutes``: simulated
    minutes per run; ``n_permutations``: label permutations per replicate of the
    contact-enrichment note."""

    replicates: int = 40
    minutes: float = 400.0
    n_permutations: int = 999

    def __post_init__(self) -> None:
        integer("conjugation replicates", self.replicates, lo=1)
        number("conjugation minutes", self.minutes, lo=0, lo_open=True, unit="minutes")
        integer("conjugation n_permutations", self.n_permutations, lo=1)


FULL = Sizes()
QUICK = Sizes(replicates=8, n_permutations=199)


def arm_overrides(arm: str) -> dict[str, Any]:
    """The parameter overrides of ``arm`` (one of :data:`ARMS`) over the scene's own."""
    if arm == "paper":
        return {}
    if arm == "equal":
        p_d = load_scene(SCENE).build_parameters().p_d
        return {"p_t1": p_d, "p_t2": p_d}
    if arm == "no_donate":
        return {"transconjugants_donate": False}
    raise ValueError(f"conjugation arm={arm!r}: expected one of {', '.join(ARMS)}")


def _nearest_distance(xy: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Distance (lattice units) from each point of ``xy`` to the nearest of
    ``targets`` (inf without targets)."""
    if len(targets) == 0:
        return np.full(len(xy), math.inf)
    d = np.linalg.norm(xy[:, None, :] - targets[None, :, :], axis=2)
    return d.min(axis=1)


class _EventLog:
    """Per-iteration observer: every new pilus (a conjugation event) with its
    time, its donor's role, whether the new transconjugant touches an older
    transconjugant and its distance from the nearest donor."""

    def __init__(self) -> None:
        self.events: list[dict[str, float]] = []
        self._seen = 0

    def __call__(self, sim: Simulator) -> None:
        if sim.conjugations == self._seen:
            return
        self._seen = sim.conjugations
        new = sim.spring_cells[sim.spring_remaining == sim.params.c_time]
        cells, xy = sim.cells, sim.world.positions()
        mates = {int(m) for m in new[:, 1]}
        donors = xy[cells.role == DONOR]
        for donor_id, mate_id in new.tolist():
            d_row, m_row = sim.row_of_id[donor_id], sim.row_of_id[mate_id]
            donor_role = int(cells.role[d_row])
            old_t = [c for c in sim.world.touching_cells(m_row) if c not in mates
                     and cells.role[sim.row_of_id[c]] == TRANSCONJUGANT]
            self.events.append({
                "minutes": sim.minutes, "donor_role": donor_role,
                "next_to_t": bool(donor_role == TRANSCONJUGANT or old_t),
                "donor_distance": float(_nearest_distance(xy[m_row:m_row + 1], donors)[0])})


def simulate(arm: str, seed: int, minutes: float, n_permutations: int) -> dict[str, Any]:
    """One replicate of ``arm``: the conjugation events, the first-transconjugant
    time (minutes, NaN if none), the transconjugant curve, the final counts, the
    transconjugants' distances from the nearest donor at the end and the
    transconjugant-transconjugant contact enrichment (labels permuted among the
    living cells)."""
    spec = RunSpec(SCENE, arm_overrides(arm), seed=seed, minutes=minutes)
    sim = spec.simulator()
    log = _EventLog()
    t_series: list[float] = []
    tc_series: list[int] = []

    def sample(s: Simulator) -> None:
        t_series.append(s.minutes)
        tc_series.append(int(np.count_nonzero(s.cells.role == TRANSCONJUGANT)))

    run(sim, [Observer(log, iterations=1, at_start=False),
              Observer(sample, minutes=SAMPLE_MINUTES, at_start=False)],
        until=spec.end_iteration(sim))
    role, xy = sim.cells.role, sim.world.positions()
    t_lab = role == TRANSCONJUGANT
    ra, rb, _ = sim.world.contacts()
    rng = np.random.default_rng([seed, 8])
    first = log.events[0]["minutes"] if log.events else math.nan
    return {"arm": arm, "seed": seed, "first_t": first, "events": log.events,
            "counts": sim.counts(), "t_minutes": t_series, "transconjugants": tc_series,
            "t_donor_distance": _nearest_distance(xy[t_lab], xy[role == DONOR]).tolist(),
            "enrich_all": contact_enrichment(t_lab, ra, rb, rng, n_permutations)}


def tasks(sizes: Sizes, seed_base: int) -> list[Task]:
    """One task per arm and replicate, keyed ``(arm, seed)``."""
    return [Task((arm, s), simulate, dict(arm=arm, seed=s, minutes=sizes.minutes,
                                          n_permutations=sizes.n_permutations),
                 run_seconds(REFERENCE_COST, sizes.minutes))
            for arm in ARMS for s in seeds(seed_base, sizes.replicates)]


# --------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------
def _replicate(r: dict[str, Any]) -> dict[str, float]:
    """One replicate's numbers: events after the first and those next to a
    transconjugant, events and those by transconjugants, the mean distance of the
    final transconjugants from the nearest donor."""
    ev = r["events"]
    later = ev[1:]
    dist = np.asarray(r["t_donor_distance"], dtype=float)
    dist = dist[np.isfinite(dist)]
    return {"later": len(later), "next_to_t": sum(e["next_to_t"] for e in later),
            "events": len(ev), "by_t": sum(e["donor_role"] == TRANSCONJUGANT for e in ev),
            "share_by_t": (sum(e["donor_role"] == TRANSCONJUGANT for e in ev) / len(ev)
                           if ev else math.nan),
            "distance": float(dist.mean()) if len(dist) else math.nan,
            "n_t": r["counts"]["transconjugant"]}


def _measure(arms: dict[str, list[dict[str, Any]]], seed: int) -> dict[str, Any]:
    """The numbers the criteria judge, per arm, and the paired tests."""
    per = {a: [_replicate(r) for r in reps] for a, reps in arms.items()}

    def col(a: str, k: str) -> np.ndarray:
        return np.array([p[k] for p in per[a]], dtype=float)

    firsts = np.array([r["first_t"] for r in arms["paper"]], dtype=float)
    m: dict[str, Any] = {"per": per, "col": col, "firsts": firsts,
                         "median": median_censored(firsts), "seen": firsts[np.isfinite(firsts)]}
    m["near"] = {a: share_above(col(a, "next_to_t"), col(a, "later"), NEIGHBOURHOOD_SHARE,
                                np.random.default_rng([seed, 1])) for a in per}
    m["by_t"] = {a: col(a, "by_t").sum() / max(col(a, "events").sum(), 1) for a in per}
    m["dist"] = {a: nan_mean(col(a, "distance")) for a in per}
    m["test_by_t"] = paired_greater(col("paper", "share_by_t"), col("equal", "share_by_t"))
    m["test_dist"] = paired_greater(col("paper", "distance"), col("equal", "distance"))
    m["enrich"] = {a: pooled_enrichment([r["enrich_all"] for r in reps])
                   for a, reps in arms.items()}
    return m


def _draw(arms: dict[str, list[dict[str, Any]]], m: dict[str, Any], path: Path) -> None:
    """First-transconjugant histogram, transconjugant curves, the share of events
    by transconjugants and the final distances from the donors, per arm."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 4, figsize=(18, 4))
    ax, seen, med = axes[0], m["seen"], m["median"]
    if len(seen):
        ax.hist(seen, bins=min(20, max(5, len(seen) // 2)), color="tab:green", alpha=0.8,
                label=f"{len(seen)} of {len(m['firsts'])} replicates")
    ax.axvspan(*WINDOW, color="grey", alpha=0.15, label="criterion [112, 208] min")
    ax.axvline(PAPER_FIRST, color="k", ls="--", label="paper: 160 min")
    ax.axvline(REFERENCE_FIRST[0], color="tab:purple", ls=":", label="reference code: 143 min")
    if np.isfinite(med):
        ax.axvline(med, color="tab:red", label=f"median {med:.0f} min")
    ax.set(xlabel="time of the first transconjugant (min)", ylabel="replicates",
           title="plain: first transconjugant")
    ax.legend(fontsize=7)
    colours = dict(zip(ARMS, ("tab:green", "tab:blue", "tab:orange"), strict=True))
    for a, reps in arms.items():
        for k, r in enumerate(reps):
            axes[1].plot(r["t_minutes"], r["transconjugants"], color=colours[a], alpha=0.25,
                         lw=0.7, label=ARM_TEXT[a] if k == 0 else None)
    axes[1].set(xlabel="minutes", ylabel="transconjugants (living)", title="transconjugants")
    axes[1].legend(fontsize=7)
    for ax, key, ylab in ((axes[2], "share_by_t", "share of events by transconjugants"),
                          (axes[3], "distance", "mean T distance to nearest donor")):
        for k, a in enumerate(arms):
            y = m["col"](a, key)
            x = k + np.linspace(-0.2, 0.2, len(y))
            ax.plot(x, y, "o", ms=3, color=colours[a], alpha=0.7)
            ax.plot([k - 0.3, k + 0.3], [np.nanmean(y)] * 2, color="k")
        ax.set_xticks(range(len(arms)), [a for a in arms])
        ax.set(ylabel=ylab, title=ylab)
    fig.tight_layout()
    save_figure(fig, path)


def _rows(m: dict[str, Any], n: int) -> list[dict[str, Any]]:
    seen, med, near, rep = m["seen"], m["median"], m["near"], f"{n} x 3 arms"
    ok_first = bool(np.isfinite(med) and WINDOW[0] <= med <= WINDOW[1])
    ref = "reference code {:.0f} ({:.0f}-{:.0f})".format(*REFERENCE_FIRST)
    first_text = (f"median {med:.0f} min (quartiles {np.percentile(seen, 25):.0f}-"
                  f"{np.percentile(seen, 75):.0f}; {n - len(seen)} of {n} without one); {ref}"
                  if len(seen) else f"no transconjugant in {n} replicates; {ref}")
    pn, tb, td = near["paper"], m["test_by_t"], m["test_dist"]
    ok_near = bool(np.isfinite(pn["share"]) and pn["share"] > NEIGHBOURHOOD_SHARE
                   and significant(pn["p"]))
    ok_by_t = bool(m["by_t"]["paper"] > m["by_t"]["equal"] and significant(tb["p"]))
    ok_dist = bool(m["dist"]["paper"] > m["dist"]["equal"] and significant(td["p"]))
    return [
        row("1a", EXPERIMENT_TEXT, "After the first transconjugant appears (160 minutes)",
            first_text, "median first-transconjugant time in [112, 208] min (±30 % of 160)",
            ok_first, replicates=f"{n}", figure=FIGURE, source=SOURCE),
        row("1b", EXPERIMENT_TEXT, "the newly-formed transconjugants appear  -most probably - "
            "in the immediate neighbourhood", f"{pn['share']:.2f} of {pn['trials']:.0f} later "
            f"new transconjugants touch a transconjugant when made (controls: equal "
            f"{near['equal']['share']:.2f}, no-donate {near['no_donate']['share']:.2f})",
            "pooled share of new transconjugants (after a replicate's first) touching a "
            "transconjugant when made > 0.5, replicate-bootstrap p < 0.05",
            ok_near, pn["p"], f"{n}", FIGURE, SOURCE),
        row("1d", EXPERIMENT_TEXT, "the differential probabilities of conjugation of donors "
            "and transconjugants (higher in the latter) causes directional spreading of the "
            "DNA information", f"share of events by transconjugants: paper "
            f"{m['by_t']['paper']:.2f} vs equal-probability control {m['by_t']['equal']:.2f} "
            f"({tb['n_greater']:.0f} of {tb['n']:.0f} differing pairs higher)",
            "share of conjugation events made by transconjugants higher with the paper's "
            "p_t1, p_t2 than with p_t1 = p_t2 = p_d (same seeds): pooled, and paired "
            "Wilcoxon p < 0.05", ok_by_t, tb["p"], rep, FIGURE, SOURCE),
        row("1e", EXPERIMENT_TEXT, "the differential probabilities of conjugation of donors "
            "and transconjugants (higher in the latter) causes directional spreading of the "
            "DNA information", f"transconjugants' mean distance from the nearest donor at "
            f"the end: paper {m['dist']['paper']:.1f}, equal {m['dist']['equal']:.1f}, "
            f"no-donate {m['dist']['no_donate']:.1f} lattice units ({td['n_greater']:.0f} of "
            f"{td['n']:.0f} differing pairs paper > equal)",
            "mean distance of the final transconjugants from the nearest donor larger with "
            "the paper's probabilities than with p_t1 = p_t2 = p_d (same seeds): mean over "
            "replicates, and paired Wilcoxon p < 0.05", ok_dist, td["p"], rep, FIGURE, SOURCE),
    ]


def evaluate(sizes: Sizes, results: Mapping[tuple[Any, ...], Any], out: Path) -> Evaluation:
    """Rows 1a, 1b, 1d, 1e, the figure and the per-arm notes."""
    arms = {a: select(results, a) for a in ARMS}
    seed = min((k[-1] for k in results), default=0)
    m = _measure(arms, seed)
    _draw(arms, m, out / FIGURE)
    n = len(arms["paper"])
    counts = "; ".join(
        f"{a}: T {mean_sd(m['col'](a, 'n_t'), 1)}, events {m['col'](a, 'events').sum():.0f} "
        f"({m['by_t'][a]:.2f} by transconjugants), T-T contact enrichment "
        f"{m['enrich'][a]['ratio']:.2f} (p {format_p(m['enrich'][a]['p'])})" for a in ARMS)
    note = (f"**1. Conjugation dynamics.** First-transconjugant times (min), seeds in "
            f"order: {format_times(m['firsts'])}. At {sizes.minutes:g} min, per arm (mean ± sd "
            f"over replicates): {counts}. The enrichment of transconjugant-transconjugant "
            "contacts (labels permuted among the living cells; rows 1b/1c before) is "
            "printed for every arm: transconjugant daughters make it high in the controls "
            "as well, so it cannot tell the mechanisms apart.")
    return Evaluation(_rows(m, n), [note])


def describe(sizes: Sizes) -> str:
    """The parameter choices of a run with ``sizes``."""
    return (f"1. `plain`, {sizes.minutes:g} min (the reference surface runs' duration), "
            f"{sizes.replicates} replicates per arm; the paper's P. putida parameters "
            "(width 5, length 15, growth_speed 30, p_d 0.001, p_t1 0.02, p_t2 0.05, c_time "
            "450), the rest DiSCUS defaults; 4.5 iterations/min. Controls on the same seeds "
            "(ours): p_t1 = p_t2 = p_d, and transconjugants that never donate. Window of 1a: "
            "±30 % of the paper's 160 min. Contact enrichment (notes only): "
            f"{sizes.n_permutations} permutations per replicate.")


EXPERIMENT = register(Experiment(
    name="conjugation", number=1, ids=("1a", "1b", "1d", "1e"), full=FULL, quick=QUICK,
    tasks=tasks, evaluate=evaluate, describe=describe, claims=__doc__ or ""))
