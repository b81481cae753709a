"""CPU cost of one whole env episode, against the floor that pymunk's step alone sets.

For ``--env-id`` (default Mixing-v0: 560 simulated minutes, 22 decisions of 20 min
after 120 min of pre-growth), with the ``untouched`` policy (never mix, no flow), it
runs ``--episodes`` episodes per accuracy setting and reports, on this thread's CPU
clock:

* ``episode``: the steps of one episode (the reset, whose pre-growth is cached per
  seed, is timed apart as ``reset``);
* ``floor``: what pymunk's step alone costs over the same episode: at every decision
  the colony's bodies are copied into a freshly built bare space (the overhead
  benchmark's) and ``--probe`` bare steps are timed; the floor adds the time per step
  times the iterations of that decision.  The copies and probes are not counted in
  ``episode``.

``episode / floor`` is what the simulator's own stages and the grown space add to the
physics; the floor is what no change to this project's code can go below at that
accuracy setting.  Min, median and max over the episodes (seeds ``--seed`` + k).

    python benchmarks/episode_cost.py
    python benchmarks/episode_cost.py --episodes 10 --accuracy balanced fast
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from functools import partial
from pathlib import Path

from agents import make_agent
from conjugation_env.envs import make

sys.path.insert(0, str(Path(__file__).resolve().parent))
from overhead import bare_space, thread_ms  # noqa: E402


def episode(env, policy, seed: int, probe: int) -> dict:
    """Thread CPU seconds of one episode's reset, its steps, and its pymunk floor."""
    t0 = time.thread_time()
    obs, info = env.reset(seed=seed)
    reset = time.thread_time() - t0
    base = env.unwrapped
    dt = base.sim.params.pymunk_steps
    steps_s = floor_s = 0.0
    done, last = False, base.sim.iteration
    while not done:
        per_step = thread_ms(partial(bare_space(base.sim).step, dt), probe) / 1e3
        action = policy.act(obs, info)
        t0 = time.thread_time()
        obs, _, term, trunc, info = env.step(action)
        steps_s += time.thread_time() - t0
        done = term or trunc
        floor_s += per_step * (info["iteration"] - last)
        last = info["iteration"]
    return {"reset": reset, "episode": steps_s, "floor": floor_s,
            "cells": base.sim.cells.n}


def _stats(values: list[float]) -> str:
    return (f"{min(values):6.3f} {statistics.median(values):6.3f} {max(values):6.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env-id", default="conjugation_env/Mixing-v0")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--accuracy", nargs="+", default=["balanced", "fast"],
                    choices=["balanced", "fast", "reference"])
    ap.add_argument("--probe", type=int, default=10, help="bare steps timed per decision")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    for name in ("episodes", "probe"):
        if getattr(args, name) < 1:
            ap.error(f"--{name}={getattr(args, name)}: expected an integer >= 1")
    print(f"{args.env_id}, untouched, {args.episodes} episodes each; thread CPU s "
          "(min median max)")
    print(f"{'accuracy':9s} {'episode':>20s} {'floor':>20s} {'episode/floor':>20s} "
          f"{'reset':>20s} {'cells':>6s}")
    for accuracy in args.accuracy:
        env = make(args.env_id, parameters={"accuracy": accuracy})
        policy = make_agent("untouched", env)
        episode(env, policy, args.seed + 10_000, args.probe)  # warm-up (imports, caches)
        rows = [episode(env, policy, args.seed + k, args.probe) for k in range(args.episodes)]
        env.close()
        ratio = [r["episode"] / r["floor"] for r in rows]
        print(f"{accuracy:9s} {_stats([r['episode'] for r in rows])} "
              f"{_stats([r['floor'] for r in rows])} {_stats(ratio)} "
              f"{_stats([r['reset'] for r in rows])} "
              f"{statistics.median(r['cells'] for r in rows):6.0f}", flush=True)


if __name__ == "__main__":
    main()
