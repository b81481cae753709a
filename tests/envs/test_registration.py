"""Registration: ids, TimeLimit, import order, and the core without gymnasium."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import pytest

import conjugation_env
from conjugation_env.envs import FlowEnv, MixingEnv, make
from conjugation_env.envs.conjugation import ConjugationEnv

from .conftest import ENV_IDS, SHORT_STEPS, make_short


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)


def test_import_registers_every_id_with_a_time_limit():
    assert conjugation_env.__version__
    for env_id in ENV_IDS:
        spec = gym.spec(env_id)
        assert spec.max_episode_steps is not None
    assert gym.spec("conjugation_env/Mixing-v0").max_episode_steps == 22  # 120..560 by 20
    assert gym.spec("conjugation_env/Flow-v0").max_episode_steps == 25  # 100..600 by 20


def test_make_gives_the_classes_and_truncation_comes_from_time_limit():
    env = make_short("conjugation_env/Mixing-v0")
    assert isinstance(env.unwrapped, MixingEnv)
    assert isinstance(env, gym.wrappers.TimeLimit)
    assert env.spec.max_episode_steps == env.unwrapped.n_decisions == SHORT_STEPS
    env.reset(seed=0)
    flags = [env.step(0)[3] for _ in range(SHORT_STEPS)]
    assert flags == [False] * (SHORT_STEPS - 1) + [True]
    env.close()
    assert isinstance(gym.make("conjugation_env/Flow-v0").unwrapped, FlowEnv)
    assert type(gym.make("conjugation_env/Conjugation-v0").unwrapped) is ConjugationEnv


def test_module_prefixed_id_works_without_our_import():
    res = _run("import sys, gymnasium as gym; "
               "e = gym.make('conjugation_env:conjugation_env/Mixing-v0'); "
               "print(type(e.unwrapped).__name__, e.spec.max_episode_steps)")
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["MixingEnv", "22"]


@pytest.mark.parametrize("order", ["import conjugation_env; import gymnasium as gym",
                                   "import gymnasium as gym; import conjugation_env",
                                   # gymnasium's first import then comes from inside an
                                   # env module, still half imported
                                   "import conjugation_env.envs.mixing; import gymnasium as gym",
                                   "from conjugation_env.envs import FlowEnv; "
                                   "import gymnasium as gym"])
def test_either_import_order_registers(order):
    res = _run(f"{order}; print(gym.make('conjugation_env/Flow-v0').spec.max_episode_steps)")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "25"
    assert "registering the gymnasium envs failed" not in res.stderr


def test_core_imports_without_gymnasium_and_never_pulls_it_in():
    # gymnasium made unimportable: the package and the simulator still import
    res = _run("import sys; sys.modules['gymnasium'] = None; "
               "import conjugation_env, conjugation_env.sim; "
               "from conjugation_env.sim import Simulator, load_scene; "
               "Simulator(load_scene('plain'), seed=0).run(3); print('ok')")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "ok"
    res = _run("import sys, conjugation_env, conjugation_env.sim; "
               "print('gymnasium' in sys.modules)")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "False"


def test_make_helper_matches_the_time_limit_to_the_kwargs():
    env = make("conjugation_env/Conjugation-v0", scene="plain", start_minutes=0.0,
               decision_minutes=100.0)
    assert env.spec.max_episode_steps == env.unwrapped.n_decisions == 3  # 300 min
    env.close()


def test_an_explicit_shorter_time_limit_cuts_the_episode():
    env = gym.make("conjugation_env/Mixing-v0", start_minutes=10.0, end_minutes=100.0,
                   max_episode_steps=2)  # 5 decisions of 20 min, TimeLimit 2
    env.reset(seed=0)
    assert env.step(0)[3] is False
    assert env.step(0)[3] is True  # TimeLimit's truncation; the env alone would go on
    assert env.unwrapped.n_decisions == 5
    env.close()
