"""This simulator against the original DiSCUS code, per iteration, at the same cell counts.

The original's code cannot run here (Python 2.7 and pymunk 4.0.0), so its figures are
the ones measured on this project's 2-core machines with its own code (no drawing,
Chipmunk built in release mode, process CPU time, interleaved with this project's
runs): :data:`ORIGINAL_MS`, ms per iteration on the surface experiment with the
paper's parameters (c_time 450) as its colony passes each cell count, with plain
donors and with the two-component oscillator in every plasmid carrier (``odeint``
per cell).

This script runs the same experiment here: the shipped ``reference_surface`` scene
(the paper's parameters, c_time 450) in a window of ``--window`` units so that the
colony can reach the larger counts, and, once the colony has passed each count of
``--cells``, times ``--rounds`` rounds of one growth cycle (``growth_speed``
iterations) side by side with a bare pymunk step over the same bodies in a freshly
built space (the overhead benchmark's).  The bare step is the floor: a simulator that
did nothing but pymunk's step would be that fast, so ``original / bare`` is the
largest speed-up this physics can give at that count.

Each setting is one run: ``balanced`` (the defaults) and ``fast`` (the accuracy
preset for training and sweeps: the SIMD contact solver, 5 solver iterations), each
with plain donors and with the oscillator (``program`` effect).  Times are this
thread's CPU clock, min and median over the rounds.

    python benchmarks/against_original.py
    python benchmarks/against_original.py --cells 500 2000 --rounds 5 --settings balanced
"""

from __future__ import annotations

import argparse
import statistics
import sys
from functools import partial
from importlib import resources
from pathlib import Path

from conjugation_env.loader import parse_mapping
from conjugation_env.sim import Simulator, scene_from_mapping

sys.path.insert(0, str(Path(__file__).resolve().parent))
from overhead import bare_space, thread_ms  # noqa: E402

#: The original DiSCUS's ms per iteration at a cell count (see the module docstring).
ORIGINAL_MS: dict[str, dict[int, float]] = {
    "plain": {250: 2.7, 500: 6.3, 1000: 13.9, 2000: 42.5, 5000: 221.0},
    "oscillator": {250: 8.3, 500: 30.0, 1000: 53.0, 2000: 165.0},
}


def surface_scene(window: float, oscillator: bool):
    """``reference_surface`` re-centred in a ``window`` x ``window`` open square."""
    text = (resources.files("conjugation_env.scenes") / "reference_surface.toml").read_text()
    data = parse_mapping(text, ".toml", "reference_surface.toml", ValueError)
    shift = (window - data["domain"]["width"]) / 2
    if shift < 0:
        raise ValueError(f"--window={window:g}: expected at least the scene's own "
                         f"{data['domain']['width']:g} units")
    data["domain"] = {**data["domain"], "width": window, "height": window}
    for pop in data["populations"]:
        x0, y0, x1, y1 = pop["region"]
        pop["region"] = [x0 + shift, y0 + shift, x1 + shift, y1 + shift]
    data.pop("monitor", None)
    data["minutes"] = 100_000
    if oscillator:
        data["effects"] = [*data["effects"], "program"]
        data["program"] = "oscillator"
    return scene_from_mapping(data, "reference_surface")


def measure(setting: str, oscillator: bool, cells: list[int], rounds: int,
            window: float, seed: int) -> list[dict]:
    """Rows of (cells, iteration ms, bare step ms) as the colony passes each count."""
    scene = surface_scene(window, oscillator)
    params = scene.build_parameters().replace(accuracy=setting)
    sim = Simulator(scene, params, seed=seed)
    steps = params.growth_speed
    rows = []
    for target in sorted(cells):
        while sim.cells.n < target:
            sim.step()
            if sim.cells.n == 0:
                raise RuntimeError("the colony died out")
        sim_ms, bare_ms = [], []
        for _ in range(rounds):
            bare = bare_space(sim)
            sim_ms.append(thread_ms(sim.step, steps))
            bare_ms.append(thread_ms(partial(bare.step, params.pymunk_steps), steps))
        rows.append({"setting": setting, "donors": "oscillator" if oscillator else "plain",
                     "target": target, "cells": sim.cells.n,
                     "ms": (min(sim_ms), statistics.median(sim_ms)),
                     "bare_ms": (min(bare_ms), statistics.median(bare_ms))})
        print(_line(rows[-1]), flush=True)
    return rows


def _line(r: dict) -> str:
    orig = ORIGINAL_MS[r["donors"]].get(r["target"])
    ms, bare = r["ms"][1], r["bare_ms"][1]
    speed = f"{orig / ms:6.1f}x" if orig else "     -"
    floor = f"{orig / bare:6.1f}x" if orig else "     -"
    o = f"{orig:7.1f}" if orig else "      -"
    return (f"{r['setting']:9s} {r['donors']:10s} {r['target']:6d} {r['cells']:6d} "
            f"{r['ms'][0]:8.2f} {ms:8.2f} {r['bare_ms'][0]:8.2f} {bare:8.2f} {o} "
            f"{speed} {floor}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cells", type=int, nargs="+", default=[250, 500, 1000, 2000, 5000])
    ap.add_argument("--rounds", type=int, default=3, help="timed growth cycles per count")
    ap.add_argument("--settings", nargs="+", default=["balanced", "fast"],
                    choices=["balanced", "fast"])
    ap.add_argument("--donors", nargs="+", default=["plain", "oscillator"],
                    choices=["plain", "oscillator"])
    ap.add_argument("--window", type=float, default=1600.0,
                    help="side of the open square (units; the scene's own is 600)")
    ap.add_argument("--seed", type=int, default=1000)
    args = ap.parse_args()
    for name, value in (("--rounds", args.rounds), *(("--cells", c) for c in args.cells)):
        if value < 1:
            ap.error(f"{name}={value}: expected an integer >= 1")
    print(f"{'setting':9s} {'donors':10s} {'target':>6s} {'cells':>6s} {'min ms':>8s} "
          f"{'med ms':>8s} {'bare min':>8s} {'bare med':>8s} {'orig ms':>7s} "
          f"{'speed-up':>7s} {'floor':>6s}")
    for setting in args.settings:
        for donors in args.donors:
            cells = [c for c in args.cells
                     if donors == "plain" or c in ORIGINAL_MS["oscillator"]]
            measure(setting, donors == "oscillator", cells, args.rounds, args.window,
                    args.seed)


if __name__ == "__main__":
    main()
