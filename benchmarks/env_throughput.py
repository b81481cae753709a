"""Throughput of the Gymnasium envs: env steps and simulated minutes per wall second.

For each registered env (default kwargs: full decision intervals of the
paper's scenes), with random actions:

* ``single``: one env in this process;
* ``async xN``: ``gymnasium.vector.AsyncVectorEnv`` of ``--envs`` subprocesses;
* ``subproc xN``: SB3's ``SubprocVecEnv`` of ``--envs`` subprocesses (if
  stable-baselines3 is installed and ``--no-sb3`` is not given).

Each configuration is reset first (pre-growth and any flow solve are not
timed), then ``--steps`` steps are timed (default: one episode per env, 22
for Mixing-v0, 25 for Flow-v0); vector envs auto-reset finished episodes
inside the timed steps.  Steps/s counts env steps summed over the
sub-environments; sim-min/s is simulated minutes (decision_minutes per step).
The single-env line also reports the reset times: a cache miss (pre-growth
to start_minutes) and a cache hit (restore only).  Every line reports the
simulator's own seconds per env step (``timing_info``): a vector run's rise
over the single run's is what the sub-envs lose to sharing the cores (caches,
memory bandwidth, clock); the ``lockstep wait`` is the share of the run the
faster sub-envs spend waiting for the slowest at each step.

    python benchmarks/env_throughput.py
    python benchmarks/env_throughput.py --ids conjugation_env/Mixing-v0 --steps 10
    python benchmarks/env_throughput.py --ids conjugation_env/Mixing-v0 --repeats 5 --no-sb3
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import conjugation_env  # noqa: F401  (registers the ids)
from conjugation_env.envs import ENV_IDS

#: Conjugation-v0 is timed on the traps scene with flow+mix (Mixing-v0 covers "mix").
EXTRA_KWARGS = {"conjugation_env/Conjugation-v0": {"scene": "traps", "action_mode": "flow+mix",
                                                   "start_minutes": 100.0}}


def _kwargs(env_id: str) -> dict:
    # timing_info: each step's info carries its simulator seconds (sim_seconds)
    return {**EXTRA_KWARGS.get(env_id, {}), "timing_info": True}


def _max_steps(env_id: str) -> int:
    from conjugation_env.envs import make

    env = make(env_id, **_kwargs(env_id))
    n = env.spec.max_episode_steps
    env.close()
    return n


def _factory(env_id: str, steps: int):
    kwargs = _kwargs(env_id)

    def make_env():
        import gymnasium as gym

        from conjugation_env.envs import register_envs

        register_envs()  # in a fresh subprocess
        return gym.make(env_id, max_episode_steps=steps, **kwargs)

    return make_env


def bench_single(env_id: str, steps: int, seed: int) -> dict:
    env = _factory(env_id, _max_steps(env_id))()
    t0 = time.perf_counter()
    env.reset(seed=seed)
    miss = time.perf_counter() - t0
    t0 = time.perf_counter()
    env.reset(seed=seed)
    hit = time.perf_counter() - t0
    env.action_space.seed(seed)
    dt_min = env.unwrapped.decision_minutes
    elapsed, done_steps, minutes, sim_s = 0.0, 0, 0.0, 0.0
    while done_steps < steps:
        t0 = time.perf_counter()
        _, _, term, trunc, info = env.step(env.action_space.sample())
        elapsed += time.perf_counter() - t0
        done_steps += 1
        minutes += info["step_minutes"]
        sim_s += info["sim_seconds"]
        if term or trunc:
            env.reset()
    env.close()
    return {"steps_per_s": done_steps / elapsed, "sim_min_per_s": minutes / elapsed,
            "reset_miss_s": miss, "reset_hit_s": hit, "steps": done_steps,
            "decision_minutes": dt_min, "sim_ms_per_step": 1e3 * sim_s / done_steps}


def _sim_seconds(info, n_envs: int) -> np.ndarray:
    """Each sub-env's simulator seconds in one vector step (0 for an auto-reset step)."""
    if isinstance(info, dict):  # gymnasium's vector info: arrays with a "_key" mask
        if "sim_seconds" not in info:
            return np.zeros(n_envs)
        return np.where(info["_sim_seconds"], info["sim_seconds"], 0.0)
    return np.array([i.get("sim_seconds", 0.0) for i in info])  # SB3: a list of dicts


def bench_vector(env_id: str, steps: int, n_envs: int, seed: int, kind: str) -> dict:
    fns = [_factory(env_id, _max_steps(env_id)) for _ in range(n_envs)]
    probe = fns[0]()
    dt_min = probe.unwrapped.decision_minutes
    space = probe.action_space
    probe.close()
    space.seed(seed)
    if kind == "async":
        envs = gym.vector.AsyncVectorEnv(fns)
        envs.reset(seed=[seed + k for k in range(n_envs)])
    else:
        from stable_baselines3.common.vec_env import SubprocVecEnv

        envs = SubprocVecEnv(fns)
        envs.seed(seed)
        envs.reset()
    sim_s = slowest_s = 0.0
    try:
        t0 = time.perf_counter()
        for _ in range(steps):
            actions = np.stack([np.asarray(space.sample()) for _ in range(n_envs)])
            info = envs.step(actions)[-1]
            each = _sim_seconds(info, n_envs)
            sim_s += float(each.sum())
            slowest_s += float(each.max())
        elapsed = time.perf_counter() - t0
    finally:
        envs.close()
    total = steps * n_envs
    # the vector env waits for its slowest sub-env at every step: the lockstep share is
    # the time the others wait, as a share of the run
    return {"steps_per_s": total / elapsed, "sim_min_per_s": total * dt_min / elapsed,
            "steps": total, "sim_ms_per_step": 1e3 * sim_s / total,
            "lockstep": (slowest_s - sim_s / n_envs) / elapsed}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ids", nargs="*", default=list(ENV_IDS), help="env ids to time")
    ap.add_argument("--steps", type=int, default=None,
                    help="timed steps per configuration (default: one episode)")
    ap.add_argument("--envs", type=int, default=2, help="subprocess envs in the vector runs")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-sb3", action="store_true", help="skip SB3's SubprocVecEnv")
    ap.add_argument("--repeats", type=int, default=1,
                    help="alternating single and vector runs (seed + 1000 k); prints the "
                         "speed-up of each vector run over the single run before it and "
                         "its min, median and max")
    args = ap.parse_args()
    try:
        import stable_baselines3  # noqa: F401
        have_sb3 = not args.no_sb3
    except ImportError:
        have_sb3 = False
    if args.repeats < 1:
        ap.error(f"--repeats={args.repeats}: expected an integer >= 1")
    print(f"{'env':34s} {'config':12s} {'steps/s':>9s} {'sim-min/s':>10s}  notes")
    kinds = ["async"] + (["subproc"] if have_sb3 else [])
    for env_id in args.ids:
        steps = args.steps or _max_steps(env_id)
        speedups: dict[str, list[float]] = {kind: [] for kind in kinds}
        for rep in range(args.repeats):  # single and vector runs alternate
            seed = args.seed + 1000 * rep
            r = bench_single(env_id, steps, seed)
            print(f"{env_id:34s} {'single':12s} {r['steps_per_s']:9.2f} "
                  f"{r['sim_min_per_s']:10.1f}  {r['steps']} steps of "
                  f"{r['decision_minutes']:g} min; reset: miss {r['reset_miss_s'] * 1e3:.0f} ms,"
                  f" hit {r['reset_hit_s'] * 1e3:.1f} ms; simulator "
                  f"{r['sim_ms_per_step']:.0f} ms per step")
            for kind in kinds:
                v = bench_vector(env_id, steps, args.envs, seed, kind)
                speedups[kind].append(v["steps_per_s"] / r["steps_per_s"])
                print(f"{env_id:34s} {kind + ' x' + str(args.envs):12s} "
                      f"{v['steps_per_s']:9.2f} {v['sim_min_per_s']:10.1f}  {v['steps']} steps "
                      f"in all: {speedups[kind][-1]:.2f}x the single run before it; "
                      f"simulator {v['sim_ms_per_step']:.0f} ms per step, lockstep wait "
                      f"{100 * v['lockstep']:.0f} %")
        for kind, ups in speedups.items():
            print(f"{env_id:34s} {kind + ' x' + str(args.envs):12s} speed-up over "
                  f"{len(ups)} repeats: min {min(ups):.2f}, median "
                  f"{statistics.median(ups):.2f}, max {max(ups):.2f} "
                  f"({statistics.median(ups) / args.envs:.2f} of {args.envs}x)")


if __name__ == "__main__":
    main()
