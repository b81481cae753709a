"""Cost of the full simulator iteration against a bare pymunk step.

Builds a dense colony of ``--cells`` rods (donors and recipients side by side,
random ages, every edge open, effects growth + division + conjugation +
wash-out), then, side by side in one process, times

* ``Simulator.step()`` — the whole iteration (springs, division, elongation,
  conjugation, wash-out, physics), and
* ``space.step(dt)`` of a bare pymunk space holding the same bodies, shapes
  and contacts (rebuilt from the simulator's state before each round, with
  the same solver settings),

in alternating rounds, and prints the ratio of the medians as its last line,
``ratio=X``.

    python benchmarks/overhead.py --cells 2000
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import pymunk

from conjugation_env.sim import Simulator, scene_from_mapping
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


def bare_space(sim: Simulator) -> pymunk.Space:
    """A separate plain pymunk space with the simulator's bodies, walls and pili."""
    w = sim.world
    bare, _ = World.from_rows(sim.params, sim.scene, sim.params.length + sim.cells.elongation,
                              w.positions(), w.angles(), w.velocities(),
                              w.angular_velocities(), sim.cells.id,
                              sim.row_of_id[sim.spring_cells])
    return bare.space


def measure(cells: int, rounds: int, steps: int, seed: int = 0) -> dict:
    sim = Simulator(scene_from_mapping(colony_scene(cells)), seed=seed)
    sim.run(20)  # settle the lattice, fill the contact caches
    dt = sim.params.pymunk_steps
    t_sim, t_bare = [], []
    for _ in range(rounds):
        space = bare_space(sim)
        for _ in range(5):  # warm its contact cache as the simulator's is
            space.step(dt)
            sim.step()
        t0 = time.perf_counter()
        for _ in range(steps):
            space.step(dt)
        t_bare.append((time.perf_counter() - t0) / steps)
        t0 = time.perf_counter()
        for _ in range(steps):
            sim.step()
        t_sim.append((time.perf_counter() - t0) / steps)
    s, b = statistics.median(t_sim), statistics.median(t_bare)
    stages = sim.timing_report()
    total = sum(stages.values())
    return {"cells": sim.cells.n, "sim_ms": 1e3 * s, "bare_ms": 1e3 * b, "ratio": s / b,
            "shares": {k: v / total for k, v in stages.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cells", type=int, nargs="+", default=[2000])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=20, help="iterations timed per round")
    args = ap.parse_args()
    ratio = float("nan")
    for n in args.cells:
        r = measure(n, args.rounds, args.steps)
        shares = "  ".join(f"{k} {100 * v:.0f}%" for k, v in r["shares"].items())
        print(f"cells={r['cells']:5d}  iteration {r['sim_ms']:.3f} ms  bare step "
              f"{r['bare_ms']:.3f} ms  ratio {r['ratio']:.3f}   [{shares}]", flush=True)
        ratio = r["ratio"]
    print(f"ratio={ratio:.3f}")


if __name__ == "__main__":
    main()
