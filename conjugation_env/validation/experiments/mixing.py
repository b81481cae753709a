"""4. Mixing and cell size (scene ``mixing``, paper Fig. 5; Y = T/(R+T) at 560 min,
"mixed" = shuffled at 420 min, 15 replicates per condition in the full run).

Claims (paper, Results: Effects of mixing):

* mixing: "The graph in Figure 5C shows the frequency after 560 minutes of
  untouched populations (not mixed, blue bars) and populations that have been
  manually mixed at 420 minutes (red bars)." and "The difference that the
  mixing produces is based on the isolation of the recipients in untouched
  populations." (the red bars are the higher ones);
* its mechanism: "After the population is completely “shuffled”
  (5B), the clusters are dissolved, and new pairs of
  donor-recipient can arise in the new topology.";
* size: "An interesting result from Figure 5C is the fact that the smaller the
  size of the cell, the higher results we observe for conjugation
  frequencies", bars labelled 1x3 and 1x2.

Set-up and where each choice comes from.  The reference code has no mixing
script; the chamber is known only from the text and the caption of Fig. 5.
Paper: D/R = 50 %, transconjugants do not donate, Y at 560 min, mixing at
420 min, 15 experiments per class, cells 1x3 and 1x2.  Ours: the closed
500 x 500 chamber, 10 donors and 20 recipients at random in its central
200 x 200, the shuffle (:meth:`Simulator.mix`; see ``mixing.toml``).  The
paper does not say what 1x3 and 1x2 measure, so both readings the model can
represent are run (ours): (A) µm at birth, lengths 30 and 20
(``mixing:1x3``, ``mixing:1x2``); (B) µm at division, birth lengths 15 and 10
(``mixing:1x3_div``, ``mixing:1x2_div``; 10 = 2*width is a cell round at
birth).  Two confounds of the size comparison are controlled (ours): the
model's own rule iterations per minute = length*growth_speed/real_Gt gives
the smaller cells fewer iterations (conjugation trials, physics steps) per
minute (9 vs 6 in A, 4.5 vs 3 in B), and the same placement region gives the
larger cells a denser start.  Each reading is run as shipped, with equal
iterations per minute (the smaller cells at growth_speed 45, same 100-min
doubling), with an equal starting area fraction (the ``_area`` variants: the
smaller cells' region scaled so that the initial cells cover the same share
of it), and with both.

Criteria (fixed before the runs; the paper gives no magnitudes, so each is a
direction with a one-sided test at alpha = 0.05):

* 4a/4b (A: 1x3, 1x2) and 4k/4l (B): mean Y mixed > mean Y untouched,
  one-sided Welch p < 0.05;
* 4c/4d (A, untouched / mixed) and 4m/4n (B): mean Y 1x2 > mean Y 1x3, Welch
  p < 0.05, as shipped; the controls, same criterion: S4e/S4f (A) and S4o/S4p
  (B) equal iterations per minute, S4g/S4h and S4q/S4r equal starting area
  fraction, S4i/S4j and S4s/S4t both;
* 4u (mechanism): in every as-shipped condition of both readings, the share of
  recipients touching a donor is higher one iteration after the mix than just
  before it, one-sided one-sample t-test on the paired differences p < 0.05.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...checks import integer, number
from ...runs import RunSpec, run
from ...sim.metrics import mixing_indices
from ...sim.params import rod_area
from ..registry import Evaluation, Experiment, Task, register, run_seconds, seeds, select
from ..report import format_p, mean_sd, pyplot, row, save_figure
from ..stats import mann_whitney_greater, mean_greater_than_zero, significant, welch_greater

__all__ = ["Sizes", "FULL", "QUICK", "READINGS", "CONTROLS", "EQUAL_IPM_GROWTH_SPEED",
           "control_group", "conditions", "simulate", "tasks", "evaluate", "describe"]

FIGURE = "mixing.png"
#: growth_speed that gives the smaller cells of a reading the larger cells'
#: iterations per minute (20*45 = 30*30, 10*45 = 15*30) with the same real_Gt.
EQUAL_IPM_GROWTH_SPEED = 45
#: Reading -> (label, larger cells' variant, smaller cells' variant, smaller
#: cells' equal-area variant).
READINGS = {"A": ("µm at birth (lengths 30, 20)", "1x3", "1x2", "1x2_area"),
            "B": ("µm at division (birth lengths 15, 10)", "1x3_div", "1x2_div",
                  "1x2_div_area")}
#: Control -> (label, equal area?, equal iterations per minute?).
CONTROLS = {"shipped": ("as shipped", False, False),
            "ipm": ("equal iterations per minute", False, True),
            "area": ("equal starting area fraction", True, False),
            "both": ("equal iterations per minute and area fraction", True, True)}
#: Row ids of the size claim: (reading, control) -> (untouched id, mixed id).
SIZE_IDS = {("A", "shipped"): ("4c", "4d"), ("A", "ipm"): ("S4e", "S4f"),
            ("A", "area"): ("S4g", "S4h"), ("A", "both"): ("S4i", "S4j"),
            ("B", "shipped"): ("4m", "4n"), ("B", "ipm"): ("S4o", "S4p"),
            ("B", "area"): ("S4q", "S4r"), ("B", "both"): ("S4s", "S4t")}
#: Row ids of the mixing claim: reading -> (larger cells' id, smaller cells' id).
MIX_IDS = {"A": ("4a", "4b"), "B": ("4k", "4l")}
MECHANISM_ID = "4u"
#: When the share of recipients touching a donor is read (minutes; the audit's time).
EARLY_MINUTES = 70.0
#: Seconds for a run of so many simulated minutes on a 2-core machine, by variant
#: (growth_speed 45 costs about 1.4x: 1.5x the iterations).
REFERENCE_COST = {"1x3": (1.3, 560.0), "1x2": (0.7, 560.0), "1x2_area": (0.6, 560.0),
                  "1x3_div": (0.55, 560.0), "1x2_div": (0.4, 560.0),
                  "1x2_div_area": (0.35, 560.0)}
PAPER = "paper, Results: Effects of mixing (Fig. 5C)"
SIZE_CLAIM = ("An interesting result from Figure 5C is the fact that the smaller the size of "
              "the cell, the higher results we observe for conjugation frequencies")
MIX_CLAIM = ("The graph in Figure 5C shows the frequency after 560 minutes of untouched "
             "populations (not mixed, blue bars) and populations that have been manually "
             "mixed at 420 minutes (red bars). The difference that the mixing produces is "
             "based on the isolation of the recipients in untouched populations.")
MECHANISM_CLAIM = ("After the population is completely “shuffled” (5B), the clusters are "
                   "dissolved, and new pairs of donor-recipient can arise in the new topology.")


@dataclass(frozen=True)
class Sizes:
    """``replicates``: runs per condition; ``minutes``: simulated minutes per run
    (Y is read at the end); ``mix_at``: the mixed runs' mixing time (minutes);
    ``supplementary``: also run the control conditions (rows S4e-S4t)."""

    replicates: int = 15
    minutes: float = 560.0
    mix_at: float = 420.0
    supplementary: bool = True

    def __post_init__(self) -> None:
        integer("mixing replicates", self.replicates, lo=1)
        number("mixing minutes", self.minutes, lo=0, lo_open=True, unit="minutes")
        number("mixing mix_at", self.mix_at, lo=0, hi=self.minutes, unit="minutes")
        if not isinstance(self.supplementary, bool):
            raise ValueError(f"mixing supplementary={self.supplementary!r}: expected "
                             "True or False")


FULL = Sizes()
QUICK = Sizes(replicates=2)

Group = tuple[str, "int | None"]  # (variant, growth_speed override)


def control_group(reading: str, control: str) -> Group:
    """The smaller cells' (variant, growth_speed override) of a reading under a control."""
    _, _, small, small_area = READINGS[reading]
    _, area, ipm = CONTROLS[control]
    return (small_area if area else small, EQUAL_IPM_GROWTH_SPEED if ipm else None)


def _controls(sizes: Sizes) -> list[str]:
    """The controls a run with ``sizes`` makes (all, or only "as shipped")."""
    return list(CONTROLS) if sizes.supplementary else ["shipped"]


def conditions(sizes: Sizes) -> list[Group]:
    """Every (variant, growth_speed override) group of a run with ``sizes``."""
    out: list[Group] = []
    for r, (_, large, _, _) in READINGS.items():
        out.append((large, None))
        out += [control_group(r, c) for c in _controls(sizes)]
    return out


def _start_area_fraction(sim: Any) -> float:
    """Area of the initial cells over the area of the (shared) placement region."""
    x0, y0, x1, y1 = sim.scene.populations[0].region
    lengths = sim.params.length + sim.cells.elongation
    area = rod_area(sim.params.width, lengths, sim.params.end_rounding)
    return float(area.sum() / ((x1 - x0) * (y1 - y0)))


def simulate(size: str, mixed: bool, seed: int, minutes: float, mix_at: float,
             growth_speed: int | None = None) -> dict[str, Any]:
    """One replicate of ``mixing:<size>``: Y at the end and just before the mixing
    time; the share of recipients touching a donor at :data:`EARLY_MINUTES`, just
    before the mixing time and (mixed runs) one iteration after it; the start's
    area fraction."""
    spec = RunSpec(f"mixing:{size}", {} if growth_speed is None else
                   {"growth_speed": growth_speed}, seed=seed, minutes=minutes,
                   mix_at=(mix_at,) if mixed else ())
    sim = spec.simulator()
    params = sim.params
    start_fraction = _start_area_fraction(sim)
    n = spec.end_iteration(sim)
    early = min(params.minutes_to_iterations(EARLY_MINUTES), n)
    at = params.minutes_to_iterations(mix_at)  # the mix's iteration (schedule_mix's rule)
    run(sim, until=early)
    touch_early = mixing_indices(sim)["recipients_touching_donor"]
    y_before = touch_before = touch_after = math.nan
    if early <= at < n:
        run(sim, until=at)
        y_before = sim.Y
        touch_before = mixing_indices(sim)["recipients_touching_donor"]
        run(sim, until=at + 1)
        touch_after = mixing_indices(sim)["recipients_touching_donor"]
    run(sim, until=n)
    return {"seed": seed, "size": size, "mixed": mixed, "growth_speed": params.growth_speed,
            "length": params.length, "iterations_per_minute": params.iterations_per_minute,
            "start_area_fraction": start_fraction, "Y": sim.Y, "Y_before_mix": y_before,
            "touching_donor_early": touch_early, "touching_donor_before_mix": touch_before,
            "touching_donor_after_mix": touch_after, "counts": sim.counts(),
            "last_mix": sim.last_mix}


def _cost(size: str, growth_speed: int | None) -> tuple[float, float]:
    seconds, minutes = REFERENCE_COST[size]
    return (seconds * (1.4 if growth_speed else 1.0), minutes)


def tasks(sizes: Sizes, seed_base: int) -> list[Task]:
    """One task per condition, mixed or not, and replicate, keyed
    ``(variant, growth_speed, mixed, seed)``."""
    return [Task((size, gs, mixed, s), simulate,
                 dict(size=size, mixed=mixed, seed=s, minutes=sizes.minutes,
                      mix_at=sizes.mix_at, growth_speed=gs),
                 run_seconds(_cost(size, gs), sizes.minutes))
            for size, gs in conditions(sizes) for mixed in (False, True)
            for s in seeds(seed_base, sizes.replicates)]


# --------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------
def _label(g: Group) -> str:
    return f"{g[0]}{'' if g[1] is None else f' gs{g[1]}'}"


def _draw(data: Mapping[tuple[str, int | None, bool], np.ndarray], sizes: Sizes,
          path: Path) -> None:
    """Y per condition, one panel per reading: bars (mean ± sd) and the replicates."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8), sharey=True)
    rng = np.random.default_rng(0)
    for ax, (r, (label, large, _, _)) in zip(axes, READINGS.items(), strict=True):
        mine = [(large, None)] + [control_group(r, c) for c in _controls(sizes)]
        for gi, g in enumerate(mine):
            for mi, (m, col) in enumerate(((False, "tab:blue"), (True, "tab:red"))):
                y = data[(*g, m)]
                x = gi + (mi - 0.5) * 0.38
                if len(y):
                    sd = y.std(ddof=1) if len(y) > 1 else 0.0
                    ax.bar(x, y.mean(), 0.36, yerr=sd, capsize=4, color=col, alpha=0.75,
                           label=("untouched" if not m else f"mixed at {sizes.mix_at:g} min")
                           if gi == 0 else None)
                    ax.plot(x + rng.uniform(-0.08, 0.08, len(y)), y, "k.", ms=3)
        ax.set_xticks(range(len(mine)), [_label(g).replace(" ", "\n") for g in mine],
                      fontsize=8)
        ax.set(title=f"reading {r}: {label}", xlabel="variant (gs45: equal iterations/min)")
        ax.legend(fontsize=8)
    axes[0].set_ylabel(f"Y = T/(R+T) at {sizes.minutes:g} min")
    fig.suptitle(f"manual mixing and cell size (Fig. 5C): mean ± sd, {sizes.replicates} "
                 "replicates each", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)


def _compare(rid: str, exp: str, claim: str, a: np.ndarray, b: np.ndarray, la: str, lb: str,
             replicates: str, source: str) -> dict[str, Any]:
    """Row ``rid``: mean(a) > mean(b) with one-sided Welch p < 0.05."""
    p = welch_greater(a, b)
    u = mann_whitney_greater(a, b)
    ok = bool(len(a) and len(b) and a.mean() > b.mean() and significant(p))
    return row(rid, exp, claim, f"{la} {mean_sd(a)} vs {lb} {mean_sd(b)} (Mann-Whitney p "
               f"{format_p(u)})", f"mean({la}) > mean({lb}), one-sided Welch p < 0.05", ok,
               p, replicates, FIGURE, source)


def _size_rows(data: Mapping[tuple[str, int | None, bool], np.ndarray], sizes: Sizes,
               reading: str) -> list[dict[str, Any]]:
    rep = f"{sizes.replicates} per condition"
    label, large, _, _ = READINGS[reading]
    rows = []
    for c in _controls(sizes):
        clabel = CONTROLS[c][0]
        g = control_group(reading, c)
        exp = (f"mixing, reading {reading} ({label}), {clabel}" if c == "shipped" else
               f"mixing, control: reading {reading} ({label}), {clabel}")
        source = PAPER if c == "shipped" else f"{PAPER}; the control condition is ours"
        for rid, m in zip(SIZE_IDS[(reading, c)], (False, True), strict=True):
            rows.append(_compare(rid, exp, SIZE_CLAIM + (" (mixed bars)" if m else
                                                         " (untouched bars)"),
                                 data[(*g, m)], data[(large, None, m)], _label(g), large, rep,
                                 source))
    return rows


def _mix_rows(data: Mapping[tuple[str, int | None, bool], np.ndarray], sizes: Sizes,
              reading: str) -> list[dict[str, Any]]:
    rep = f"{sizes.replicates} per condition"
    label, large, small, _ = READINGS[reading]
    exp = f"mixing, reading {reading} ({label}), as shipped"
    return [_compare(rid, exp, MIX_CLAIM + f" [{v}]", data[(v, None, True)],
                     data[(v, None, False)], "mixed", "untouched", rep, PAPER)
            for rid, v in zip(MIX_IDS[reading], (large, small), strict=True)]


def _mechanism_row(results: Mapping[tuple[Any, ...], Any], sizes: Sizes) -> dict[str, Any]:
    parts, ok = [], True
    worst = math.nan
    for _, large, small, _ in READINGS.values():
        for v in (large, small):
            runs = select(results, v, None, True)
            before = np.array([r["touching_donor_before_mix"] for r in runs])
            after = np.array([r["touching_donor_after_mix"] for r in runs])
            p = mean_greater_than_zero(after - before)
            good = bool(np.isfinite(after - before).any() and significant(p)
                        and np.nanmean(after - before) > 0)
            ok &= good
            worst = p if not np.isfinite(worst) or not np.isfinite(p) else max(worst, p)
            parts.append(f"{v} {np.nanmean(before):.3f} -> {np.nanmean(after):.3f} "
                         f"(p {format_p(p)})")
    return row(MECHANISM_ID, "mixing, both readings, as shipped", MECHANISM_CLAIM,
               "share of recipients touching a donor before -> after the mix: "
               + "; ".join(parts),
               "in each of 1x3, 1x2, 1x3_div, 1x2_div: mean share after > before, one-sided "
               "one-sample t-test on the paired differences p < 0.05", ok, worst,
               f"{sizes.replicates} per condition", FIGURE, PAPER)


def _condition_table(results: Mapping[tuple[Any, ...], Any],
                     data: Mapping[tuple[str, int | None, bool], np.ndarray],
                     sizes: Sizes) -> str:
    """The notes' table: every condition's set-up, Y and what holds."""
    lines = ["| reading | condition | variant | iterations/min | start area fraction | "
             "R touching D at 70 min | Y untouched | Y mixed | mixed > untouched p | "
             "1x2 > 1x3 p (untouched / mixed) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r, (_, large, _, _) in READINGS.items():
        controls = [("larger cells", (large, None))] + [
            (CONTROLS[c][0], control_group(r, c)) for c in _controls(sizes)]
        for clabel, g in controls:
            runs = select(results, *g, False)
            first = runs[0] if runs else {}
            u, m = data[(*g, False)], data[(*g, True)]
            vs = ("—" if g == (large, None) else
                  f"{format_p(welch_greater(u, data[(large, None, False)]))} / "
                  f"{format_p(welch_greater(m, data[(large, None, True)]))}")
            early = [x["touching_donor_early"] for x in runs]
            lines.append(f"| {r} | {clabel} | {_label(g)} | "
                         f"{first.get('iterations_per_minute', math.nan):g} | "
                         f"{first.get('start_area_fraction', math.nan):.3f} | "
                         f"{mean_sd(early)} | {mean_sd(u)} | {mean_sd(m)} | "
                         f"{format_p(welch_greater(m, u))} | {vs} |")
    return "\n".join(lines)


def evaluate(sizes: Sizes, results: Mapping[tuple[Any, ...], Any], out: Path) -> Evaluation:
    """Rows 4a-4u, the figure, and the table of every condition."""
    groups = conditions(sizes)
    data = {(s, g, m): np.array([v["Y"] for v in select(results, s, g, m)])
            for s, g in groups for m in (False, True)}
    _draw(data, sizes, out / FIGURE)
    rows = []
    for r in READINGS:
        rows += _mix_rows(data, sizes, r) + _size_rows(data, sizes, r)
    rows.append(_mechanism_row(results, sizes))
    order = {rid: k for k, rid in enumerate(EXPERIMENT_IDS)}
    rows.sort(key=lambda x: order[x["id"]])
    before = {g: [v["Y_before_mix"] for v in select(results, *g, True)] for g in groups}
    note = ("**4. Mixing and cell size.** Every condition (Y at "
            f"{sizes.minutes:g} min, mean ± sd over {sizes.replicates} replicates; p: one-sided "
            "Welch; the start area fraction is the initial cells' area over their placement "
            "region's; R touching D: share of recipients touching a donor):\n\n"
            + _condition_table(results, data, sizes)
            + f"\n\nY just before the mix at {sizes.mix_at:g} min in the mixed runs: "
            + "; ".join(f"{_label(g)} {mean_sd(v)}" for g, v in before.items()) + ".")
    return Evaluation(rows, [note])


def describe(sizes: Sizes) -> str:
    """The parameter choices of a run with ``sizes``."""
    return (f"4. `mixing` chamber, {sizes.minutes:g} min, mixed at {sizes.mix_at:g} min "
            f"(Simulator.mix), {sizes.replicates} replicates per condition. The paper does "
            "not say whether 1x3 and 1x2 are µm at birth or at division: reading A (at "
            "birth: `mixing:1x3`, `mixing:1x2`, lengths 30 and 20) and reading B (at "
            "division: `mixing:1x3_div`, `mixing:1x2_div`, birth lengths 15 and 10, the "
            "latter round at birth). Model subtlety: iterations per minute = "
            "length*growth_speed/real_Gt (9 vs 6 in A, 4.5 vs 3 in B), so a larger donor "
            "makes more conjugation trials per minute; and the same placement region gives "
            "larger cells a denser start. "
            + ("Controls (ours): the smaller cells at growth_speed "
               f"{EQUAL_IPM_GROWTH_SPEED} (equal iterations per minute, same 100-min "
               "doubling), in a region scaled to the same starting area fraction "
               "(`_area` variants), and both." if sizes.supplementary else
               "Controls not run."))


EXPERIMENT_IDS = ("4a", "4b", "4c", "4d", "S4e", "S4f", "S4g", "S4h", "S4i", "S4j",
                  "4k", "4l", "4m", "4n", "S4o", "S4p", "S4q", "S4r", "S4s", "S4t",
                  MECHANISM_ID)

EXPERIMENT = register(Experiment(
    name="mixing", number=4, ids=EXPERIMENT_IDS, full=FULL, quick=QUICK, tasks=tasks,
    evaluate=evaluate, describe=describe, claims=__doc__ or ""))
