"""Digests of whole trajectories: the guard that a restructuring changes no trajectory.

Each case runs a simulation (every shipped scene and variant, accelerated
versions with many divisions, pili and mixes, a large colony on the spatial-index
wash-out path, a snapshot/restore continuation, and episodes of every env) and
hashes the *full* state it ends in: every cell row, the ledger, every body's
position, angle, velocity and angular velocity, the pili, the random generator's
state and the counters (the simulator's own state, as a snapshot stores it;
wall-clock timings, the scene's source text and the parameter set left out: they
are inputs, not state, and a new parameter whose default changes nothing must
leave every digest as it was).
Env cases also hash every observation and reward.

``tests/data/trajectory_digests.json`` holds the digests measured on one
machine, with that machine's fingerprint (CPU, Python, numpy, scipy, pymunk):
floating-point results are bit-identical only for the same binaries on the
same CPU features, so :mod:`tests.test_trajectory_digests` compares them only
where the fingerprint matches, and says so where it does not.

A change that *means* to change trajectories (a model change) rewrites the file:

    python -m tests.trajectory_digests --write
"""

from __future__ import annotations

import argparse
import hashlib
import json
import platform
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from conjugation_env.sim import Simulator, load_scene, scene_from_mapping

DATA = Path(__file__).resolve().parent / "data" / "trajectory_digests.json"
#: Iterations per shipped-scene case (as shipped, and accelerated).
SCENE_ITERATIONS = 1000
FAST_ITERATIONS = 300
#: Overrides that make division, pili and their removal frequent.
FAST = {"growth_speed": 3, "p_d": 0.05, "p_t1": 0.2, "p_t2": 0.2, "c_time": 20}
SCENES = ("plain", "channel:test1", "channel:test2", "channel:test3", "cross",
          "mixing:1x3", "mixing:1x2", "mixing:1x3_mixed", "mixing:1x2_mixed", "mixing:1x3_div",
          "mixing:1x2_div", "mixing:1x2_area", "mixing:1x2_div_area", "pipe", "pipe_columns",
          "pipe_zigzag", "traps", "traps:weak", "traps:strong", "traps:weak_stacked",
          "traps:strong_stacked")


def fingerprint() -> dict[str, Any]:
    """What bit-identical floating point depends on: CPU features and binaries."""
    import pymunk
    import scipy

    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as features
    return {"machine": platform.machine(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__,
            "pymunk": pymunk.version,
            "cpu_features": sorted(k for k, v in features.items() if v)}


def _update(h: Any, key: str, value: Any) -> None:
    h.update(key.encode())
    if isinstance(value, np.ndarray):
        h.update(f"{value.dtype.str}{value.shape}".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    else:
        h.update(json.dumps(value, sort_keys=True, default=repr).encode())


def sim_digest(sim: Simulator, h: Any = None) -> str:
    """SHA-256 of the simulator's full state (see the module docstring)."""
    h = h or hashlib.sha256()
    meta, arrays = sim.to_state()
    for k in sorted(meta):
        if k not in ("timings", "package_version", "extra", "scene", "parameters"):
            _update(h, f"meta.{k}", meta[k])
    for k in sorted(arrays):
        _update(h, k, np.asarray(arrays[k]))
    return h.hexdigest()


def _observation(h: Any, obs: Any) -> None:
    if isinstance(obs, dict):
        for k in sorted(obs):
            _observation(h, obs[k])
    else:
        _update(h, "obs", np.asarray(obs))


# --------------------------------------------------------------------------
# the cases
# --------------------------------------------------------------------------
def _scene_cases() -> Iterator[tuple[str, Callable[[], str]]]:
    for name in SCENES:
        def shipped(name=name) -> str:
            sim = Simulator(load_scene(name), seed=1)
            sim.run(SCENE_ITERATIONS)
            return sim_digest(sim)

        def fast(name=name) -> str:
            scene = load_scene(name)
            sim = Simulator(scene, scene.build_parameters(FAST), seed=2)
            sim.schedule_mix(150 / sim.params.iterations_per_minute)
            sim.run(FAST_ITERATIONS)
            return sim_digest(sim)

        yield f"scene {name}", shipped
        yield f"scene {name} fast, mixed at iteration 150", fast


def _big_colony() -> str:
    """About 660 packed cells reaching open ends: the spatial-index wash-out path."""
    scene = scene_from_mapping({
        "name": "big", "effects": ["growth", "division", "conjugation", "washout"],
        "domain": {"width": 420, "height": 480, "open": ["left", "right"]},
        "walls": [{"a": [0, 5], "b": [420, 5], "radius": 5},
                  {"a": [0, 475], "b": [420, 475], "radius": 5}],
        "populations": [
            {"strain": "d", "role": "donor", "count": 330, "placement": "lattice",
             "region": [0, 10, 420, 240], "orientation": 0, "elongation": "random"},
            {"strain": "r", "role": "recipient", "count": 330, "placement": "lattice",
             "region": [0, 241, 420, 470], "orientation": 0, "elongation": "random"}],
        "parameters": {"growth_speed": 5, "p_d": 0.02, "c_time": 30}})
    sim = Simulator(scene, seed=3)
    assert sim.cells.n >= 512
    sim.run(120)
    assert sim.ledger.counts()["washed_out"] > 0 and sim.conjugations > 0
    return sim_digest(sim)


def _snapshot_restore() -> str:
    """Run, snapshot to a file, go on; restore the file and go on: both digests."""
    from conjugation_env.sim.snapshot import load_snapshot, save_snapshot

    scene = load_scene("traps")
    sim = Simulator(scene, scene.build_parameters(FAST), seed=4)
    sim.run(150)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.npz"
        save_snapshot(sim, path)
        back = load_snapshot(path)[0]
    sim.run(150)
    back.run(150)
    a, b = sim_digest(sim), sim_digest(back)
    return a if a == b else f"continuations differ: {a} != {b}"


def _gym_episode(env_id: str, actions: Callable[[int], Any], seed: int,
                 **kwargs: Any) -> str:
    import gymnasium

    import conjugation_env  # noqa: F401

    env = gymnasium.make(env_id, **kwargs)
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    _observation(h, obs)
    _update(h, "sim_seed", info["sim_seed"])
    k = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(actions(k))
        _observation(h, obs)
        _update(h, "reward", float(reward))
        k += 1
        if terminated or truncated:
            break
    return sim_digest(env.unwrapped.sim, h)


def _strains_episode() -> str:
    from conjugation_env import strains_v0

    par = strains_v0.parallel_env(end_minutes=260, reward_mode="competitive")
    h = hashlib.sha256()
    obs, _ = par.reset(seed=5)
    _observation(h, obs)
    k = 0
    while par.agents:
        actions = {a: np.array([np.sin(k + i), np.cos(2 * k + i)], dtype=np.float32)
                   for i, a in enumerate(par.agents)}
        obs, rewards, _, _, _ = par.step(actions)
        _observation(h, obs)
        _update(h, "rewards", {a: float(r) for a, r in sorted(rewards.items())})
        k += 1
    return sim_digest(par.sim, h)


def cases() -> dict[str, Callable[[], str]]:
    """Case name -> a function returning its digest."""
    out = dict(_scene_cases())
    out["big colony (spatial-index wash-out)"] = _big_colony
    out["snapshot and restore"] = _snapshot_restore
    out["env Mixing-v0, mix at decision 4"] = lambda: _gym_episode(
        "conjugation_env/Mixing-v0", lambda k: int(k == 4), seed=3)
    out["env Flow-v0, flows from a fixed sequence"] = lambda: _gym_episode(
        "conjugation_env/Flow-v0", lambda k: np.array([np.sin(1.3 * k)], dtype=np.float32),
        seed=4, end_minutes=300)
    out["env Conjugation-v0 flow+mix on traps"] = lambda: _gym_episode(
        "conjugation_env/Conjugation-v0",
        lambda k: np.array([np.cos(k), 1.0 if k == 2 else -1.0], dtype=np.float32), seed=6,
        scene="traps", action_mode="flow+mix", start_minutes=60, end_minutes=200,
        flat_obs=True, grid_shape=8)
    out["env strains_v0 competitive"] = _strains_episode
    return out


def measure(names: list[str] | None = None) -> dict[str, str]:
    """Digest of every case (or of ``names``)."""
    table = cases()
    return {k: table[k]() for k in (names or table)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--write", action="store_true", help=f"rewrite {DATA.name}")
    args = ap.parse_args(argv)
    digests = measure()
    if args.write:
        DATA.parent.mkdir(parents=True, exist_ok=True)
        DATA.write_text(json.dumps({"fingerprint": fingerprint(), "digests": digests},
                                   indent=1) + "\n")
        print(f"wrote {len(digests)} digests to {DATA}")
        return 0
    stored = json.loads(DATA.read_text())
    bad = [k for k, v in digests.items() if stored["digests"].get(k) != v]
    for k in digests:
        print(f"{'same' if k not in bad else 'DIFFERS'}  {k}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
