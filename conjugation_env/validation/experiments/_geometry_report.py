"""The geometry experiment's figure and measurement notes (:mod:`.geometry`).

Pure functions of the measures that :func:`.geometry.evaluate` computes: they
draw ``geometry.png`` and write the notes of ``summary.md`` (the leading
underscore keeps this module out of the experiment registry's imports).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..report import band, format_times, mean_sd, pyplot, save_figure

__all__ = ["draw", "notes"]


def _bars(ax: Any, names: Sequence[str], values: Sequence[np.ndarray], title: str,
          ylabel: str, rng: np.random.Generator) -> None:
    """Bars (mean ± sd) of each group's finite values, with the values as dots."""
    for i, v in enumerate(values):
        v = np.asarray(v, dtype=float)
        v = v[np.isfinite(v)]
        if len(v):
            ax.bar(i, v.mean(), 0.6, yerr=v.std(ddof=1) if len(v) > 1 else 0, capsize=4,
                   alpha=0.75)
            ax.plot(i + rng.uniform(-0.1, 0.1, len(v)), v, "k.", ms=3)
    ax.set_xticks(range(len(names)), names, fontsize=7)
    ax.set(title=title, ylabel=ylabel)
    ax.title.set_fontsize(9)


def _trap_label(name: str) -> str:
    return name.replace("traps:", "").replace("_", "\n")


def draw(runs: Mapping[str, list[dict[str, Any]]], m: Mapping[str, Any], sizes: Any,
         path: Path, pipes: Sequence[str], placements: Mapping[str, tuple[str, str]]) -> None:
    """Pipes: flow-phase inter-strain share, its time series, transverse motion;
    traps: within-trap share, turning angle, the smallest strain count per trap."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(15, 8))
    rng = np.random.default_rng(0)
    traps = [f"traps:{v}" for pair in placements.values() for v in pair]
    _bars(axes[0, 0], pipes, [m["flow_ic"][p] for p in pipes],
          "pipes: flow-phase inter-strain contact share", "share of contacts between strains",
          rng)
    ax = axes[0, 1]
    for name in pipes:
        if runs[name]:
            band(ax, runs[name][0]["minutes"], [r["interstrain"] for r in runs[name]], name)
    ax.set(xlabel="minutes", ylabel="inter-strain contact share",
           title="pipes: inter-strain contacts over time (mean ± sd)")
    ax.title.set_fontsize(9)
    ax.legend(fontsize=8)
    _bars(axes[0, 2], pipes, [m["flow_tr"][p] for p in pipes],
          "pipes: flow-phase transverse share of motion", "mean |sin| of 5-min displacement",
          rng)
    _bars(axes[1, 0], [_trap_label(t) for t in traps], [m["trap_ic"][t] for t in traps],
          "traps: within-trap inter-strain contact share", "share of contacts between strains",
          rng)
    _bars(axes[1, 1], [_trap_label(t) for t in traps], [m["turning"][t] for t in traps],
          "traps: turning angle of trap cells", "degrees per 5 min", rng)
    ax = axes[1, 2]
    for i, name in enumerate(traps):
        mins = [min(s1[j] for j, c in enumerate(s0) if c > 0)
                for r in runs[name]
                for s0, s1 in zip(r["trap_start"], r["trap_end"], strict=True)]
        ax.plot(i + rng.uniform(-0.15, 0.15, len(mins)), mins, "o", ms=4)
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xticks(range(len(traps)), [_trap_label(t) for t in traps], fontsize=7)
    ax.set(title=f"smallest strain count in a trap at {sizes.trap_minutes:g} min "
                 "(0 = a strain lost)", ylabel="cells")
    ax.title.set_fontsize(9)
    fig.tight_layout()
    save_figure(fig, path)


def notes(m: Mapping[str, Any], pipes: Sequence[str], traps: Sequence[str]) -> list[str]:
    """The measurement notes: pipes' and traps' measures, then the strain counts."""
    pipe_lines = []
    for p in pipes:
        pipe_lines.append(
            f"{p}: first washed-out cell at {format_times(m['t_flow'][p])} min; flow-phase "
            f"inter-strain share {mean_sd(m['flow_ic'][p])} (whole run "
            f"{mean_sd(m['run_ic'][p])}); transverse share {mean_sd(m['flow_tr'][p])}; "
            f"moving away from the centre {mean_sd(m['flow_out'][p])}; all three strains "
            f"in contact at some sample in {sum(m['all3'][p])}/{len(m['all3'][p])}")
    trap_lines = [f"{t}: within-trap share {mean_sd(m['trap_ic'][t])}; turning "
                  f"{mean_sd(m['turning'][t], 1)} degrees; lost strains: "
                  + (", ".join(m["losses"][t]) or "none") for t in traps]
    out = ["**5. Geometry.** Pipes: " + "; ".join(pipe_lines) + ". Traps: "
           + "; ".join(trap_lines) + "."]
    if m["count_lines"]:
        out.append("Strain counts per trap (start -> end):\n\n| scene | seed | trap | "
                   "strains |\n|---|---|---|---|\n" + "\n".join(m["count_lines"]))
    return out
