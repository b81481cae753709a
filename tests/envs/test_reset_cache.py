"""Reset: pre-grown colonies cached per seed (a bounded LRU), restored cheaply."""

from __future__ import annotations

import numpy as np

from conjugation_env.envs import MixingEnv

from .conftest import SHORT


def test_second_reset_with_the_same_seed_hits_the_cache():
    env = MixingEnv(**SHORT)
    _, info = env.reset(seed=5)
    assert not info["cache_hit"] and (env.cache_hits, env.cache_misses) == (0, 1)
    env.step(1)
    env.step(0)
    obs, info = env.reset(seed=5)
    assert info["cache_hit"] and (env.cache_hits, env.cache_misses) == (1, 1)
    assert env.sim.minutes == SHORT["start_minutes"] and env.sim.mixes == 0
    assert env.mixes_left == 1
    env.reset(seed=6)
    assert env.cache_info() == {"hits": 1, "misses": 2, "entries": 2, "capacity": 32}


def test_the_cache_is_bounded_lru():
    env = MixingEnv(**SHORT, cache_size=2)
    for seed in (1, 2, 1, 3):  # 3 evicts 2 (1 was used more recently)
        env.reset(seed=seed)
    assert env.cache_info()["entries"] == 2
    env.reset(seed=1)
    assert env.cache_hits == 2
    env.reset(seed=2)
    assert env.cache_misses == 4


def test_initial_states_bounds_the_colonies_so_seedless_resets_hit():
    env = MixingEnv(**SHORT, initial_states=2)
    env.reset(seed=0)
    seeds = {env.reset()[1]["sim_seed"] for _ in range(8)}
    assert seeds <= {0, 1}
    assert env.cache_misses <= 2 and env.cache_hits >= 7


def test_the_colony_is_pre_grown_to_start_minutes():
    env = MixingEnv(start_minutes=120.0)
    obs, info = env.reset(seed=0)
    assert info["minutes"] == 120.0
    assert info["counts"]["total"] > 30  # the 30 initial cells have divided
    assert np.isclose(obs["scalars"][0], 0.0)


def test_cache_size_zero_disables_the_cache_but_not_reproducibility():
    env = MixingEnv(**SHORT, cache_size=0)
    first = env.reset(seed=4)[0]
    second = env.reset(seed=4)[0]
    assert env.cache_info() == {"hits": 0, "misses": 2, "entries": 0, "capacity": 0}
    assert all(np.array_equal(first[k], second[k]) for k in first)
