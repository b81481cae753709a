"""5. Geometry (``pipe``, ``pipe_columns``, ``pipe_zigzag``: three strains, 600
min; ``traps:weak`` (flow 10) and ``traps:strong`` (flow 150): two traps,
three strains each, 600 min; samples every 5 min).

* 5a/5b inter-strain contact higher with columns / zig-zags than in the
  plain pipe: the time mean of ``interstrain_contacts`` (share of cell-cell
  contacts that join two strains,
  :func:`~conjugation_env.sim.metrics.mixing_indices`); Welch p < 0.05.
* 5c "in both experiments (unlike the plain pipe) the three strains are in
  contact at some point": the share of replicates in which the two outer
  strains (A and C, which start 300 units apart with B between them) ever
  touch is higher with columns and with zig-zags than in the plain pipe.
* 5d strong trap flow mixes the strains more than weak flow: the time mean
  of the within-trap inter-strain contact share (contacts between two cells
  whose centres lie in the same trap, the scene's regions ``trap_1`` and
  ``trap_2``; cells that left a trap for the main channel meet the other
  trap's strains there, which says nothing about mixing in a trap; the
  whole-population index is reported beside it); Welch p < 0.05.
* 5e weak flow can lose a strain: in at least one replicate, a strain with
  cells in a trap at the start has none in that trap (x within the trap's
  walls, y above the channel) at the end.  Strain counts per trap are
  listed in ``summary.md``.
* 5f strong flow avoids the loss ("we can avoid missing one strain"):
  fewer (replicate, trap) cases with a missing strain than with weak flow.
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
from ...sim.metrics import mixing_indices
from ...sim.scene import load_scene
from ...sim.simulator import Simulator
from ..registry import Evaluation, Experiment, Task, register, run_seconds, seeds, select
from ..report import band, mean_sd, pyplot, row, save_figure
from ..stats import cell_pairs, interstrain_share, significant, welch_greater

__all__ = ["Sizes", "FULL", "QUICK", "PIPES", "TRAP_FLOWS", "TRAPS", "simulate", "tasks",
           "evaluate", "describe"]

PIPES = ("pipe", "pipe_columns", "pipe_zigzag")
TRAP_FLOWS = ("weak", "strong")
#: The trap regions' names in ``traps.toml`` (its ``[regions]`` table).
TRAPS = ("trap_1", "trap_2")
FIGURE = "geometry.png"
#: Seconds for a run of so many simulated minutes on an idle 2-core machine.
REFERENCE_COST = {"pipe": (1.1, 600.0), "traps:weak": (1.8, 600.0),
                  "traps:strong": (2.5, 600.0)}
PIPE_TEXT = "geometry (pipe, pipe_columns, pipe_zigzag)"
TRAP_TEXT = "geometry (traps:weak, traps:strong)"


@dataclass(frozen=True)
class Sizes:
    """``pipe_replicates`` / ``trap_replicates``: runs per pipe scene / per trap flow;
    ``pipe_minutes`` / ``trap_minutes``: simulated minutes per run; ``sample``:
    minutes between samples."""

    pipe_replicates: int = 12
    trap_replicates: int = 12
    pipe_minutes: float = 600.0
    trap_minutes: float = 600.0
    sample: float = 5.0

    def __post_init__(self) -> None:
        for name in ("pipe_replicates", "trap_replicates"):
            integer(f"geometry {name}", getattr(self, name), lo=1)
        for name in ("pipe_minutes", "trap_minutes", "sample"):
            number(f"geometry {name}", getattr(self, name), lo=0, lo_open=True,
                   unit="minutes")


FULL = Sizes()
QUICK = Sizes(pipe_replicates=3, trap_replicates=3)


def _trap_labels(sim: Simulator) -> np.ndarray:
    """Per cell row: the index of the trap (in :data:`TRAPS`) holding its centre, or -1."""
    xy = sim.world.positions()
    lab = np.full(len(xy), -1, dtype=np.int64)
    for k, name in enumerate(TRAPS):
        x0, y0, x1, y1 = sim.scene.regions[name]
        inside = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
        lab[inside] = k
    return lab


def _trap_strain_counts(sim: Simulator) -> list[list[int]]:
    """Cells of each strain in each trap: ``[trap][strain]``."""
    lab = _trap_labels(sim)
    ns = len(sim.scene.strains)
    return [np.bincount(sim.cells.strain[lab == k], minlength=ns).astype(int).tolist()
            for k in range(len(TRAPS))]


def simulate(scene_name: str, seed: int, minutes: float, interval: float) -> dict[str, Any]:
    """One replicate: the inter-strain contact share every ``interval`` minutes (after
    the start), which strain pairs ever touched, and for the traps the within-trap
    share and the strain counts per trap at the start and the end."""
    spec = RunSpec(scene_name, seed=seed, minutes=minutes)
    sim = spec.simulator()
    traps = scene_name.startswith("traps")
    ns = len(sim.scene.strains)
    ever = np.zeros((ns, ns), dtype=bool)
    t_series: list[float] = []
    inter: list[float] = []
    in_trap: list[float] = []
    start = _trap_strain_counts(sim) if traps else None

    def sample(s: Simulator) -> None:
        ra, rb, _ = s.world.contacts()
        t_series.append(s.minutes)
        inter.append(mixing_indices(s, ra, rb)["interstrain_contacts"])
        a, b = cell_pairs(ra, rb)
        strain = s.cells.strain
        ever[strain[a], strain[b]] = True
        ever[strain[b], strain[a]] = True
        if traps:
            in_trap.append(interstrain_share(strain, ra, rb, _trap_labels(s)))

    run(sim, [Observer(sample, minutes=interval, at_start=False)], until=spec.end_iteration(sim))
    out = {"seed": seed, "scene": scene_name, "strains": list(sim.scene.strains),
           "minutes": np.asarray(t_series), "interstrain": np.asarray(inter),
           "ever": ever, "counts": sim.counts()}
    if traps:
        out.update(in_trap=np.asarray(in_trap), trap_start=start,
                   trap_end=_trap_strain_counts(sim))
    return out


def tasks(sizes: Sizes, seed_base: int) -> list[Task]:
    """One task per scene and replicate, keyed ``(scene, seed)``."""
    pipes = [Task((name, s), simulate, dict(scene_name=name, seed=s, minutes=sizes.pipe_minutes,
                                            interval=sizes.sample),
                  run_seconds(REFERENCE_COST["pipe"], sizes.pipe_minutes))
             for name in PIPES for s in seeds(seed_base, sizes.pipe_replicates)]
    traps = [Task((f"traps:{f}", s), simulate,
                  dict(scene_name=f"traps:{f}", seed=s, minutes=sizes.trap_minutes,
                       interval=sizes.sample),
                  run_seconds(REFERENCE_COST[f"traps:{f}"], sizes.trap_minutes))
             for f in TRAP_FLOWS for s in seeds(seed_base, sizes.trap_replicates)]
    return pipes + traps


# --------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------
def _ac_share(reps: list[dict[str, Any]]) -> float:
    """Share of replicates in which strains A and C ever touched."""
    if not reps:
        return math.nan
    strains = reps[0]["strains"]
    a, c = strains.index("A"), strains.index("C")
    return float(np.mean([r["ever"][a, c] for r in reps]))


def _losses(reps: list[dict[str, Any]], flow: str) -> tuple[list[str], list[str]]:
    """The (replicate, trap) cases with a lost strain, and a table line per case."""
    lost, lines = [], []
    for r in reps:
        for k, (s0, s1) in enumerate(zip(r["trap_start"], r["trap_end"], strict=True)):
            present = [j for j, c in enumerate(s0) if c > 0]
            gone = [r["strains"][j] for j in present if s1[j] == 0]
            if gone:
                lost.append(f"seed {r['seed']} trap {k + 1}: {', '.join(gone)}")
            lines.append(f"| {flow} | {r['seed']} | {k + 1} | " + ", ".join(
                f"{r['strains'][j]} {s0[j]}->{s1[j]}" for j in present) + " |")
    return lost, lines


def _measure(runs: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """Time-mean inter-strain shares, A-C contact shares and the lost strains."""
    losses: dict[str, list[str]] = {}
    count_lines: list[str] = []
    for f in TRAP_FLOWS:
        losses[f], lines = _losses(runs[f"traps:{f}"], f)
        count_lines += lines
    return {
        "mean_ic": {name: np.array([np.nanmean(r["interstrain"]) for r in reps])
                    for name, reps in runs.items()},
        "trap_ic": {f: np.array([np.nanmean(r["in_trap"]) if np.isfinite(r["in_trap"]).any()
                                 else math.nan for r in runs[f"traps:{f}"]])
                    for f in TRAP_FLOWS},
        "ac": {name: _ac_share(runs[name]) for name in PIPES},
        "losses": losses, "loss_count": {f: len(v) for f, v in losses.items()},
        "count_lines": count_lines}


def _bars(ax: Any, names: list[str], values: list[np.ndarray], title: str, ylabel: str,
          rng: np.random.Generator) -> None:
    """Bars (mean ± sd) of each group's finite values, with the values as dots."""
    for i, v in enumerate(values):
        v = v[np.isfinite(v)]
        if len(v):
            ax.bar(i, v.mean(), 0.6, yerr=v.std(ddof=1) if len(v) > 1 else 0, capsize=4,
                   alpha=0.75)
            ax.plot(i + rng.uniform(-0.1, 0.1, len(v)), v, "k.", ms=3)
    ax.set_xticks(range(len(names)), names)
    ax.set(title=title, ylabel=ylabel)


def _draw_series(ax: Any, runs: dict[str, list[dict[str, Any]]]) -> None:
    """Inter-strain contact share over time: pipes, and within the traps."""
    for name in PIPES:
        if runs[name]:
            band(ax, runs[name][0]["minutes"], [r["interstrain"] for r in runs[name]], name)
    for f in TRAP_FLOWS:
        if runs[f"traps:{f}"]:
            band(ax, runs[f"traps:{f}"][0]["minutes"],
                 [r["in_trap"] for r in runs[f"traps:{f}"]], f"traps:{f} (within trap)")
    ax.set(xlabel="minutes", ylabel="inter-strain contact share",
           title="inter-strain contacts over time (mean ± sd)")
    ax.legend(fontsize=8)


def _draw(runs: dict[str, list[dict[str, Any]]], m: dict[str, Any], sizes: Sizes,
          path: Path) -> None:
    """Pipes' and traps' contact shares, their time series, the smallest trap counts."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    rng = np.random.default_rng(0)
    mean_ic, trap_ic = m["mean_ic"], m["trap_ic"]
    _bars(axes[0, 0], list(PIPES), [mean_ic[p] for p in PIPES],
          "pipes: time-mean inter-strain contact share", "share of contacts between strains",
          rng)
    _draw_series(axes[0, 1], runs)
    _bars(axes[1, 0], [f"traps:{f}\nwithin traps" for f in TRAP_FLOWS]
          + [f"traps:{f}\nall cells" for f in TRAP_FLOWS],
          [trap_ic[f] for f in TRAP_FLOWS] + [mean_ic[f"traps:{f}"] for f in TRAP_FLOWS],
          "traps: time-mean inter-strain contact share", "share of contacts between strains",
          rng)
    ax = axes[1, 1]
    for i, f in enumerate(TRAP_FLOWS):
        mins = [min(s1[j] for j, c in enumerate(s0) if c > 0)
                for r in runs[f"traps:{f}"]
                for s0, s1 in zip(r["trap_start"], r["trap_end"], strict=True)]
        ax.plot(i + rng.uniform(-0.15, 0.15, len(mins)), mins, "o", ms=4)
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xticks(range(len(TRAP_FLOWS)), [f"traps:{f}" for f in TRAP_FLOWS])
    ax.set(title=f"smallest strain count in a trap at {sizes.trap_minutes:g} min "
                 "(0 = a strain lost)", ylabel="cells")
    fig.tight_layout()
    save_figure(fig, path)


def _notes(m: dict[str, Any]) -> list[str]:
    notes = ["**5. Geometry.** Time-mean inter-strain contact share: " + "; ".join(
        f"{nm} {mean_sd(v)}" for nm, v in m["mean_ic"].items()) + "; within traps: " + "; ".join(
        f"{f} {mean_sd(v)}" for f, v in m["trap_ic"].items()) + ". Replicates where strains "
        "A and C ever touched: " + ", ".join(f"{nm} {v:.0%}" for nm, v in m["ac"].items())
        + ". Lost strains: " + "; ".join(f"{f}: {', '.join(v) if v else 'none'}"
                                         for f, v in m["losses"].items()) + "."]
    if m["count_lines"]:
        notes.append("Strain counts per trap (start -> end):\n\n| flow | seed | trap | "
                     "strains |\n|---|---|---|---|\n" + "\n".join(m["count_lines"]))
    return notes


def _higher(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(len(a) and len(b) and np.nanmean(a) > np.nanmean(b))


def _pipe_rows(m: dict[str, Any], sizes: Sizes) -> list[dict[str, Any]]:
    mean_ic, ac, rep = m["mean_ic"], m["ac"], f"{sizes.pipe_replicates} per scene"
    rows = []
    for rid, name, label, walls in (("5a", "pipe_columns", "columns", "columns"),
                                    ("5b", "pipe_zigzag", "zig-zag", "zig-zag walls")):
        p = welch_greater(mean_ic[name], mean_ic["pipe"])
        rows.append(row(rid, PIPE_TEXT, f"{walls} raise inter-strain contact",
                        f"{label} {mean_sd(mean_ic[name])} vs pipe {mean_sd(mean_ic['pipe'])}",
                        f"time-mean interstrain_contacts: {label} > pipe, one-sided Welch "
                        "p < 0.05", _higher(mean_ic[name], mean_ic["pipe"]) and significant(p),
                        p, rep, FIGURE))
    rows.append(row("5c", PIPE_TEXT, "with columns and zig-zags (unlike the plain pipe) all "
                    "three strains are in contact at some point", ", ".join(
                        f"{nm} {v:.0%}" for nm, v in ac.items()) + " of replicates with an A-C "
                    "contact", "share of replicates with any A-C contact: columns > pipe and "
                    "zig-zag > pipe", bool(ac["pipe_columns"] > ac["pipe"]
                                           and ac["pipe_zigzag"] > ac["pipe"]),
                    replicates=rep, figure=FIGURE))
    return rows


def _trap_rows(m: dict[str, Any], sizes: Sizes, n_weak: int) -> list[dict[str, Any]]:
    mean_ic, trap_ic, lost = m["mean_ic"], m["trap_ic"], m["loss_count"]
    rep = f"{sizes.trap_replicates} per flow"
    p = welch_greater(trap_ic["strong"], trap_ic["weak"])
    return [
        row("5d", TRAP_TEXT, "strong flow (turbulence) mixes the strains in the traps more "
            "than weak flow", f"within-trap share strong {mean_sd(trap_ic['strong'])} vs weak "
            f"{mean_sd(trap_ic['weak'])} (all cells: strong {mean_sd(mean_ic['traps:strong'])} "
            f"vs weak {mean_sd(mean_ic['traps:weak'])})", "time-mean within-trap inter-strain "
            "contact share: strong > weak, one-sided Welch p < 0.05",
            _higher(trap_ic["strong"], trap_ic["weak"]) and significant(p), p, rep, FIGURE),
        row("5e", TRAP_TEXT, "with weak flow a strain can go missing from a trap",
            f"weak: {lost['weak']} of {2 * n_weak} (replicate, trap) with a lost strain",
            "in >= 1 replicate a strain present in a trap at the start is absent from it at "
            "the end (weak flow)", lost["weak"] >= 1, replicates=rep, figure=FIGURE),
        row("5f", TRAP_TEXT, "strong flow avoids losing a strain",
            f"strong: {lost['strong']} vs weak: {lost['weak']} (replicate, trap) with a lost "
            "strain", "fewer (replicate, trap) losses with strong than with weak flow",
            lost["strong"] < lost["weak"], replicates=rep, figure=FIGURE),
    ]


def evaluate(sizes: Sizes, results: Mapping[tuple[Any, ...], Any], out: Path) -> Evaluation:
    """Rows 5a-5f, the figure, the measures and the strain counts per trap."""
    runs = {name: select(results, name)
            for name in (*PIPES, *(f"traps:{f}" for f in TRAP_FLOWS))}
    m = _measure(runs)
    _draw(runs, m, sizes, out / FIGURE)
    rows = _pipe_rows(m, sizes) + _trap_rows(m, sizes, len(runs["traps:weak"]))
    return Evaluation(rows, _notes(m))


def describe(sizes: Sizes) -> str:
    """The parameter choices of a run with ``sizes``."""
    regions = [load_scene("traps").regions[name] for name in TRAPS]
    xs = " and ".join(f"{x0:g}-{x1:g}" for x0, _, x1, _ in regions)
    return (f"5. pipes {sizes.pipe_minutes:g} min and traps {sizes.trap_minutes:g} min, "
            f"{sizes.pipe_replicates} / {sizes.trap_replicates} replicates, samples every "
            f"{sizes.sample:g} min; trap regions x {xs}, y >= "
            f"{min(r[1] for r in regions):g} (from traps.toml). The traps' mixing index "
            "counts contacts within one trap (cells that leave a trap meet the other trap's "
            "strains in the main channel); the "
            "whole-population index is reported beside it.")


EXPERIMENT = register(Experiment(
    name="geometry", number=5, ids=("5a", "5b", "5c", "5d", "5e", "5f"), full=FULL,
    quick=QUICK, tasks=tasks, evaluate=evaluate, describe=describe, claims=__doc__ or ""))
