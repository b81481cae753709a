"""Same scene and seed: the same trajectory, bit for bit; another seed: another one."""

from __future__ import annotations

import numpy as np
import pytest

from conjugation_env.sim import Simulator, load_scene

from .helpers import assert_same_state, full_state


def _sim(seed):
    scene = load_scene("plain")
    params = scene.build_parameters({"growth_speed": 3, "p_d": 0.05, "p_t1": 0.2,
                                     "p_t2": 0.2, "c_time": 10})
    return Simulator(scene, params, seed=seed)


def test_same_seed_same_trajectory():
    a, b = _sim(7), _sim(7)
    assert_same_state(a, b)
    for i in range(150):
        a.step()
        b.step()
        if i % 10 == 0:
            assert_same_state(a, b)
    assert_same_state(a, b)
    assert a.ledger.counts()["divided"] > 0 and a.conjugations > 0


def test_same_seed_same_trajectory_channel():
    scene = load_scene("channel:test2")
    params = scene.build_parameters({"growth_speed": 2})
    a, b = Simulator(scene, params, seed=3), Simulator(scene, params, seed=3)
    a.run(200)
    b.run(200)
    assert_same_state(a, b)


def test_different_seeds_differ():
    a, b = _sim(1), _sim(2)
    assert not np.array_equal(a.world.positions(), b.world.positions())
    a.run(60)
    b.run(60)
    with pytest.raises(AssertionError):
        assert_same_state(a, b)
    sa, sb = full_state(a), full_state(b)
    assert not np.array_equal(sa["position"], sb["position"])


def test_seed_must_be_a_non_negative_integer():
    scene = load_scene("plain")
    for bad in (-1, 1.5, "3", True):
        with pytest.raises(ValueError, match="seed"):
            Simulator(scene, seed=bad)


def _digest(sim) -> str:
    import hashlib

    h = hashlib.sha256()
    for k, v in sorted(full_state(sim).items()):
        h.update(k.encode())
        h.update(np.ascontiguousarray(v).tobytes() if isinstance(v, np.ndarray)
                 else repr(v).encode())
    return h.hexdigest()


def test_same_seed_same_trajectory_in_another_process():
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(root)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])}
    code = ("from tests.sim.test_determinism import _sim, _digest\n"
            "s = _sim(7)\ns.run(80)\nprint(_digest(s))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120, cwd=root, env=env)
    sim = _sim(7)
    sim.run(80)
    assert out.stdout.strip() == _digest(sim)
