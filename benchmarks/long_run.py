"""No slow-down with run length: a long run's iteration costs what a fresh one's does.

Runs the ``plain`` surface for ``--iterations`` iterations (default 10 000) at
each ``--c-time`` (default 10 and 450: the shipped default, whose pili are too
short to keep a resting colony moving, and the paper's validation value), and
every ``--window`` iterations times ``--rounds`` alternating probes of
``--probe`` iterations of each of two runs, side by side on this thread's CPU
clock (the median of each over the rounds):

* **long**: the run itself, continuing with its whole history (resting
  velocities, cached contact impulses, a grown space);
* **fresh**: the same colony rebuilt from its state into a fresh simulator
  with every body at rest (``Simulator.from_state`` with velocities zeroed), as
  a run that had just been placed there would be.

It prints one row per window (cells, ms per iteration of each, their ratio)
and, last, the largest ratio over the windows after ``--settle`` iterations:
``max_ratio=X``.  Subnormal speeds, before the rest pass of
:mod:`conjugation_env.sim.physics`, made the long run about 10x slower from
about 4200 iterations on.

    python benchmarks/long_run.py                  # about 2 min on 2 cores
    python benchmarks/long_run.py --iterations 6000 --c-time 10
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from conjugation_env.runs import RunSpec
from conjugation_env.sim import Simulator


def _time(sim: Simulator, iterations: int) -> float:
    """CPU ms per iteration of ``iterations`` steps."""
    t0 = time.thread_time()
    sim.run(iterations)
    return 1000.0 * (time.thread_time() - t0) / iterations


def _fresh(sim: Simulator) -> Simulator:
    """The colony of ``sim`` in a freshly built simulator, every body at rest (``sim``
    itself is left alone)."""
    meta, arrays = sim.to_state(rebuild=False)
    arrays["body_velocity"][:] = 0.0
    arrays["body_angular_velocity"][:] = 0.0
    return Simulator.from_state(meta, arrays)


def measure(c_time: int, iterations: int, window: int, probe: int, rounds: int,
            seed: int = 1) -> list[dict[str, float]]:
    """One row per window: iteration, cells, long and fresh ms per iteration (medians
    over ``rounds`` alternating probes)."""
    sim = RunSpec("plain", {"c_time": c_time}, seed=seed).simulator()
    rows = []
    while sim.iteration + window <= iterations:
        sim.run(window - probe * rounds)
        fresh, cells = _fresh(sim), sim.cells.n
        pairs = [(_time(sim, probe), _time(fresh, probe)) for _ in range(rounds)]
        t_long = statistics.median(p[0] for p in pairs)
        t_fresh = statistics.median(p[1] for p in pairs)
        rows.append({"iteration": sim.iteration, "cells": cells, "long_ms": t_long,
                     "fresh_ms": t_fresh, "ratio": t_long / t_fresh})
    return rows


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--iterations", type=int, default=10_000)
    ap.add_argument("--window", type=int, default=1000)
    ap.add_argument("--probe", type=int, default=50)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--settle", type=int, default=2000)
    ap.add_argument("--c-time", type=int, nargs="+", default=[10, 450])
    args = ap.parse_args(argv)
    worst = []
    for c_time in args.c_time:
        print(f"c_time {c_time}:  iteration  cells  long ms/it  fresh ms/it  ratio")
        for r in measure(c_time, args.iterations, args.window, args.probe, args.rounds):
            print(f"           {r['iteration']:9d}  {r['cells']:5d}  {r['long_ms']:10.3f}  "
                  f"{r['fresh_ms']:11.3f}  {r['ratio']:5.2f}", flush=True)
            if r["iteration"] >= args.settle:
                worst.append(r["ratio"])
    print(f"min_ratio={np.min(worst):.3f}")
    print(f"median_ratio={statistics.median(worst):.3f}")
    print(f"max_ratio={np.max(worst):.3f}")


if __name__ == "__main__":
    main()
