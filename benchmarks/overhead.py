"""Cost of the full simulator iteration against a bare pymunk step.

Builds a dense colony of ``--cells`` rods (donors and recipients side by side,
random ages, every edge open, effects growth + division + conjugation +
wash-out), then, side by side in one process, times

* ``Simulator.step()`` — the whole iteration (springs, division, elongation,
  conjugation, wash-out, physics), and
* ``space.step(dt)`` of a bare pymunk space holding the same bodies, shapes
  and contacts (rebuilt from the simulator's state before each round, with
  the same solver settings), and
* pymunk's step alone in the simulator's own space (``World.step``, none of
  the simulator's stages): what the grown space costs against the fresh one
  over the same bodies (``own-space step``, printed as a multiple of the bare
  step; the iteration cannot be cheaper than it),

in alternating rounds of one growth cycle (``growth_speed`` iterations, so each
round holds one growth tick with its divisions), and prints the ratio of the
medians as its last line, ``ratio=X``.  Times are this thread's CPU time by
default (``--clock wall`` for elapsed time): on a shared machine the wall clock
also counts the time other processes held the core.

    python benchmarks/overhead.py --cells 2000
    python benchmarks/overhead.py --cells 500 2000 --set end_rounding=0.6   # flat ends
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import pymunk

from conjugation_env.runs import RunSpec
from conjugation_env.sim import Simulator, scene_from_mapping
from conjugation_env.sim.params import ParameterError, Parameters
from conjugation_env.sim.world import World


def colony_scene(cells: int, width: float = 5.0, length: float = 15.0) -> dict:
    """A square patch packed with ``cells`` rods: donors left, recipients right."""
    extent = 2 * length + 0.05 * width  # the lattice pitch along the axis (see _place)
    pitch = 2.05 * width
    cols = max(1, int(math.ceil(math.sqrt(cells * pitch / extent) / 2)))  # per population
    rows = int(math.ceil(cells / (2 * cols)))
    w, h = cols * extent + 1.0, rows * pitch + 1.0
    margin = 100.0
    size = 2 * w + 2 * margin
    x0, y0 = margin, (size - h) / 2
    half = cells // 2

    def patch(role: str, count: int, left: float) -> dict:
        return {"strain": role, "role": role, "count": count, "placement": "lattice",
                "region": [left, y0, left + w, y0 + h], "orientation": 0,
                "elongation": "random"}

    return {"name": f"colony{cells}",
            "effects": ["growth", "division", "conjugation", "washout"],
            "domain": {"width": size, "height": size,
                       "open": ["left", "right", "bottom", "top"]},
            "populations": [patch("donor", half, x0), patch("recipient", cells - half, x0 + w)],
            "parameters": {"width": width, "length": length}}


def thread_ms(fn, calls: int) -> float:
    """Milliseconds of this thread's CPU per call of ``fn()``, over ``calls`` calls."""
    t0 = time.thread_time()
    for _ in range(calls):
        fn()
    return (time.thread_time() - t0) / calls * 1e3


def bare_space(sim: Simulator) -> pymunk.Space:
    """A separate plain pymunk space with the simulator's bodies, walls and pili."""
    w = sim.world
    bare, _ = World.from_rows(sim.params, sim.scene, sim.params.length + sim.cells.elongation,
                              w.positions(), w.angles(), w.velocities(),
                              w.angular_velocities(), sim.cells.id,
                              sim.row_of_id[sim.spring_cells])
    return bare.space


def measure(cells: int, rounds: int, steps: int | None = None, seed: int = 0,
            clock: str = "cpu", params: dict | None = None) -> dict:
    """Median iteration and bare-step times (ms) over ``rounds`` side-by-side rounds.

    ``steps`` iterations are timed per round (default ``growth_speed``: one whole
    growth cycle, so each round holds exactly one growth tick and its divisions).
    ``clock`` "cpu" times this thread's CPU (robust on a shared machine), "wall"
    the elapsed time.
    """
    sim = RunSpec(scene_from_mapping(colony_scene(cells)), params or {}, seed=seed).simulator()
    steps = steps or sim.params.growth_speed
    sim.run(2 * sim.params.growth_speed)  # two growth ticks: the lattice now touches
    dt = sim.params.pymunk_steps
    tick = time.thread_time if clock == "cpu" else time.perf_counter
    t_sim, t_bare, t_space = [], [], []
    for k in sim.timings:
        sim.timings[k] = 0.0
    for _ in range(rounds):
        space = bare_space(sim)
        for _ in range(5):  # warm its contact cache as the simulator's is
            space.step(dt)
            sim.step()
        t0 = tick()
        for _ in range(steps):
            space.step(dt)
        t_bare.append((tick() - t0) / steps)
        t0 = tick()
        for _ in range(steps):  # pymunk's step alone, in the simulator's own grown space
            sim.world.step()
        t_space.append((tick() - t0) / steps)
        t0 = tick()
        for _ in range(steps):
            sim.step()
        t_sim.append((tick() - t0) / steps)
        del space
    s, b = statistics.median(t_sim), statistics.median(t_bare)
    g = statistics.median(t_space)
    ratios = sorted(a / c for a, c in zip(t_sim, t_bare, strict=True))
    stages = sim.timing_report()
    total = sum(stages.values())
    return {"cells": sim.cells.n, "sim_ms": 1e3 * s, "bare_ms": 1e3 * b, "ratio": s / b,
            "ratio_lo": ratios[0], "ratio_hi": ratios[-1],
            "space_ms": 1e3 * g, "space_ratio": g / b,
            "shares": {k: v / total for k, v in stages.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cells", type=int, nargs="+", default=[2000])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=None,
                    help="iterations timed per round (default: growth_speed, one cycle)")
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                    help="thread CPU time (default; robust on a shared machine) or wall time")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="parameter override of the colony (repeatable)")
    args = ap.parse_args()
    try:
        params = dict(Parameters.parse_assignment(a) for a in args.set)
        Parameters(**params)
    except (ParameterError, TypeError) as e:
        ap.error(str(e))
    ratio = float("nan")
    for n in args.cells:
        r = measure(n, args.rounds, args.steps, clock=args.clock, params=params)
        shares = "  ".join(f"{k} {100 * v:.0f}%" for k, v in r["shares"].items())
        print(f"cells={r['cells']:5d}  iteration {r['sim_ms']:.3f} ms  bare step "
              f"{r['bare_ms']:.3f} ms  ratio {r['ratio']:.3f} (rounds {r['ratio_lo']:.3f}-"
              f"{r['ratio_hi']:.3f})  own-space step {r['space_ms']:.3f} ms "
              f"({r['space_ratio']:.3f}x bare)   [{shares}]", flush=True)
        ratio = r["ratio"]
    print(f"ratio={ratio:.3f}")


if __name__ == "__main__":
    main()
