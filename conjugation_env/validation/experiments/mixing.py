"""4. Mixing (``mixing:1x3``, ``mixing:1x2``, Fig. 5C: closed chamber, D/R =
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
from ..registry import Evaluation, Experiment, Task, register, run_seconds, seeds, select
from ..report import format_p, mean_sd, pyplot, row, save_figure
from ..stats import mann_whitney_greater, significant, welch_greater

__all__ = ["Sizes", "FULL", "QUICK", "SUPPLEMENTARY_GROWTH_SPEED", "simulate", "tasks",
           "evaluate", "describe"]

FIGURE = "mixing.png"
#: Supplementary condition: 1x2 cells with 9 iterations per minute.
SUPPLEMENTARY_GROWTH_SPEED = 45
#: Seconds for a run of so many simulated minutes on an idle 2-core machine, by
#: (size, growth_speed override).
REFERENCE_COST = {("1x3", None): (2.2, 560.0), ("1x2", None): (1.3, 560.0),
                  ("1x2", SUPPLEMENTARY_GROWTH_SPEED): (1.8, 560.0)}
EXPERIMENT_TEXT = "mixing (mixing:1x3, mixing:1x2)"


@dataclass(frozen=True)
class Sizes:
    """``replicates``: runs per condition; ``minutes``: simulated minutes per run
    (Y is read at the end); ``mix_at``: the mixed runs' mixing time (minutes);
    ``supplementary``: also run the 1x2 condition at growth_speed 45 (S4e/S4f)."""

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
QUICK = Sizes(replicates=4)


def conditions(sizes: Sizes) -> list[tuple[str, int | None]]:
    """The (size, growth_speed override) groups of a run with ``sizes``."""
    groups: list[tuple[str, int | None]] = [("1x3", None), ("1x2", None)]
    if sizes.supplementary:
        groups.append(("1x2", SUPPLEMENTARY_GROWTH_SPEED))
    return groups


def simulate(size: str, mixed: bool, seed: int, minutes: float, mix_at: float,
             growth_speed: int | None = None) -> dict[str, Any]:
    """One replicate of ``mixing:<size>``: Y at the end, and Y at the mixing time
    (just before the mix in a mixed run)."""
    spec = RunSpec(f"mixing:{size}", {} if growth_speed is None else
                   {"growth_speed": growth_speed}, seed=seed, minutes=minutes,
                   mix_at=(mix_at,) if mixed else ())
    sim = spec.simulator()
    params = sim.params
    n = spec.end_iteration(sim)
    at = params.minutes_to_iterations(mix_at)  # the mix's iteration (schedule_mix's rule)
    y_before = math.nan
    if at < n:
        run(sim, until=at)
        y_before = sim.Y
    run(sim, until=n)
    return {"seed": seed, "size": size, "mixed": mixed, "growth_speed": params.growth_speed,
            "iterations_per_minute": params.iterations_per_minute, "Y": sim.Y,
            "Y_before_mix": y_before, "counts": sim.counts(), "last_mix": sim.last_mix}


def tasks(sizes: Sizes, seed_base: int) -> list[Task]:
    """One task per condition, mixed or not, and replicate, keyed
    ``(size, growth_speed, mixed, seed)``."""
    return [Task((size, gs, mixed, s), simulate,
                 dict(size=size, mixed=mixed, seed=s, minutes=sizes.minutes,
                      mix_at=sizes.mix_at, growth_speed=gs),
                 run_seconds(REFERENCE_COST[(size, gs)], sizes.minutes))
            for size, gs in conditions(sizes) for mixed in (False, True)
            for s in seeds(seed_base, sizes.replicates)]


# --------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------
def _draw(data: dict[tuple[str, int | None, bool], np.ndarray], sizes: Sizes,
          path: Path) -> None:
    """Y per condition: bars (mean ± sd) and the replicates."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    labels = []
    rng = np.random.default_rng(0)
    groups = conditions(sizes)
    for gi, (s, g) in enumerate(groups):
        labels.append(s if g is None else f"{s}\ngrowth_speed {g}\n(supplementary)")
        for mi, (m, col) in enumerate(((False, "tab:blue"), (True, "tab:red"))):
            y = data[(s, g, m)]
            x = gi + (mi - 0.5) * 0.38
            if len(y):
                sd = y.std(ddof=1) if len(y) > 1 else 0.0
                ax.bar(x, y.mean(), 0.36, yerr=sd, capsize=4, color=col, alpha=0.75,
                       hatch="//" if g else None,
                       label=("untouched" if not m else f"mixed at {sizes.mix_at:g} min")
                       if gi == 0 else None)
                ax.plot(x + rng.uniform(-0.08, 0.08, len(y)), y, "k.", ms=3)
    ax.set_xticks(range(len(groups)), labels)
    ax.set(ylabel=f"Y = T/(R+T) at {sizes.minutes:g} min",
           title=f"manual mixing (Fig. 5C): mean ± sd, {sizes.replicates} replicates each")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def _compare(rid: str, exp: str, claim: str, a: np.ndarray, b: np.ndarray, la: str, lb: str,
             replicates: str) -> dict[str, Any]:
    """Row ``rid``: mean(a) > mean(b) with one-sided Welch p < 0.05."""
    p = welch_greater(a, b)
    u = mann_whitney_greater(a, b)
    ok = bool(len(a) and len(b) and a.mean() > b.mean() and significant(p))
    return row(rid, exp, claim, f"{la} {mean_sd(a)} vs {lb} {mean_sd(b)} (Mann-Whitney p "
               f"{format_p(u)})", f"mean({la}) > mean({lb}), one-sided Welch p < 0.05", ok,
               p, replicates, FIGURE)


def _rows(data: dict[tuple[str, int | None, bool], np.ndarray], sizes: Sizes
          ) -> list[dict[str, Any]]:
    rep, exp = f"{sizes.replicates} per condition", EXPERIMENT_TEXT
    rows = [
        _compare("4a", exp, "mixing at 420 min raises Y (1x3)", data[("1x3", None, True)],
                 data[("1x3", None, False)], "mixed", "untouched", rep),
        _compare("4b", exp, "mixing at 420 min raises Y (1x2)", data[("1x2", None, True)],
                 data[("1x2", None, False)], "mixed", "untouched", rep),
        _compare("4c", exp, "smaller cells (1x2) give higher Y than 1x3 (untouched)",
                 data[("1x2", None, False)], data[("1x3", None, False)], "1x2", "1x3", rep),
        _compare("4d", exp, "smaller cells (1x2) give higher Y than 1x3 (mixed)",
                 data[("1x2", None, True)], data[("1x3", None, True)], "1x2", "1x3", rep),
    ]
    if sizes.supplementary:
        g = SUPPLEMENTARY_GROWTH_SPEED
        sup = f"mixing, supplementary: 1x2 with growth_speed {g} (9 iterations/min like 1x3)"
        rows += [
            _compare("S4e", sup, "smaller cells give higher Y (untouched), equal iterations "
                     "per minute", data[("1x2", g, False)], data[("1x3", None, False)],
                     "1x2", "1x3", rep),
            _compare("S4f", sup, "smaller cells give higher Y (mixed), equal iterations per "
                     "minute", data[("1x2", g, True)], data[("1x3", None, True)], "1x2", "1x3",
                     rep),
        ]
    return rows


def _label(s: str, g: int | None) -> str:
    return f"{s}{'' if g is None else f'/gs{g}'}"


def evaluate(sizes: Sizes, results: Mapping[tuple[Any, ...], Any], out: Path) -> Evaluation:
    """Rows 4a-4d (and S4e/S4f), the figure, iterations per minute and Y before the mix."""
    groups = conditions(sizes)
    data = {(s, g, m): np.array([v["Y"] for v in select(results, s, g, m)])
            for s, g in groups for m in (False, True)}
    _draw(data, sizes, out / FIGURE)
    ipm = {(k[0], k[1]): v["iterations_per_minute"] for k, v in results.items()}
    before = {(s, g): [v["Y_before_mix"] for v in select(results, s, g, True)]
              for s, g in groups}
    note = ("**4. Mixing.** Iterations per minute: " + ", ".join(
        f"{s}{'' if g is None else f' (growth_speed {g})'} {ipm.get((s, g), math.nan):g}"
        for s, g in groups) + ". Y (mean ± sd): " + "; ".join(
        f"{_label(s, g)} {'mixed' if m else 'untouched'} {mean_sd(v)}"
        for (s, g, m), v in data.items()) + f". Y just before the mix at "
        f"{sizes.mix_at:g} min in the mixed runs: " + "; ".join(
            f"{_label(s, g)} {mean_sd(v)}" for (s, g), v in before.items()) + ".")
    return Evaluation(_rows(data, sizes), [note])


def describe(sizes: Sizes) -> str:
    """The parameter choices of a run with ``sizes``."""
    return (f"4. `mixing:1x3` / `mixing:1x2`, {sizes.minutes:g} min, mixed at "
            f"{sizes.mix_at:g} min (Simulator.mix, as the shipped _mixed variants), "
            f"{sizes.replicates} replicates per condition. Model subtlety: iterations per "
            "minute = length*growth_speed/real_Gt, 9 for 1x3 and 6 for 1x2, so a 1x3 donor "
            "makes 1.5x more conjugation trials (and physics steps) per minute; rows S4e/S4f "
            f"repeat the size comparison with 1x2 at growth_speed {SUPPLEMENTARY_GROWTH_SPEED} "
            "(9 iterations/min, same 100-min doubling).")


EXPERIMENT = register(Experiment(
    name="mixing", number=4, ids=("4a", "4b", "4c", "4d", "S4e", "S4f"), full=FULL,
    quick=QUICK, tasks=tasks, evaluate=evaluate, describe=describe, claims=__doc__ or ""))
