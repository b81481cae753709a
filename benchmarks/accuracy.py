"""What accuracy costs in time: each knob against the most accurate setting.

Three blocks, each with its own reference (the most accurate setting of its
knobs), every row timed and compared with it:

physics (the ``plain`` scene: growth, division, conjugation, wash-out)
    knobs ``iterations`` (contact-solver iterations), ``substeps`` (physics
    substeps per iteration, i.e. the physics step ``pymunk_steps/substeps``),
    ``solver_mode`` (``baseline`` or pymunk 7.4's SIMD ``auto``) and
    ``growth_speed``.  The reference is ``iterations=30, substeps=4``.  Each
    setting runs the same ``--seeds`` seeds for ``--minutes`` simulated
    minutes.  Errors: cell overlap (the mean and the largest contact
    penetration, as a fraction of the cell width ``2*width``, sampled every 10
    iterations), and for the final count, the final conjugation frequency Y and
    the final density in the monitor region, taken over the seeds as
    distributions: ``|mean - mean_ref| / sd_ref`` and the two-sample KS
    distance.  The table gives each setting's own overlap and its excess over
    the reference's (the error; the reference sits at pymunk's slop, not at
    zero).  ``growth_speed`` is also a *model* parameter (the conjugation
    probabilities are per iteration, so fewer iterations per simulated minute
    mean fewer trials per minute): its row shows the price of that, not only
    of the coarser mechanics.  The row ``reference (other seeds)`` repeats the
    reference with other seeds: the noise floor of the distribution errors.

    ``pymunk_steps`` (the physics time of one iteration) is a knob of another
    kind: each iteration still takes one pymunk step, so the cost stays, but the
    colony relaxes for more or less physics time between growth events; its
    rows show how far the default is from the quasi-static limit.

    ``collision_slop`` (the contact slop) and ``end_rounding`` (flat-ended cells,
    rounded rectangles instead of capsules) are model knobs: their rows give the
    cost and how far the statistics move from the default model's; how they
    compare with the reference code's statistics is
    ``benchmarks/reference_side_by_side.py``'s measure.

traps (the ``traps`` scene: a flow, walls, three strains per trap)
    the same knobs in a scene where cells move fast, plus ``flow_grid`` (the
    grid of the Stokes solve); reference ``iterations=30, substeps=4,
    flow_grid=1.25``; ``--traps-seeds`` seeds (default 6) for ``--traps-minutes``
    (default 300) each; errors as for ``physics``.

dense (a 2000-cell colony packed side by side, the overhead benchmark's)
    the solver knobs where contacts are many and deep: per setting, the CPU
    time per iteration over three growth cycles (90 iterations) from the same
    start, and the overlap (mean and largest penetration, sampled every
    iteration).  One run per setting: the trajectories of a dense colony
    diverge, so only the overlap is compared.

program (the two-component oscillator alone, 512 carriers from random states)
    knob ``network_substeps`` (least number of RK4 steps per iteration; the
    simulator never takes steps above the program's ``max_step``, 0.01, so at
    the default ``network_steps/Gt`` = 0.04 it takes at least 4).  Half the
    cells start from zero (a new transconjugant: the steep first rise), half
    from random states.  The
    reference is a tight ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10).
    Error: the largest absolute error in x after one doubling time ``Gt``, as
    a fraction of the oscillator's range of x (76).

flow (the ``traps`` scene's steady Stokes flow)
    knob ``flow_grid`` (grid spacing, lattice units).  The reference is the
    finest grid (1.25).  Error: relative L2 error of the fluid velocity at
    points on a regular 5-unit lattice over the domain.  The time is the solve
    (once per geometry, then cached), not a per-iteration cost.

Times are this process's CPU time (``time.process_time``: on a shared machine
the wall clock also counts other processes' turns), in the column ``wall_s``
for the physics block; the program and flow blocks time the wall clock.

Writes ``accuracy.csv`` and ``accuracy.md`` (setting, wall time, time ratio to
the reference, each error) and ``accuracy_pareto.png`` (error against time)
into ``--out`` (default ``benchmarks/results``), each atomically.

    python benchmarks/accuracy.py            # the study (a few minutes on 2 cores)
    python benchmarks/accuracy.py --quick    # a smoke test (well under a minute)
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import time
from pathlib import Path

import numpy as np

from conjugation_env.runs import Observer, RunSpec, run
from conjugation_env.sim import Simulator, load_scene
from conjugation_env.sim.io import atomic_path, atomic_write_text
from conjugation_env.sim.metrics import sample_metrics
from conjugation_env.sim.programs import TwoComponentOscillator

#: Physics settings of the full study: (label, knob, parameter overrides).
PHYSICS_REFERENCE = {"iterations": 30, "substeps": 4}
PHYSICS = [
    ("reference", "reference", PHYSICS_REFERENCE),
    ("default", "default", {}),
    ("iterations=5", "iterations", {"iterations": 5}),
    ("iterations=20", "iterations", {"iterations": 20}),
    ("substeps=2", "substeps", {"substeps": 2}),
    ("substeps=4", "substeps", {"substeps": 4}),
    ("iterations=20 substeps=2", "iterations+substeps", {"iterations": 20, "substeps": 2}),
    ("solver_mode=auto", "solver_mode", {"solver_mode": "auto"}),
    ("iterations=5 solver_mode=auto", "iterations+solver_mode",
     {"iterations": 5, "solver_mode": "auto"}),
    ("growth_speed=20", "growth_speed", {"growth_speed": 20}),
    ("pymunk_steps=0.1", "pymunk_steps", {"pymunk_steps": 0.1}),
    ("pymunk_steps=0.4", "pymunk_steps", {"pymunk_steps": 0.4}),
    ("collision_slop=0.02", "collision_slop", {"collision_slop": 0.02}),
    ("end_rounding=0.6", "end_rounding", {"end_rounding": 0.6}),
]
#: The traps scene (flow): reference and settings.
TRAPS_REFERENCE = {"iterations": 30, "substeps": 4, "flow_grid": 1.25}
TRAPS = [
    ("reference", "reference", TRAPS_REFERENCE),
    ("default", "default", {}),
    ("iterations=5", "iterations", {"iterations": 5}),
    ("iterations=20", "iterations", {"iterations": 20}),
    ("substeps=2", "substeps", {"substeps": 2}),
    ("solver_mode=auto", "solver_mode", {"solver_mode": "auto"}),
    ("flow_grid=5", "flow_grid", {"flow_grid": 5.0}),
]
#: The dense colony: settings (the first is the reference).
DENSE = [
    ("reference", "reference", {"iterations": 30, "substeps": 4}),
    ("default", "default", {}),
    ("iterations=5", "iterations", {"iterations": 5}),
    ("iterations=20", "iterations", {"iterations": 20}),
    ("substeps=2", "substeps", {"substeps": 2}),
    ("solver_mode=auto", "solver_mode", {"solver_mode": "auto"}),
    ("iterations=5 solver_mode=auto", "iterations+solver_mode",
     {"iterations": 5, "solver_mode": "auto"}),
    ("collision_slop=0.02", "collision_slop", {"collision_slop": 0.02}),
    ("end_rounding=0.6", "end_rounding", {"end_rounding": 0.6}),
]
DENSE_QUICK = DENSE[:3]
#: The quick smoke test: a tiny grid.
PHYSICS_QUICK_REFERENCE = {"iterations": 20, "substeps": 2}
PHYSICS_QUICK = [
    ("reference", "reference", PHYSICS_QUICK_REFERENCE),
    ("default", "default", {}),
    ("iterations=5", "iterations", {"iterations": 5}),
]
PROGRAM_SUBSTEPS = (1, 8, 16)
FLOW_GRIDS = (5.0, 2.5)
FLOW_REFERENCE = 1.25
#: Range of the oscillator's x (its first peak from zero is 76.3).
X_RANGE = 76.0

COLUMNS = ("block", "setting", "knob", "wall_s", "time_ratio", "ms_per_iteration",
           "overlap_mean", "overlap_max",
           "overlap_mean_excess", "overlap_max_excess", "count_dmean", "count_ks", "Y_dmean",
           "Y_ks", "density_dmean", "density_ks", "program_error", "flow_error")
#: The error columns (all zero in a reference row); ``overlap_mean``/``overlap_max``
#: describe each setting (the reference's own overlap is pymunk's slop, not zero).
ERRORS = COLUMNS[8:]


# ---------------------------------------------------------------------------
def run_physics(overrides: dict, seeds: list[int], minutes: float, scene: str = "plain"
                ) -> dict:
    """Run ``scene`` once per seed (the run service); returns the CPU time, the overlap
    (sampled every 10 iterations) and the final metrics."""
    sc = load_scene(scene)
    finals: dict[str, list[float]] = {"total": [], "Y": [], "density": []}
    overlap_mean: list[float] = []
    overlap_max: list[float] = []

    def sample_overlap(sim: Simulator) -> None:
        if sim.cells.n:
            _, _, depth = sim.world.contacts()
            if len(depth):
                frac = depth / (2 * sim.params.width)
                overlap_mean.append(float(frac.mean()))
                overlap_max.append(float(frac.max()))

    wall = 0.0
    for seed in seeds:
        t0 = time.process_time()
        sim = run(RunSpec(sc, overrides, seed=seed, minutes=minutes),
                  [Observer(sample_overlap, iterations=10, at_start=False)])
        wall += time.process_time() - t0
        row = sample_metrics(sim)
        for key in finals:
            finals[key].append(float(row[key]))
    return {"wall_s": wall, "overlap_mean": float(np.mean(overlap_mean)) if overlap_mean
            else 0.0, "overlap_max": max([0.0, *overlap_max]),
            **{k: np.array(v) for k, v in finals.items()}}


def distribution_errors(sample: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """``|mean - mean_ref| / sd_ref`` and the two-sample KS distance."""
    from scipy.stats import ks_2samp

    diff = abs(float(sample.mean() - reference.mean()))
    sd = float(reference.std(ddof=1)) if len(reference) > 1 else 0.0
    dmean = diff / sd if sd > 0 else (0.0 if diff == 0 else math.inf)
    ks = 0.0 if np.array_equal(np.sort(sample), np.sort(reference)) else float(
        ks_2samp(sample, reference, method="asymp").statistic)
    return dmean, ks


def physics_block(settings: list, seeds: list[int], minutes: float, noise_floor: bool,
                  log, scene: str = "plain", block: str = "physics") -> list[dict]:
    results = []
    ref = None
    todo = list(settings)
    if noise_floor:
        todo.insert(1, ("reference (other seeds)", "reference", settings[0][2]))
    for label, knob, overrides in todo:
        use = [s + 1000 for s in seeds] if label == "reference (other seeds)" else seeds
        r = run_physics(overrides, use, minutes, scene)
        if ref is None:
            ref = r
        row = {"block": block, "setting": label, "knob": knob, "wall_s": r["wall_s"],
               "time_ratio": r["wall_s"] / ref["wall_s"],
               "overlap_mean": r["overlap_mean"], "overlap_max": r["overlap_max"],
               # overlap beyond the reference's own (which sits at pymunk's slop)
               "overlap_mean_excess": r["overlap_mean"] - ref["overlap_mean"],
               "overlap_max_excess": r["overlap_max"] - ref["overlap_max"],
               "program_error": 0.0, "flow_error": 0.0}
        for key, name in (("total", "count"), ("Y", "Y"), ("density", "density")):
            row[f"{name}_dmean"], row[f"{name}_ks"] = distribution_errors(r[key], ref[key])
        results.append(row)
        log(f"{block:8s} {label:34s} {r['wall_s']:7.1f} s  ratio {row['time_ratio']:.2f}  "
            f"overlap {row['overlap_mean']:.4f}/{row['overlap_max']:.3f}  count "
            f"{row['count_dmean']:.2f}/{row['count_ks']:.2f}  Y {row['Y_dmean']:.2f}/"
            f"{row['Y_ks']:.2f}")
    return results


def dense_block(settings: list, cells: int, iterations: int, log) -> list[dict]:
    """Each solver setting on the same packed colony: CPU time per iteration and overlap."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from overhead import colony_scene

    from conjugation_env.sim import scene_from_mapping

    rows, ref = [], None
    for label, knob, overrides in settings:
        sim = RunSpec(scene_from_mapping(colony_scene(cells)), overrides, seed=0).simulator()
        sim.run(2 * sim.params.growth_speed)  # two growth ticks: the lattice now touches
        means, worst, cpu = [], 0.0, 0.0
        for _ in range(iterations):
            t0 = time.process_time()
            sim.step()
            cpu += time.process_time() - t0
            _, _, depth = sim.world.contacts()
            frac = depth / (2 * sim.params.width)
            means.append(float(frac.mean()))
            worst = max(worst, float(frac.max()))
        r = {"block": "dense", "setting": label, "knob": knob, "wall_s": cpu,
             "ms_per_iteration": 1e3 * cpu / iterations,
             "overlap_mean": float(np.mean(means)), "overlap_max": worst,
             "cells_end": sim.cells.n}
        ref = ref or r
        r["time_ratio"] = cpu / ref["wall_s"]
        r["overlap_mean_excess"] = r["overlap_mean"] - ref["overlap_mean"]
        r["overlap_max_excess"] = r["overlap_max"] - ref["overlap_max"]
        rows.append(r)
        log(f"dense    {label:34s} {r['ms_per_iteration']:7.2f} ms/iteration  ratio "
            f"{r['time_ratio']:.2f}  overlap {r['overlap_mean']:.4f}/{worst:.3f}  "
            f"({sim.cells.n} cells)")
    return rows


def program_block(cells: int, log, gt: float = 450.0, network_steps: float = 18.0
                  ) -> list[dict]:
    """RK4 at each ``network_substeps`` against a tight ``solve_ivp``, over one ``Gt``."""
    from scipy.integrate import solve_ivp

    prog = TwoComponentOscillator()
    rng = np.random.default_rng(0)
    # half from the zero state (a new transconjugant: the steep first rise), half
    # from random states
    y0 = np.column_stack([rng.uniform(0, 60, cells), rng.uniform(0, 30, cells)])
    y0[: cells // 2] = 0.0
    dt = network_steps / gt
    iterations = int(gt)
    t0 = time.perf_counter()

    def f(_t, flat):
        return prog.rhs(flat.reshape(-1, 2)).ravel()

    ref = solve_ivp(f, (0.0, dt * iterations), y0.ravel(), method="DOP853", rtol=1e-10,
                    atol=1e-10).y[:, -1].reshape(-1, 2)
    t_ref = time.perf_counter() - t0
    rows = [{"block": "program", "setting": "solve_ivp DOP853 rtol=1e-10", "knob": "reference",
             "wall_s": t_ref, "time_ratio": 1.0, "program_error": 0.0}]
    for sub in PROGRAM_SUBSTEPS:
        steps = prog.substeps(dt, sub)
        t0 = time.perf_counter()
        state = y0.copy()
        for _ in range(iterations):
            state = prog.advance(state, dt, steps)
        wall = time.perf_counter() - t0
        err = float(np.abs(state[:, 0] - ref[:, 0]).max()) / X_RANGE
        rows.append({"block": "program", "setting": f"network_substeps={sub} ({steps} RK4 "
                     "steps/iteration)", "knob": "network_substeps", "wall_s": wall,
                     "time_ratio": wall / t_ref, "program_error": err})
        log(f"program  network_substeps={sub}: {wall:.2f} s (solve_ivp {t_ref:.2f} s), "
            f"error {err:.2e} of the range of x")
    return rows


def flow_block(grids: tuple[float, ...], reference: float, log, scene: str = "traps"
               ) -> list[dict]:
    """Flow solves at each grid spacing against the finest one."""
    from conjugation_env.sim.flow import FlowField

    sc = load_scene(scene)
    xs, ys = np.meshgrid(np.arange(2.5, sc.width, 5.0), np.arange(2.5, sc.height, 5.0))
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    t0 = time.perf_counter()
    ref_field = FlowField.solve(sc, reference)
    t_ref = time.perf_counter() - t0
    u_ref = ref_field.velocity(pts)
    norm = float(np.sqrt((u_ref * u_ref).sum()))
    rows = [{"block": "flow", "setting": f"flow_grid={reference:g}", "knob": "reference",
             "wall_s": t_ref, "time_ratio": 1.0, "flow_error": 0.0}]
    for h in grids:
        t0 = time.perf_counter()
        field = FlowField.solve(sc, h)
        wall = time.perf_counter() - t0
        d = field.velocity(pts) - u_ref
        err = float(np.sqrt((d * d).sum())) / norm
        rows.append({"block": "flow", "setting": f"flow_grid={h:g}", "knob": "flow_grid",
                     "wall_s": wall, "time_ratio": wall / t_ref, "flow_error": err})
        log(f"flow     flow_grid={h:g}: solve {wall:.1f} s (reference {t_ref:.1f} s), "
            f"relative L2 error {err:.3f}")
    return rows


# ---------------------------------------------------------------------------
def _fmt(v) -> str:
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return f"{v:.4g}"


def write_tables(rows: list[dict], out: Path, header: str) -> tuple[Path, Path]:
    """``accuracy.csv`` and ``accuracy.md`` in ``out`` (atomically)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({c: _fmt(r.get(c, "")) for c in COLUMNS})
    csv_path = atomic_write_text(out / "accuracy.csv", buf.getvalue())
    lines = [header, ""]
    physics = ("setting", "wall_s", "time_ratio", "overlap_mean", "overlap_max",
               "overlap_max_excess", "count_dmean", "count_ks", "Y_dmean", "Y_ks",
               "density_dmean", "density_ks")
    blocks = {"physics": physics, "traps": physics,
              "dense": ("setting", "ms_per_iteration", "time_ratio", "overlap_mean",
                        "overlap_max", "overlap_mean_excess", "overlap_max_excess"),
              "program": ("setting", "wall_s", "time_ratio", "program_error"),
              "flow": ("setting", "wall_s", "time_ratio", "flow_error")}
    for block, cols in blocks.items():
        mine = [r for r in rows if r["block"] == block]
        if not mine:
            continue
        lines += [f"**{block}**", "", "| " + " | ".join(cols) + " |",
                  "|" + "---|" * len(cols)]
        lines += ["| " + " | ".join(_fmt(r.get(c, "")) for c in cols) + " |" for r in mine]
        lines.append("")
    md_path = atomic_write_text(out / "accuracy.md", "\n".join(lines))
    return csv_path, md_path


def write_pareto(rows: list[dict], out: Path) -> Path:
    """Error against time ratio, one panel per block (a PNG, atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def worst(r):
        return max(r["count_dmean"], r["Y_dmean"], r["density_dmean"], r["count_ks"],
                   r["Y_ks"], r["density_ks"])

    panels = [p for p in (
        ("physics", "worst distribution error (|Δmean|/sd_ref, KS)", worst),
        ("traps", "worst distribution error (|Δmean|/sd_ref, KS)", worst),
        ("dense", "largest overlap beyond the reference's (cell widths)",
         lambda r: r["overlap_max_excess"]),
        ("program", "max |x error| / range of x", lambda r: r["program_error"]),
        ("flow", "relative L2 velocity error", lambda r: r["flow_error"]))
        if any(r["block"] == p[0] for r in rows)]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.4 * len(panels), 4), squeeze=False)
    for ax, (block, ylabel, err) in zip(axes[0], panels, strict=True):
        mine = [r for r in rows if r["block"] == block]
        for r in mine:
            e = err(r)
            ax.scatter(r["time_ratio"], e if math.isfinite(e) else np.nan)
            ax.annotate(r["setting"].split(" (")[0], (r["time_ratio"], e), fontsize=7,
                        xytext=(3, 3), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_xlabel("time / reference time")
        ax.set_ylabel(ylabel)
        ax.set_title(block)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "accuracy_pareto.png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="a smoke test: tiny grid, 2 seeds, 15 simulated minutes")
    ap.add_argument("--seeds", type=int, default=None, help="seeds per setting (default 10)")
    ap.add_argument("--minutes", type=float, default=None,
                    help="simulated minutes per run (default 300, the scene's own)")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    ap.add_argument("--blocks", nargs="+",
                    default=["physics", "traps", "dense", "program", "flow"],
                    choices=["physics", "traps", "dense", "program", "flow"])
    ap.add_argument("--traps-seeds", type=int, default=None,
                    help="seeds per setting in the traps block (default 6)")
    ap.add_argument("--traps-minutes", type=float, default=None,
                    help="simulated minutes per traps run (default 300)")
    ap.add_argument("--dense-cells", type=int, default=None,
                    help="cells of the dense colony (default 2000)")
    args = ap.parse_args(argv)
    seeds = list(range(args.seeds or (2 if args.quick else 10)))
    minutes = args.minutes or (15.0 if args.quick else 300.0)
    args.out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()

    def log(msg: str) -> None:
        print(f"[{time.perf_counter() - t_start:6.0f} s] {msg}", flush=True)

    traps_seeds = list(range(args.traps_seeds or (2 if args.quick else 6)))
    traps_minutes = args.traps_minutes or (10.0 if args.quick else 300.0)
    dense_cells = args.dense_cells or (300 if args.quick else 2000)
    dense_iterations = 10 if args.quick else 90
    rows: list[dict] = []
    if "physics" in args.blocks:
        rows += physics_block(PHYSICS_QUICK if args.quick else PHYSICS, seeds, minutes,
                              noise_floor=not args.quick, log=log)
    if "traps" in args.blocks:
        rows += physics_block(TRAPS[:2] if args.quick else TRAPS, traps_seeds,
                              traps_minutes, noise_floor=not args.quick, log=log,
                              scene="traps", block="traps")
    if "dense" in args.blocks:
        rows += dense_block(DENSE_QUICK if args.quick else DENSE, dense_cells,
                            dense_iterations, log)
    if "program" in args.blocks:
        rows += program_block(64 if args.quick else 512, log)
    if "flow" in args.blocks:
        rows += (flow_block((5.0,), 2.5, log) if args.quick
                 else flow_block(FLOW_GRIDS, FLOW_REFERENCE, log))
    for r in rows:
        for c in ERRORS:
            r.setdefault(c, 0.0)
        for c in ("overlap_mean", "overlap_max"):
            r.setdefault(c, float("nan"))
    header = (f"Accuracy against cost{' (quick)' if args.quick else ''}: physics = scene "
              f"plain, {len(seeds)} seeds x {minutes:g} min per setting; traps = scene "
              f"traps, {len(traps_seeds)} seeds x {traps_minutes:g} min; dense = a packed "
              f"colony of {dense_cells} cells, {dense_iterations} iterations; physics, "
              "traps and dense: process CPU seconds; program and flow: wall seconds.")
    csv_path, md_path = write_tables(rows, args.out, header)
    png = write_pareto(rows, args.out)
    log(f"wrote {csv_path}, {md_path}, {png}")
    return rows


if __name__ == "__main__":
    main()
