"""The episode engine under both envs: no RL library, the time grid, seeding, the cache."""

from __future__ import annotations

import pickle
import subprocess
import sys

import numpy as np
import pytest

from conjugation_env.envs.conjugation import ConjugationEnv
from conjugation_env.envs.engine import EpisodeEngine, TimeGrid, seeded_generator

from .conftest import SHORT


def test_the_engine_runs_an_episode_without_any_rl_library():
    code = ("import sys; sys.modules['gymnasium'] = sys.modules['pettingzoo'] = None; "
            "import numpy as np; "
            "from conjugation_env.envs.engine import EpisodeEngine; "
            "from conjugation_env.envs.observation import role_grid; "
            "e = EpisodeEngine('plain', start_minutes=10, end_minutes=25, decision_minutes=5); "
            "e.reset(np.random.default_rng(0)); "
            "[e.advance() for _ in range(e.n_decisions)]; "
            "print(e.over, e.progress, role_grid(e.sim, (4, 4)).shape)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "True 1.0 (3, 4, 4)"


def test_time_grid_ends_on_end_minutes_with_a_shorter_last_interval():
    env = ConjugationEnv("mixing", start_minutes=10.0, end_minutes=32.0, decision_minutes=10.0)
    grid = env.engine.grid
    m2i = env.params.minutes_to_iterations
    assert grid.n_decisions == env.n_decisions == 3
    assert grid.start_iteration == m2i(10.0)
    assert grid.targets == (m2i(20.0), m2i(30.0), m2i(32.0))
    assert grid.progress(grid.start_iteration) == 0.0 and grid.progress(grid.end_iteration) == 1.0
    assert TimeGrid(5, (5,)).episode_iterations == 1  # never a division by zero


def test_seeded_generator_follows_gymnasiums_reset_rule():
    from gymnasium.utils import seeding

    ours, theirs = seeded_generator(7, None), seeding.np_random(7)[0]
    assert np.array_equal(ours.integers(2**31 - 1, size=5), theirs.integers(2**31 - 1, size=5))
    assert seeded_generator(None, ours) is ours  # seed=None continues the stream
    assert isinstance(seeded_generator(None, None), np.random.Generator)  # fresh entropy
    with pytest.raises(ValueError, match="seed=-1: expected an integer >= 0"):
        seeded_generator(-1, None)


def test_both_envs_draw_the_same_simulator_seeds():
    from conjugation_env import strains_v0

    gym_env = ConjugationEnv("plain", **SHORT)
    par_env = strains_v0.parallel_env(scene="plain", **SHORT)
    for seed in (5, None, None, 11):
        gym_seed = gym_env.reset(seed=seed)[1]["sim_seed"]
        par_seed = par_env.reset(seed=seed)[1]["strain_0"]["sim_seed"]
        assert gym_seed == par_seed


def test_advance_runs_to_the_next_decision_and_stops_at_the_end():
    engine = EpisodeEngine("plain", start_minutes=10.0, end_minutes=25.0, decision_minutes=5.0)
    with pytest.raises(RuntimeError, match="reset"):
        engine.advance()
    assert engine.reset(np.random.default_rng(0)) is False
    assert engine.sim.iteration == engine.grid.start_iteration and engine.progress == 0.0
    for k in range(engine.n_decisions):
        engine.advance()
        assert engine.decision == k + 1 and engine.sim.iteration == engine.grid.targets[k]
    assert engine.over
    with pytest.raises(RuntimeError, match="episode is over"):
        engine.advance()


def test_restored_colonies_never_write_into_the_cache():
    engine = EpisodeEngine("plain", start_minutes=10.0, end_minutes=25.0, decision_minutes=5.0)
    engine.reset(np.random.default_rng(3))
    first = engine.sim.world.positions().copy()
    engine.advance()
    assert engine.reset(np.random.default_rng(3)) is True  # the same seed: a hit
    np.testing.assert_array_equal(engine.sim.world.positions(), first)
    assert engine.cache_info() == {"hits": 1, "misses": 1, "entries": 1, "capacity": 32}


def test_a_pickled_engine_continues_alike():
    engine = EpisodeEngine("plain", start_minutes=10.0, end_minutes=25.0, decision_minutes=5.0)
    assert pickle.loads(pickle.dumps(engine)).sim is None
    engine.reset(np.random.default_rng(1))
    engine.advance()
    twin = pickle.loads(pickle.dumps(engine))
    engine.advance()
    twin.advance()
    assert twin.sim is not engine.sim and twin.decision == engine.decision
    np.testing.assert_array_equal(twin.sim.world.positions(), engine.sim.world.positions())


@pytest.mark.parametrize("kwargs,match", [
    ({"decision_minutes": 0}, r"decision_minutes=0: expected a finite number > 0"),
    ({"start_minutes": -1.0}, r"start_minutes=-1.0: expected a finite number in \[0, 1e\+06\]"),
    ({"end_minutes": 5.0}, r"end_minutes=5.0: expected a finite number in \(10, 1e\+06\]"),
    ({"cache_size": 2.0}, r"cache_size=2.0: expected an integer >= 0"),
    ({"initial_states": 0}, r"initial_states=0: expected an integer >= 1"),
    ({"parameters": [("p_d", 1)]}, r"parameters=.*expected a mapping"),
])
def test_bad_engine_arguments_name_the_argument_and_the_range(kwargs, match):
    with pytest.raises(ValueError, match=match):
        EpisodeEngine("plain", **{"start_minutes": 10.0, "decision_minutes": 5.0, **kwargs})


def _copy(sim):
    from conjugation_env.sim import Simulator

    meta, arrays = sim.to_state()
    return Simulator.from_state(meta, {k: v.copy() for k, v in arrays.items()})


@pytest.mark.parametrize("env_id", ["conjugation_env/Mixing-v0", "conjugation_env/Flow-v0"])
def test_resume_from_a_copy_goes_on_exactly_as_the_episode_did(env_id):
    """A copy of the colony at decision 1, resumed, gives the episode's own rewards,
    observations and end, bit for bit; the reward counts from the copy's Y."""
    from .conftest import make_short

    env = make_short(env_id)
    base = env.unwrapped
    base.action_space.seed(0)
    action = 1 if env_id.endswith("Mixing-v0") else base.action_space.sample()  # Mixing: mix
    env.reset(seed=3)
    env.step(action)
    saved, left = _copy(base.sim), base.mixes_left
    rest = [env.step(action) for _ in range(2)]
    obs, info = base.resume(saved, 1, mixes_left=left)
    assert base.sim is saved and info["decision"] == 1 and base.mixes_left == left
    again = [base.step(action) for _ in range(2)]
    for (o1, r1, t1, _, i1), (o2, r2, t2, _, i2) in zip(rest, again, strict=True):
        assert r1 == r2 and t1 == t2 and i1["Y"] == i2["Y"]
        for key in o1:
            np.testing.assert_array_equal(o1[key], o2[key])
    assert again[-1][2]  # the episode ends where it did
    env.close()


def test_resume_refuses_a_colony_that_is_not_at_the_decision():
    from .conftest import make_short

    env = make_short("conjugation_env/Mixing-v0")
    base = env.unwrapped
    env.reset(seed=0)
    start = _copy(base.sim)
    with pytest.raises(ValueError, match=r"decision 2 is at iteration \d+"):
        base.resume(_copy(start), 2)
    with pytest.raises(ValueError, match=r"decision=3: expected an integer in \[0, 2\]"):
        base.resume(_copy(start), 3)
    with pytest.raises(ValueError, match=r"mixes_left=2: expected an integer in \[0, 1\]"):
        base.resume(_copy(start), 0, mixes_left=2)
    other = ConjugationEnv("plain", **SHORT)
    other.reset(seed=0)
    with pytest.raises(ValueError, match="scene 'plain'.*expected scene 'mixing'"):
        base.resume(_copy(other.sim), 0)
    obs, info = base.resume(_copy(start), 0, mixes_left=0)
    assert info["mixes_left"] == 0
    _, _, _, _, info = base.step(1)
    assert info["mix_refused"] and not info["mixed"]
