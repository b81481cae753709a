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
to start_minutes) and a cache hit (restore only).

    python benchmarks/env_throughput.py
    python benchmarks/env_throughput.py --ids conjugation_env/Mixing-v0 --steps 10
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import conjugation_env  # noqa: F401  (registers the ids)
from conjugation_env.envs import ENV_IDS

#: Conjugation-v0 is timed on the traps scene with flow+mix (Mixing-v0 covers "mix").
EXTRA_KWARGS = {"conjugation_env/Conjugation-v0": {"scene": "traps", "action_mode": "flow+mix",
                                                   "start_minutes": 100.0}}


def _kwargs(env_id: str) -> dict:
    return dict(EXTRA_KWARGS.get(env_id, {}))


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
    elapsed, done_steps, minutes = 0.0, 0, 0.0
    while done_steps < steps:
        t0 = time.perf_counter()
        _, _, term, trunc, info = env.step(env.action_space.sample())
        elapsed += time.perf_counter() - t0
        done_steps += 1
        minutes += info["step_minutes"]
        if term or trunc:
            env.reset()
    env.close()
    return {"steps_per_s": done_steps / elapsed, "sim_min_per_s": minutes / elapsed,
            "reset_miss_s": miss, "reset_hit_s": hit, "steps": done_steps,
            "decision_minutes": dt_min}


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
    try:
        t0 = time.perf_counter()
        for _ in range(steps):
            actions = np.stack([np.asarray(space.sample()) for _ in range(n_envs)])
            envs.step(actions)
        elapsed = time.perf_counter() - t0
    finally:
        envs.close()
    total = steps * n_envs
    return {"steps_per_s": total / elapsed, "sim_min_per_s": total * dt_min / elapsed,
            "steps": total}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ids", nargs="*", default=list(ENV_IDS), help="env ids to time")
    ap.add_argument("--steps", type=int, default=None,
                    help="timed steps per configuration (default: one episode)")
    ap.add_argument("--envs", type=int, default=2, help="subprocess envs in the vector runs")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-sb3", action="store_true", help="skip SB3's SubprocVecEnv")
    args = ap.parse_args()
    try:
        import stable_baselines3  # noqa: F401
        have_sb3 = not args.no_sb3
    except ImportError:
        have_sb3 = False
    print(f"{'env':34s} {'config':12s} {'steps/s':>9s} {'sim-min/s':>10s}  notes")
    for env_id in args.ids:
        steps = args.steps or _max_steps(env_id)
        r = bench_single(env_id, steps, args.seed)
        print(f"{env_id:34s} {'single':12s} {r['steps_per_s']:9.2f} {r['sim_min_per_s']:10.1f}  "
              f"{r['steps']} steps of {r['decision_minutes']:g} min; reset: miss "
              f"{r['reset_miss_s'] * 1e3:.0f} ms, hit {r['reset_hit_s'] * 1e3:.1f} ms")
        kinds = ["async"] + (["subproc"] if have_sb3 else [])
        for kind in kinds:
            v = bench_vector(env_id, steps, args.envs, args.seed, kind)
            print(f"{env_id:34s} {kind + ' x' + str(args.envs):12s} {v['steps_per_s']:9.2f} "
                  f"{v['sim_min_per_s']:10.1f}  {v['steps']} steps in all")


if __name__ == "__main__":
    main()
