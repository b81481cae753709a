"""Each effect's share of the iteration in each shipped scene.

Runs every shipped scene (``--iterations`` iterations from its initial state,
after a warm-up) and prints a markdown table of each stage's share of the
iteration time (``Simulator.timing_report()``) and the time per iteration.  A
stage whose effect the scene does not declare is never built or called: its
cell reads "–" and its cost is exactly zero (it is not in
``Simulator.active_stages``).  Thread CPU time (robust on a shared machine).

    python benchmarks/effects.py [--iterations 300] [--out benchmarks/results]
"""

from __future__ import annotations

import argparse
import time
import types
from pathlib import Path

import conjugation_env.sim.simulator as simulator_module
from conjugation_env.runs import RunSpec
from conjugation_env.sim.io import atomic_write_text
from conjugation_env.sim.scene import shipped_scenes
from conjugation_env.sim.simulator import STAGES


def measure(scene_name: str, iterations: int, warmup: int = 30) -> dict:
    """Per-stage seconds per iteration of ``scene_name`` (active stages only)."""
    sim = RunSpec(scene_name, seed=0).simulator()
    sim.run(warmup)
    for k in sim.timings:
        sim.timings[k] = 0.0
    sim.run(iterations)
    rep = sim.timing_report()
    return {"scene": scene_name, "cells": sim.cells.n, "stages": rep,
            "total_ms": 1e3 * sum(rep.values()) / iterations}


def main(argv: list[str] | None = None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--iterations", type=int, default=300)
    ap.add_argument("--scenes", nargs="+", default=None, help="default: every shipped scene")
    ap.add_argument("--out", type=Path, default=None,
                    help="also write effects.md here (atomically)")
    args = ap.parse_args(argv)
    # the stage clock: this thread's CPU time instead of the wall clock
    simulator_module.time = types.SimpleNamespace(perf_counter=time.thread_time)
    names = args.scenes or sorted(shipped_scenes())
    lines = ["| scene | cells (end) | ms / iteration | " + " | ".join(STAGES) + " |",
             "|---|---|---|" + "---|" * len(STAGES)]
    for name in names:
        r = measure(name, args.iterations)
        total = sum(r["stages"].values()) or 1.0
        cells = [f"{100 * r['stages'][s] / total:.0f} %" if s in r["stages"] else "–"
                 for s in STAGES]
        lines.append(f"| {name} | {r['cells']} | {r['total_ms']:.3f} | " + " | ".join(cells)
                     + " |")
        print(lines[-1], flush=True)
    table = "\n".join(lines)
    print()
    print(table)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.out / "effects.md", table + "\n")
    return table


if __name__ == "__main__":
    main()
