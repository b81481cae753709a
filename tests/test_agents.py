"""Baseline agents act validly on short Mixing-v0 / Flow-v0 episodes."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("gymnasium")

SHORT = {"start_minutes": 10.0, "end_minutes": 30.0, "decision_minutes": 5.0}
BASELINES = ("untouched", "schedule", "random", "heuristic")


def _env(env_id, **kw):
    import conjugation_env  # noqa: F401
    from conjugation_env.envs import make

    return make(env_id, **{**SHORT, **kw})


def _episode(env, agent, seed=0):
    obs, info = env.reset(seed=seed)
    agent.reset(seed=seed)
    actions = []
    while True:
        a = agent.act(obs, info)
        assert env.action_space.contains(a), (agent.name, a)
        actions.append(a)
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            return actions, info


@pytest.mark.parametrize("env_id", ["conjugation_env/Mixing-v0", "conjugation_env/Flow-v0"])
@pytest.mark.parametrize("flat_obs", [True, False])
def test_baselines_act_validly(env_id, flat_obs):
    from agents import make_agent

    env = _env(env_id, flat_obs=flat_obs)
    for name in BASELINES:
        actions, info = _episode(env, make_agent(name, env))
        assert len(actions) == env.unwrapped.n_decisions
        assert 0.0 <= info["Y"] <= 1.0
    env.close()


def test_untouched_holds_nominal_flow():
    from agents import make_agent

    env = _env("conjugation_env/Flow-v0")
    agent = make_agent("untouched", env)
    a = agent.act(None, {"minutes": 10.0})
    u = (a[0] + 1) / 2 * env.unwrapped.max_flow
    assert u == pytest.approx(env.unwrapped.params.flow_strength, rel=1e-5)
    env.close()
    env = _env("conjugation_env/Mixing-v0")
    assert make_agent("untouched", env).act(None, {"minutes": 420.0}) == 0
    env.close()


def test_schedule_mixes_once_at_420():
    from agents import make_agent

    env = _env("conjugation_env/Mixing-v0", decision_minutes=20.0, start_minutes=120.0,
               end_minutes=560.0)
    agent = make_agent("schedule", env)
    for _ in range(2):  # and again after reset
        agent.reset()
        acts = {m: agent.act(None, {"minutes": float(m), "mixes_left": 1})
                for m in range(120, 560, 20)}
        assert [m for m, a in acts.items() if a == 1] == [420]
    env.close()


def test_schedule_mixes_in_a_real_episode():
    """Decisions every 100 min from 20 to 520: 420 is a decision; exactly one mix there."""
    from agents import make_agent

    env = _env("conjugation_env/Mixing-v0", start_minutes=20.0, end_minutes=520.0,
               decision_minutes=100.0)
    agent = make_agent("schedule", env)
    obs, info = env.reset(seed=3)
    agent.reset()
    mixed_at = []
    while True:
        minutes = info["minutes"]
        obs, _, term, trunc, info = env.step(agent.act(obs, info))
        if info["mixed"]:
            mixed_at.append(minutes)
        if term or trunc:
            break
    assert mixed_at == [pytest.approx(420.0)]
    assert info["mixes_used"] == 1
    env.close()


def test_random_is_reproducible():
    from agents import make_agent

    env = _env("conjugation_env/Flow-v0")
    a1, _ = _episode(env, make_agent("random", env, seed=7), seed=1)
    a2, _ = _episode(env, make_agent("random", env, seed=7), seed=1)
    a3, _ = _episode(env, make_agent("random", env, seed=8), seed=1)
    assert np.array_equal(np.stack(a1), np.stack(a2))
    assert not np.array_equal(np.stack(a1), np.stack(a3))
    env.close()


def test_isolation_index():
    from agents import isolation_index

    g = np.zeros((3, 5, 5))
    g[1, 0, 0] = g[1, 4, 4] = 1.0  # two recipient bins
    g[0, 1, 1] = 1.0  # a donor next to (0, 0) only
    assert isolation_index(g) == pytest.approx(0.5)
    assert isolation_index(np.zeros((3, 4, 4))) == 0.0


def test_unknown_agent():
    from agents import make_agent

    env = _env("conjugation_env/Mixing-v0")
    with pytest.raises(ValueError, match="unknown agent"):
        make_agent("nope", env)
    env.close()


def test_constant_and_schedule_specs():
    from agents import ConstantPolicy, SchedulePolicy, make_agent

    env = _env("conjugation_env/Flow-v0")
    agent = make_agent("constant:20", env)
    assert isinstance(agent, ConstantPolicy)
    a = agent.act(None, {"minutes": 50.0})
    assert (a[0] + 1) / 2 * env.unwrapped.max_flow == pytest.approx(20.0, rel=1e-5)
    assert make_agent("constant:0", env).act(None, {})[0] == -1.0  # the flow stopped
    for bad in ("constant:-1", f"constant:{env.unwrapped.max_flow + 1}", "constant:nan"):
        with pytest.raises(ValueError, match="flow=.*max_flow"):
            make_agent(bad, env)
    with pytest.raises(ValueError, match="expected constant:NUMBER"):
        make_agent("constant:fast", env)
    env.close()
    env = _env("conjugation_env/Mixing-v0")
    sched = make_agent("schedule:15", env)
    assert isinstance(sched, SchedulePolicy) and sched.mix_minutes == 15.0
    actions, info = _episode(env, sched)
    assert actions.count(1) == 1 and info["mixes_used"] == 1
    with pytest.raises(ValueError, match="does not control the flow"):
        make_agent("constant:5", env)
    env.close()
