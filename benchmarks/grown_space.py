"""Where the grown space's extra cost lives: pymunk's step over the same bodies, four ways.

Grows the overhead benchmark's colony (``--cells`` at the start) for each of
``--iterations`` (a new run for each), then times ``--steps`` pymunk steps (of one
iteration's ``pymunk_steps``, nothing of the simulator in between), median of
``--rounds`` rounds, on this thread's CPU clock, of

* ``own``: the simulator's own space, as the run left it;
* ``fresh``: a new space built from the colony's state (the overhead benchmark's bare
  space: new body and shape objects, added in row order);
* ``reindexed``: the simulator's space after every cell shape was removed and re-added
  (a new spatial-index tree; its cached contacts are dropped and rebuilt from the
  space's own pooled memory);
* ``moved``: the simulator's own body and shape objects moved into a new space (new
  tree, new contact memory, the same bodies' memory).

Each column is printed as a multiple of ``fresh``.  If ``moved`` costs what ``fresh``
does, the bodies' memory layout is not the cause; what ``reindexed`` keeps of the
extra cost lives in the space's cached contacts.  Three runs of the same seed (the
same colony, bit for bit) give the own, reindexed and moved spaces, and the four are
timed in interleaved rounds.

    python benchmarks/grown_space.py
    python benchmarks/grown_space.py --cells 2000 --iterations 300 900
"""

from __future__ import annotations

import argparse
import statistics
import sys
from functools import partial
from pathlib import Path

import pymunk

from conjugation_env.sim import Simulator, scene_from_mapping
from conjugation_env.sim.world import World

sys.path.insert(0, str(Path(__file__).resolve().parent))
from overhead import bare_space, colony_scene, thread_ms  # noqa: E402


def moved_into_new_space(sim: Simulator) -> pymunk.Space:
    """``sim``'s own bodies, cell shapes and pili moved out of its space into a new
    one built as the simulator builds its space (solver settings, the scene's walls)."""
    space = sim.world.space
    new = World(sim.params, sim.scene).space
    bodies, constraints = list(space.bodies), list(space.constraints)
    shapes = [s for s in space.shapes if s.body in bodies]
    space.remove(*constraints, *shapes, *bodies)
    new.add(*bodies, *shapes, *constraints)
    return new


def _grown(cells: int, iterations: int, seed: int) -> Simulator:
    sim = Simulator(scene_from_mapping(colony_scene(cells)), seed=seed)
    sim.run(iterations)
    return sim


def measure(cells: int, iterations: int, steps: int, rounds: int, seed: int = 0) -> dict:
    """ms per pymunk step of the four spaces after ``iterations`` of the colony.

    Three runs of the same seed (bit-identical colonies) give the own, reindexed and
    moved spaces; the four are timed in interleaved rounds."""
    sim = _grown(cells, iterations, seed)
    reindexed = _grown(cells, iterations, seed).world.space
    cell_shapes = [s for s in reindexed.shapes if s.body.body_type == pymunk.Body.DYNAMIC]
    reindexed.remove(*cell_shapes)
    reindexed.add(*cell_shapes)
    spaces = {"own": sim.world.space, "fresh": bare_space(sim), "reindexed": reindexed,
              "moved": moved_into_new_space(_grown(cells, iterations, seed))}
    dt = sim.params.pymunk_steps
    for sp in spaces.values():
        sp.step(dt)  # the rebuilt ones find their contacts again
    times: dict[str, list[float]] = {k: [] for k in spaces}
    for _ in range(rounds):
        for name, sp in spaces.items():
            times[name].append(thread_ms(partial(sp.step, dt), steps))
    return {"iterations": iterations, "cells": sim.cells.n,
            "ms": {k: statistics.median(v) for k, v in times.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cells", type=int, default=1000, help="colony size at the start")
    ap.add_argument("--iterations", type=int, nargs="+", default=[300, 600, 1200])
    ap.add_argument("--steps", type=int, default=15, help="pymunk steps per round")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    for name in ("cells", "steps", "rounds"):
        if getattr(args, name) < 1:
            ap.error(f"--{name}={getattr(args, name)}: expected an integer >= 1")
    if min(args.iterations) < 0:
        ap.error(f"--iterations={min(args.iterations)}: expected integers >= 0")
    print(f"{'iteration':>9s} {'cells':>6s} {'fresh ms':>9s}  own / fresh  reindexed / fresh"
          "  moved / fresh")
    for n in args.iterations:
        r = measure(args.cells, n, args.steps, args.rounds)
        f = r["ms"]["fresh"]
        print(f"{n:9d} {r['cells']:6d} {f:9.3f}  {r['ms']['own'] / f:11.3f}  "
              f"{r['ms']['reindexed'] / f:17.3f}  {r['ms']['moved'] / f:13.3f}", flush=True)


if __name__ == "__main__":
    main()
