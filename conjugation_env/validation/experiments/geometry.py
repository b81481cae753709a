"""5. Geometry: pipes with three strains (``pipe``, ``pipe_columns``, ``pipe_zigzag``,
paper Fig. 4A-C; 1500 min) and two side traps with three strains each under a
weak and a strong main-channel flow (``traps:weak`` / ``traps:strong``, strains
side by side, and ``traps:weak_stacked`` / ``traps:strong_stacked``, strains at
three depths; Fig. 4D-F; 600 min); samples every 5 min.

Claims (paper, Results: Effects of mixing):

* pipes: "As the cells are washed out at the edges of the channel, all of them
  travel (they only have passive movement while being pushed) at variable
  speed from centre to left or from centre to right. This causes the cells to
  have the same direction (see vector field), which in turn makes mixing more
  difficult."; "As a result, the cells show different directionality (see
  vector fields) and the strains have a higher probability of being mixed.";
  "In both experiments (unlike 4(A)), the three strains are in contact at some
  point."
* traps: "We see how turbulence helps the cells to get mixed, thanks to the
  constant change of direction they display"; "Furthermore, we can avoid
  missing one strain, as happens with the yellow cells in 4D".

Set-ups and where each choice comes from: the reference code has no pipe with
strains, no columns, zig-zags, traps or flow; these set-ups are known only from
the paper's text and the caption of Fig. 4, and every size, position and time
is ours (the scene files give each choice and its reason).  In particular:
the pipes run 1500 min because the colony first reaches an open end at
760-950 min (the paper's mechanism needs the wash-out); the columns stand in
the middle of the pipe around the middle strain, off the points where the
strains first meet; the paper gives no initial positions in the traps
("identical initial positioning of cells in both"), so both plausible
placements are run: side by side at the trap's back (the scene's default) and
stacked at three depths.

Criteria (fixed before the runs; one-sided tests at alpha = 0.05).  The pipes'
flow phase is a replicate's samples from its first washed-out cell on (a
replicate without one counts as NaN, reported):

* 5a/5b columns / zig-zags raise mixing: the flow-phase time mean of the
  inter-strain contact share (cell-cell contacts that join two strains,
  :func:`~conjugation_env.sim.metrics.mixing_indices`) is higher than in the
  plain pipe, Welch p < 0.05;
* 5g the mechanism, "different directionality": the flow-phase time mean of
  the transverse share of motion (mean |sin| of the angle between a cell's
  5-min displacement and the axis, cells that moved >= :data:`MIN_MOVE`) is
  higher with columns and with zig-zags than in the plain pipe, Welch p < 0.05
  each;
* 5m the premise, "As the cells are washed out at the edges of the channel,
  all of them travel ... from centre to left or from centre to right": every
  plain-pipe replicate has a washed-out cell, and in the flow phase the
  time-mean share of moving cells that move away from the pipe's centre is
  > 0.5, one-sided one-sample t-test on (share - 0.5) p < 0.05;
* 5c "the three strains are in contact at some point": the replicates with a
  sample in which A, B and C all touch one another (A-B, B-C and A-C
  contacts): more with columns and with zig-zags than in the plain pipe,
  one-sided Fisher exact p < 0.05 each;
* traps, for each placement (side by side: 5d, 5e, 5f, 5k; stacked: 5h, 5i,
  5j, 5l): 5d/5h strong flow mixes more: the time mean of the within-trap
  inter-strain contact share (contacts between two cells whose centres lie in
  the same trap, the scene's regions ``trap_1`` and ``trap_2``) strong > weak,
  Welch p < 0.05; 5k/5l the mechanism, "constant change of direction": the
  time mean of the turning angle between successive 5-min displacements of
  trap cells (both >= :data:`MIN_MOVE`) strong > weak, Welch p < 0.05; 5e/5i
  with weak flow a strain goes missing: at least one (replicate, trap) in
  which a strain present in the trap at the start has no cell in it at the
  end; 5f/5j strong flow avoids it: fewer such cases than with weak flow,
  one-sided Fisher exact p < 0.05 on the (replicate, trap) cases.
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
from ..report import format_p, format_times, mean_sd, row
from ..stats import (
    cell_pairs,
    fisher_greater,
    interstrain_share,
    mean_greater_than_zero,
    nan_mean,
    significant,
    welch_greater,
)
from ._geometry_report import draw, notes

__all__ = ["Sizes", "FULL", "QUICK", "PIPES", "PLACEMENTS", "TRAPS", "MIN_MOVE", "simulate",
           "tasks", "evaluate", "describe"]

PIPES = ("pipe", "pipe_columns", "pipe_zigzag")
#: Trap placement -> (weak-flow variant, strong-flow variant) of ``traps``.
PLACEMENTS = {"side by side": ("weak", "strong"), "stacked": ("weak_stacked", "strong_stacked")}
#: The trap regions' names in ``traps.toml`` (its ``[regions]`` table).
TRAPS = ("trap_1", "trap_2")
#: Smallest displacement between two samples that gives a direction (lattice units).
MIN_MOVE = 0.5
FIGURE = "geometry.png"
#: Seconds for a run of so many simulated minutes on a 2-core machine.
REFERENCE_COST = {"pipe": (1.7, 1500.0), "traps:weak": (1.5, 600.0),
                  "traps:strong": (1.5, 600.0)}
PIPE_TEXT = "geometry (pipe, pipe_columns, pipe_zigzag)"
SOURCE = "paper, Results: Effects of mixing (Fig. 4{})"
WASH_CLAIM = ("As the cells are washed out at the edges of the channel, all of them travel "
              "(they only have passive movement while being pushed) at variable speed from "
              "centre to left or from centre to right.")
DIRECTION_CLAIM = ("This causes the cells to have the same direction (see vector field), which "
                   "in turn makes mixing more difficult. [...] As a result, the cells show "
                   "different directionality (see vector fields)")
MIXED_CLAIM = ("As a result, the cells show different directionality (see vector fields) and "
               "the strains have a higher probability of being mixed.")
CONTACT_CLAIM = "In both experiments (unlike 4(A)), the three strains are in contact at some point."
TURBULENCE_CLAIM = ("We see how turbulence helps the cells to get mixed, thanks to the constant "
                    "change of direction they display")
MISSING_CLAIM = ("Furthermore, we can avoid missing one strain, as happens with the yellow cells "
                 "in 4D")
#: Row ids per trap placement: mixing, lost strain (weak), fewer losses, turning.
TRAP_IDS = {"side by side": ("5d", "5e", "5f", "5k"), "stacked": ("5h", "5i", "5j", "5l")}


@dataclass(frozen=True)
class Sizes:
    """``pipe_replicates`` / ``trap_replicates``: runs per pipe scene / per trap
    condition; ``pipe_minutes`` / ``trap_minutes``: simulated minutes per run;
    ``sample``: minutes between samples."""

    pipe_replicates: int = 12
    trap_replicates: int = 12
    pipe_minutes: float = 1500.0
    trap_minutes: float = 600.0
    sample: float = 5.0

    def __post_init__(self) -> None:
        for name in ("pipe_replicates", "trap_replicates"):
            integer(f"geometry {name}", getattr(self, name), lo=1)
        for name in ("pipe_minutes", "trap_minutes", "sample"):
            number(f"geometry {name}", getattr(self, name), lo=0, lo_open=True,
                   unit="minutes")


FULL = Sizes()
QUICK = Sizes(pipe_replicates=2, trap_replicates=2)


def trap_scenes() -> list[str]:
    """Every trap condition's scene name."""
    return [f"traps:{v}" for pair in PLACEMENTS.values() for v in pair]


# --------------------------------------------------------------------------
# simulation
# --------------------------------------------------------------------------
def _trap_labels(sim: Simulator, xy: np.ndarray | None = None) -> np.ndarray:
    """Per centre (default: the cell rows'): the index of the trap (in :data:`TRAPS`)
    holding it, or -1."""
    xy = sim.world.positions() if xy is None else xy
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


def _moves(previous: tuple[np.ndarray, np.ndarray], sim: Simulator
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cells alive at the previous sample and now (a grown cell is the same cell):
    their ids (sorted), centres now and displacements since then."""
    ids0, xy0 = previous
    order = np.argsort(sim.cells.id)
    ids, xy = sim.cells.id[order], sim.world.positions()[order]
    pos = np.minimum(np.searchsorted(ids0, ids), max(len(ids0) - 1, 0))
    both = ids0[pos] == ids if len(ids0) else np.zeros(len(ids), dtype=bool)
    return ids[both], xy[both], xy[both] - xy0[pos[both]]


def _turning(prev: tuple[np.ndarray, np.ndarray], ids: np.ndarray, d: np.ndarray
             ) -> np.ndarray:
    """Angles (degrees) between each cell's previous displacement and ``d``, for the
    cells of ``ids`` that moved >= :data:`MIN_MOVE` in both intervals."""
    ids0, d0 = prev
    if not len(ids0) or not len(ids):
        return np.zeros(0)
    pos = np.minimum(np.searchsorted(ids0, ids), len(ids0) - 1)
    both = ids0[pos] == ids
    a, b = d0[pos[both]], d[both]
    na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
    keep = (na >= MIN_MOVE) & (nb >= MIN_MOVE)
    cos = np.einsum("ij,ij->i", a[keep], b[keep]) / (na[keep] * nb[keep])
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _all_touch(ever: np.ndarray, strain: np.ndarray, ra: np.ndarray, rb: np.ndarray) -> bool:
    """Whether every pair of the (first three) strains has a contact in this sample."""
    s = np.zeros_like(ever)
    s[strain[ra], strain[rb]] = True
    s = s | s.T
    ever |= s
    return bool(s[0, 1] and s[1, 2] and s[0, 2])


def simulate(scene_name: str, seed: int, minutes: float, interval: float) -> dict[str, Any]:
    """One replicate, sampled every ``interval`` minutes after the start: the
    inter-strain contact share, whether all three strains touch, the cumulative
    washed-out cells, the transverse share of motion (pipes) or the within-trap
    share and the turning angle of trap cells (traps), and for traps the strain
    counts per trap at the start and the end."""
    spec = RunSpec(scene_name, seed=seed, minutes=minutes)
    sim = spec.simulator()
    traps = scene_name.startswith("traps")
    ns = len(sim.scene.strains)
    ever = np.zeros((ns, ns), dtype=bool)
    series: dict[str, list[float]] = {k: [] for k in (
        "minutes", "interstrain", "all_touch", "washed", "transverse", "outward", "in_trap",
        "turning")}
    order = np.argsort(sim.cells.id)
    state = {"pos": (sim.cells.id[order].copy(), sim.world.positions()[order].copy()),
             "disp": (np.zeros(0, dtype=np.int64), np.zeros((0, 2)))}
    start = _trap_strain_counts(sim) if traps else None

    def sample(s: Simulator) -> None:
        ra, rb, _ = s.world.contacts()
        a, b = cell_pairs(ra, rb)
        strain = s.cells.strain
        ids, xy, d = _moves(state["pos"], s)
        dist = np.linalg.norm(d, axis=1)
        moved = dist >= MIN_MOVE
        series["minutes"].append(s.minutes)
        series["interstrain"].append(mixing_indices(s, ra, rb)["interstrain_contacts"])
        series["all_touch"].append(float(_all_touch(ever, strain, a, b)))
        series["washed"].append(float(s.ledger.counts()["washed_out"]))
        series["transverse"].append(float(np.mean(np.abs(d[moved, 1]) / dist[moved]))
                                    if moved.any() else math.nan)
        away = np.sign(d[moved, 0]) == np.sign(xy[moved, 0] - 0.5 * s.scene.width)
        series["outward"].append(float(np.mean(away)) if moved.any() else math.nan)
        if traps:
            series["in_trap"].append(interstrain_share(strain, ra, rb, _trap_labels(s)))
            inside = _trap_labels(s, xy) >= 0
            turn = _turning(state["disp"], ids[inside], d[inside])
            series["turning"].append(float(turn.mean()) if len(turn) else math.nan)
        order = np.argsort(s.cells.id)
        state["pos"] = (s.cells.id[order].copy(), s.world.positions()[order].copy())
        state["disp"] = (ids, d)

    run(sim, [Observer(sample, minutes=interval, at_start=False)], until=spec.end_iteration(sim))
    out = {"seed": seed, "scene": scene_name, "strains": list(sim.scene.strains),
           "counts": sim.counts(),
           **{k: np.asarray(v) for k, v in series.items() if v}}
    if traps:
        out.update(trap_start=start, trap_end=_trap_strain_counts(sim))
    return out


def tasks(sizes: Sizes, seed_base: int) -> list[Task]:
    """One task per scene and replicate, keyed ``(scene, seed)``."""
    pipes = [Task((name, s), simulate, dict(scene_name=name, seed=s, minutes=sizes.pipe_minutes,
                                            interval=sizes.sample),
                  run_seconds(REFERENCE_COST["pipe"], sizes.pipe_minutes))
             for name in PIPES for s in seeds(seed_base, sizes.pipe_replicates)]
    traps = [Task((name, s), simulate,
                  dict(scene_name=name, seed=s, minutes=sizes.trap_minutes,
                       interval=sizes.sample),
                  run_seconds(REFERENCE_COST["traps:strong" if "strong" in name
                                             else "traps:weak"], sizes.trap_minutes))
             for name in trap_scenes() for s in seeds(seed_base, sizes.trap_replicates)]
    return pipes + traps


# --------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------
def _flow_mean(r: dict[str, Any], key: str) -> float:
    """Time mean of series ``key`` over a pipe replicate's flow phase (from its first
    washed-out cell on); NaN without one."""
    phase = np.asarray(r["washed"]) > 0
    return nan_mean(np.asarray(r[key], dtype=float)[phase])


def _losses(reps: list[dict[str, Any]], scene: str) -> tuple[list[str], list[str]]:
    """The (replicate, trap) cases with a lost strain, and a table line per case."""
    lost, lines = [], []
    for r in reps:
        for k, (s0, s1) in enumerate(zip(r["trap_start"], r["trap_end"], strict=True)):
            present = [j for j, c in enumerate(s0) if c > 0]
            gone = [r["strains"][j] for j in present if s1[j] == 0]
            if gone:
                lost.append(f"seed {r['seed']} trap {k + 1}: {', '.join(gone)}")
            lines.append(f"| {scene} | {r['seed']} | {k + 1} | " + ", ".join(
                f"{r['strains'][j]} {s0[j]}->{s1[j]}" for j in present) + " |")
    return lost, lines


def _measure(runs: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """Per pipe: flow-phase means, start of the flow phase, all-three contact; per
    trap condition: within-trap share, turning, lost strains."""
    m: dict[str, Any] = {"flow_ic": {}, "flow_tr": {}, "flow_out": {}, "run_ic": {},
                         "t_flow": {},
                         "all3": {}, "trap_ic": {}, "turning": {}, "losses": {},
                         "cases": {}, "count_lines": []}
    for name in PIPES:
        reps = runs[name]
        m["flow_ic"][name] = np.array([_flow_mean(r, "interstrain") for r in reps])
        m["flow_tr"][name] = np.array([_flow_mean(r, "transverse") for r in reps])
        m["flow_out"][name] = np.array([_flow_mean(r, "outward") for r in reps])
        m["run_ic"][name] = np.array([nan_mean(r["interstrain"]) for r in reps])
        m["t_flow"][name] = [float(np.asarray(r["minutes"])[np.asarray(r["washed"]) > 0][0])
                             if (np.asarray(r["washed"]) > 0).any() else math.nan
                             for r in reps]
        m["all3"][name] = [bool(np.any(np.asarray(r["all_touch"]) > 0)) for r in reps]
    for name in trap_scenes():
        reps = runs[name]
        m["trap_ic"][name] = np.array([nan_mean(r["in_trap"]) for r in reps])
        m["turning"][name] = np.array([nan_mean(r["turning"]) for r in reps])
        m["losses"][name], lines = _losses(reps, name)
        m["cases"][name] = len(TRAPS) * len(reps)
        m["count_lines"] += lines
    return m


def _greater_row(rid: str, exp: str, claim: str, source: str, values: dict[str, np.ndarray],
                 a: list[str], b: str, what: str, rep: str) -> dict[str, Any]:
    """Row ``rid``: for every scene of ``a``, mean(values[a]) > mean(values[b]) with a
    one-sided Welch p < 0.05 (the largest p reported)."""
    ps = [welch_greater(values[x], values[b]) for x in a]
    ok = all(len(values[x]) and np.nanmean(values[x]) > np.nanmean(values[b]) and significant(p)
             for x, p in zip(a, ps, strict=True))
    measured = "; ".join(f"{x} {mean_sd(values[x])}" for x in [*a, b]) + " (Welch p " + ", ".join(
        f"{x} {format_p(p)}" for x, p in zip(a, ps, strict=True)) + ")"
    worst = max(ps) if all(np.isfinite(ps)) else math.nan
    return row(rid, exp, claim, f"{what}: {measured}",
               f"{what}: " + " and ".join(f"{x} > {b}" for x in a)
               + ", one-sided Welch p < 0.05 each", bool(ok), worst, rep, FIGURE, source)


def _pipe_rows(m: dict[str, Any], sizes: Sizes) -> list[dict[str, Any]]:
    rep = f"{sizes.pipe_replicates} per scene"
    what = "flow-phase time-mean inter-strain contact share"
    rows = [_greater_row("5a", PIPE_TEXT, MIXED_CLAIM + " [columns]", SOURCE.format("B"),
                         m["flow_ic"], ["pipe_columns"], "pipe", what, rep),
            _greater_row("5b", PIPE_TEXT, MIXED_CLAIM + " [zig-zag walls]", SOURCE.format("C"),
                         m["flow_ic"], ["pipe_zigzag"], "pipe", what, rep)]
    n = {k: len(v) for k, v in m["all3"].items()}
    k = {key: int(sum(v)) for key, v in m["all3"].items()}
    ps = [fisher_greater(k[x], n[x], k["pipe"], n["pipe"]) for x in ("pipe_columns",
                                                                      "pipe_zigzag")]
    rows.append(row("5c", PIPE_TEXT, CONTACT_CLAIM,
                    "replicates with a sample where A, B and C all touch: " + ", ".join(
                        f"{x} {k[x]}/{n[x]}" for x in PIPES) + " (Fisher p columns "
                    f"{format_p(ps[0])}, zig-zag {format_p(ps[1])})",
                    "more replicates with all three strains in contact at some sample: "
                    "columns > pipe and zig-zag > pipe, one-sided Fisher exact p < 0.05 each",
                    all(significant(p) for p in ps), max(ps), rep, FIGURE,
                    SOURCE.format("A-C")))
    rows.append(_greater_row("5g", PIPE_TEXT, DIRECTION_CLAIM, SOURCE.format("A-C"),
                             m["flow_tr"], ["pipe_columns", "pipe_zigzag"], "pipe",
                             "flow-phase time-mean transverse share of motion", rep))
    rows.append(_wash_row(m, rep))
    return rows


def _wash_row(m: dict[str, Any], rep: str) -> dict[str, Any]:
    """Row 5m: the plain pipe's colony reaches the open ends, and then cells move away
    from the centre."""
    t_flow, out = m["t_flow"]["pipe"], m["flow_out"]["pipe"]
    reached = int(np.count_nonzero(np.isfinite(t_flow)))
    p = mean_greater_than_zero(out - 0.5)
    ok = reached == len(t_flow) and len(out) and np.nanmean(out) > 0.5 and significant(p)
    return row("5m", PIPE_TEXT, WASH_CLAIM,
               f"pipe: {reached}/{len(t_flow)} replicates reach an open end (first washed-out "
               f"cell at {format_times(t_flow)} min); flow-phase share of moving cells moving "
               f"away from the centre {mean_sd(out)}",
               "every replicate has a washed-out cell, and in the flow phase the time-mean "
               "share of moving cells (>= MIN_MOVE per 5 min) moving away from the pipe's "
               "centre > 0.5, one-sided one-sample t-test p < 0.05", bool(ok), p, rep, FIGURE,
               SOURCE.format("A"))


def _trap_rows(m: dict[str, Any], sizes: Sizes) -> list[dict[str, Any]]:
    rep = f"{sizes.trap_replicates} per condition"
    rows = []
    for placement, (weak, strong) in PLACEMENTS.items():
        rid_mix, rid_lost, rid_fewer, rid_turn = TRAP_IDS[placement]
        w, s = f"traps:{weak}", f"traps:{strong}"
        exp = f"geometry ({w}, {s}: strains {placement})"
        src = SOURCE.format("D-F") + f"; placement {placement}: ours"
        rows.append(_greater_row(rid_mix, exp, TURBULENCE_CLAIM + " [mixing]", src,
                                 m["trap_ic"], [s], w,
                                 "time-mean within-trap inter-strain contact share", rep))
        rows.append(_greater_row(rid_turn, exp, TURBULENCE_CLAIM + " [change of direction]",
                                 src, m["turning"], [s], w,
                                 "time-mean turning angle of trap cells (degrees per 5 min)",
                                 rep))
        lw, ls = len(m["losses"][w]), len(m["losses"][s])
        nw, nst = m["cases"][w], m["cases"][s]
        rows.append(row(rid_lost, exp, MISSING_CLAIM + " [weak flow loses a strain]",
                        f"weak: {lw} of {nw} (replicate, trap) cases with a lost strain",
                        "weak flow: >= 1 (replicate, trap) case in which a strain present at "
                        "the start has no cell in that trap at the end", lw >= 1,
                        replicates=rep, figure=FIGURE, source=src))
        p = fisher_greater(lw, nw, ls, nst)
        rows.append(row(rid_fewer, exp, MISSING_CLAIM + " [strong flow avoids it]",
                        f"cases with a lost strain: strong {ls}/{nst} vs weak {lw}/{nw} "
                        f"(Fisher p {format_p(p)})",
                        "fewer (replicate, trap) cases with a lost strain with strong than with "
                        "weak flow, one-sided Fisher exact p < 0.05",
                        ls < lw and significant(p), p, rep, FIGURE, src))
    return rows


def evaluate(sizes: Sizes, results: Mapping[tuple[Any, ...], Any], out: Path) -> Evaluation:
    """Rows 5a-5l, the figure, the measures and the strain counts per trap."""
    runs = {name: select(results, name) for name in (*PIPES, *trap_scenes())}
    m = _measure(runs)
    draw(runs, m, sizes, out / FIGURE, PIPES, PLACEMENTS)
    rows = _pipe_rows(m, sizes) + _trap_rows(m, sizes)
    order = {rid: k for k, rid in enumerate(EXPERIMENT_IDS)}
    rows.sort(key=lambda r: order[r["id"]])
    return Evaluation(rows, notes(m, PIPES, trap_scenes()))


def describe(sizes: Sizes) -> str:
    """The parameter choices of a run with ``sizes``."""
    regions = [load_scene("traps").regions[name] for name in TRAPS]
    xs = " and ".join(f"{x0:g}-{x1:g}" for x0, _, x1, _ in regions)
    return (f"5. pipes {sizes.pipe_minutes:g} min and traps {sizes.trap_minutes:g} min, "
            f"{sizes.pipe_replicates} / {sizes.trap_replicates} replicates, samples every "
            f"{sizes.sample:g} min. None of these set-ups is in the reference code: sizes, "
            "positions and times are ours (see the scene files). Pipes: the flow phase starts "
            "at a replicate's first washed-out cell; the columns stand around the middle "
            "strain (x 360 and 440), off the strains' meeting points (x 325 and 475); the "
            "zig-zag's teeth put both meeting points halfway down a tooth. Traps: regions x "
            f"{xs}, y >= {min(r[1] for r in regions):g} (from traps.toml); strains side by "
            "side at the trap's back (traps:weak/strong) or stacked at three depths "
            "(traps:weak_stacked/strong_stacked), the paper giving no initial positions. "
            "The traps' mixing index counts contacts within one trap (cells that leave a trap "
            "meet the other trap's strains in the main channel).")


EXPERIMENT_IDS = ("5a", "5b", "5c", "5g", "5m", "5d", "5e", "5f", "5k", "5h", "5i", "5j", "5l")

EXPERIMENT = register(Experiment(
    name="geometry", number=5, ids=EXPERIMENT_IDS, full=FULL, quick=QUICK, tasks=tasks,
    evaluate=evaluate, describe=describe, claims=__doc__ or ""))
