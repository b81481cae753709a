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


def test_flow_schedule_spec_holds_each_flow_from_its_switch_time():
    from agents import FlowSchedulePolicy, make_agent

    env = _env("conjugation_env/Flow-v0")
    agent = make_agent("flow-schedule:0,20,150", env)
    assert isinstance(agent, FlowSchedulePolicy) and agent.name == "flow-schedule"
    actions, _ = _episode(env, agent)  # decisions at 10, 15, 20, 25 min
    assert [float(a[0]) for a in actions] == [-1.0, -1.0, 1.0, 1.0]
    for bad, msg in (("flow-schedule:0,20", "expected flow-schedule:U0,T1,U1"),
                     ("flow-schedule:0,20,200", r"flows\[1\]=200.0: expected a finite number "
                                                r"in \[0, 150\]"),
                     ("flow-schedule:0,30,50,20,0", "strictly increasing"),
                     ("flow-schedule:0,-5,50", r"switch_minutes\[0\]=-5.0")):
        with pytest.raises(ValueError, match=msg):
            make_agent(bad, env)
    env.close()
    with pytest.raises(ValueError, match="does not control the flow"):
        make_agent("flow-schedule:0", _env("conjugation_env/Mixing-v0"))


def test_candidate_families_of_the_default_envs():
    from agents.tuning import candidates

    mixing = _env("conjugation_env/Mixing-v0", start_minutes=120.0, end_minutes=560.0,
                  decision_minutes=20.0)
    names = candidates(mixing, "schedule")
    assert len(names) == 23 and names[:2] == ["schedule:120", "schedule:140"]
    assert names[-2:] == ["schedule:540", "untouched"]  # every decision, and never
    with pytest.raises(ValueError, match="needs an env that controls the flow"):
        candidates(mixing, "constant")
    flow = _env("conjugation_env/Flow-v0", start_minutes=100.0, end_minutes=600.0,
                decision_minutes=20.0)
    const = candidates(flow, "constant")
    assert const[0] == "constant:0" and const[-1] == "constant:150" and "constant:40" in const
    both = candidates(flow, "flow-schedule")
    assert len(const) == 10 and len(both) == 46 and both[:10] == const
    assert "flow-schedule:0,340,150" in both and "flow-schedule:50,480,0" in both
    with pytest.raises(ValueError, match="needs action mode 'mix'"):
        candidates(flow, "schedule")
    mixing.close()
    flow.close()


def _fake_scores(names, best, seeds):
    return {n: {"final_Y": [0.5 if n == best else 0.1] * len(seeds),
                "return": [0.4 if n == best else 0.0] * len(seeds)} for n in names}


def test_tuned_agent_runs_the_cached_choice_or_says_how_to_tune(tmp_path):
    from agents import make_agent
    from agents.tuning import cache_file, cache_key, candidates, save_scores

    env = _env("conjugation_env/Mixing-v0")
    dirs = [tmp_path]
    with pytest.raises(ValueError, match=r"tuned-schedule: no cached choice for "
                                         r"conjugation_env/Mixing-v0 .* python -m training.tune"):
        make_agent("tuned-schedule", env, cache_dirs=dirs)
    key = cache_key("conjugation_env/Mixing-v0", SHORT, range(15))
    save_scores(tmp_path, key, _fake_scores(candidates(env, "schedule"), "schedule:20",
                                            range(15)))
    agent = make_agent("tuned-schedule", env, cache_dirs=dirs)
    assert agent.name == "tuned-schedule" and agent.choice.protocol == "schedule:20"
    assert agent.choice.mean_return == pytest.approx(0.4)
    actions, info = _episode(env, agent)
    assert actions == [0, 0, 1, 0] and info["mixes_used"] == 1  # mixed at 20 min
    # observation-only kwargs do not change the key: the same choice for flat_obs
    flat = _env("conjugation_env/Mixing-v0", flat_obs=True)
    assert make_agent("tuned-schedule", flat, cache_dirs=dirs).choice.protocol == "schedule:20"
    bare = _env("conjugation_env/Mixing-v0", grid_obs=False)
    assert make_agent("tuned-schedule", bare, cache_dirs=dirs).choice.protocol == "schedule:20"
    bare.close()
    # a damaged file is refused, naming the file and the field
    path = cache_file(tmp_path, key)
    path.write_text(path.read_text().replace('"return": [\n    0.4', '"return": [\n    "x"', 1))
    with pytest.raises(ValueError, match=r"Mixing-v0-[0-9a-f]{12}.json: scores\['schedule:20'\]"
                                         r"\['return'\]: expected 15 finite numbers"):
        make_agent("tuned-schedule", env, cache_dirs=dirs)
    env.close()
    flat.close()


def test_explicit_defaults_share_the_cache_key_of_omitted_ones():
    """``{"reward_mode": "cooperative"}`` is strains_v0's default: the same tuning as
    ``{}``; a value other than the default, or an env kwarg the env does not default,
    keeps its own key."""
    from agents.tuning import cache_key, env_defaults

    def key(env_id, kwargs):
        return cache_key(env_id, kwargs, range(15))

    assert key("strains_v0", {"reward_mode": "cooperative"}) == key("strains_v0", {})
    assert key("strains_v0", {"reward_mode": "competitive"}) != key("strains_v0", {})
    assert key("conjugation_env/Mixing-v0", {"scene": "mixing", "mix_budget": 1,
                                             "start_minutes": 120}) == key(
        "conjugation_env/Mixing-v0", {})
    assert key("conjugation_env/Mixing-v0", {"mix_budget": 2})["env_kwargs"] == {"mix_budget": 2}
    assert env_defaults("conjugation_env/Flow-v0")["scene"] == "traps"
    assert env_defaults("someone/Else-v0") == {}


def test_the_committed_tuning_caches_are_found_under_their_keys():
    """Every committed cache file sits under the name its own key gives."""
    import json

    from agents.tuning import CACHE_DIRS, cache_file, cache_key

    committed = sorted(CACHE_DIRS[-1].glob("*.json"))
    assert len(committed) >= 3
    for path in committed:
        doc = json.loads(path.read_text())
        key = cache_key(doc["env_id"], doc["env_kwargs"], doc["seeds"])
        assert doc["env_kwargs"] == key["env_kwargs"], path.name
        assert cache_file(path.parent, key) == path


def test_constant_effort_strain_agent():
    from agents.strains import make_strain_agent
    from conjugation_env import strains_v0

    par = strains_v0.parallel_env(scene="plain", grid_shape=4)
    agent = make_strain_agent("constant-effort:0.5", par)
    assert agent.act("strain_0", None, {}).tolist() == [-0.5, 1.0]  # (e = 0.5 of 2), growth 1
    assert make_strain_agent("constant-effort:1", par).act("strain_1", None, {}).tolist() == (
        make_strain_agent("untouched", par).act("strain_1", None, {}).tolist())
    with pytest.raises(ValueError, match=r"effort=3.0: expected a finite number in \[0, 2\]"):
        make_strain_agent("constant-effort:3", par)
    for bad in ("constant-effort:max", "constant-effort:1,2,0", "constant-effort:1,"):
        with pytest.raises(ValueError, match=r"expected constant-effort:E .* or "
                                             r"constant-effort:D,R"):
            make_strain_agent(bad, par)
    # the two sides of the game: plain's strain 0 is the donor strain, strain 1 the recipient
    sides = make_strain_agent("constant-effort:2,0", par)
    assert sides.act("strain_0", None, {}).tolist() == [1.0, 1.0]    # donors at effort 2
    assert sides.act("strain_1", None, {}).tolist() == [-1.0, 1.0]   # recipients at 0
    slow = make_strain_agent("constant-action:0.5,0.25", par)   # effort 0.5, growth 0.25
    assert slow.act("strain_0", None, {}).tolist() == slow.act("strain_1", None, {}).tolist() == [
        -0.5, -0.5]
    with pytest.raises(ValueError, match=r"growth=1.5: expected a finite number in \[0, 1\]"):
        make_strain_agent("constant-action:1,1.5", par)
    with pytest.raises(ValueError, match="expected constant-action:E,G"):
        make_strain_agent("constant-action:1", par)
    with pytest.raises(ValueError, match=r"recipient_effort=2.5: expected a finite number "
                                         r"in \[0, 2\]"):
        make_strain_agent("constant-effort:1,2.5", par)


@pytest.mark.parametrize("name", ["schedule:nan", "schedule:inf", "schedule:-5", "schedule:2e6"])
def test_a_mixing_time_that_is_no_time_is_refused_by_name(name):
    """``schedule:nan`` was accepted and never mixed."""
    import gymnasium as gym

    import conjugation_env  # noqa: F401
    from agents.registry import make_agent

    env = gym.make("conjugation_env/Mixing-v0")
    with pytest.raises(ValueError, match=r"mix_minutes=.*expected a finite number in \[0, "
                                         r"1e\+06\] \(simulated minutes\)"):
        make_agent(name, env)
    env.close()


SCALARS_POLICY = "training/policies/mixing_v0_ppo_scalars.zip"


def _scalars_env():
    import conjugation_env  # noqa: F401
    from conjugation_env.envs import make

    return make("conjugation_env/Mixing-v0", grid_obs=False)


def _first_mix(env, agent, seed):
    """The decision index of the episode's first mix (None: never) and each decision's
    probability of mixing under the sampled policy."""
    obs, info = env.reset(seed=seed)
    agent.reset(seed=seed)
    first, p_mix, k = None, [], 0
    while True:
        p_mix.append(float(agent.action_probs(obs)[1]))
        action = agent.act(obs, info)
        if action == 1 and first is None:
            first = k
        obs, _, term, trunc, info = env.step(action)
        k += 1
        if term or trunc:
            return first, p_mix


def test_median_decoding_mixes_when_the_sampled_policy_would():
    """``ppo-median:PATH`` mixes at the first decision where the sampled policy would
    have mixed with chance >= 1/2: on the committed Mixing-v0 policy, in a real
    episode, checked against the policy's own probabilities."""
    from agents import make_agent

    env = _scalars_env()
    median = make_agent(f"ppo-median:{SCALARS_POLICY}", env)
    assert median.name == f"ppo-median:{SCALARS_POLICY}"
    mixed_at, p_mix = _first_mix(env, median, seed=10_000)
    chance_mixed = 1.0 - np.cumprod(1.0 - np.asarray(p_mix))
    assert mixed_at == int(np.argmax(chance_mixed >= 0.5))
    argmax_at, p_argmax = _first_mix(env, make_agent(f"ppo:{SCALARS_POLICY}", env), seed=10_000)
    assert argmax_at == int(np.argmax(np.asarray(p_argmax) > 0.5))
    env.close()


def test_median_decoding_mixes_before_argmax_under_a_slowly_rising_mix_probability(monkeypatch):
    """A policy whose mix probability rises 0.1, 0.2, ... is sampled into a mix by the
    4th decision more often than not (1 - 0.9*0.8*0.7*0.6 = 0.70); SB3's deterministic
    action waits for the 5th (0.6 > 1/2).  After a mix the count starts again."""
    from agents import make_agent

    env = _scalars_env()
    median = make_agent(f"ppo-median:{SCALARS_POLICY}", env)
    rising = iter([0.1, 0.2, 0.3, 0.4, 0.1, 0.2, 0.3, 0.4])
    monkeypatch.setattr(median, "action_probs", lambda obs: np.array([0.0, next(rising)]))
    obs, info = env.reset(seed=0)
    median.reset(seed=0)
    assert [median.act(obs, {**info, "mixes_left": 2}) for _ in range(8)] == [0, 0, 0, 1] * 2
    env.close()


def test_median_decoding_waits_once_the_budget_is_spent():
    from agents import make_agent

    env = _scalars_env()
    agent = make_agent(f"ppo-median:{SCALARS_POLICY}", env)
    obs, info = env.reset(seed=3)
    agent.reset(seed=3)
    for _ in range(30):  # however long it is asked, a spent budget is never mixed into
        assert agent.act(obs, {**info, "mixes_left": 0}) == 0
    assert agent._no_mix_chance == 1.0
    env.close()


def test_sample_decoding_is_reproducible_by_seed():
    from agents import make_agent

    env = _scalars_env()
    agent = make_agent(f"ppo-sample:{SCALARS_POLICY}", env)
    obs, info = env.reset(seed=0)
    draws = {}
    for seed in (1, 1, 2):
        agent.reset(seed=seed)
        draws.setdefault(seed, []).append([agent.act(obs, info) for _ in range(200)])
    assert draws[1][0] == draws[1][1]
    p_mix = float(agent.action_probs(obs)[1])
    assert np.mean(draws[1][0] + draws[2][0]) == pytest.approx(p_mix, abs=0.1)
    env.close()


@pytest.mark.parametrize("name, match", [
    (f"dqn-median:{SCALARS_POLICY}", "needs a stochastic policy"),
    (f"ppo-nearest:{SCALARS_POLICY}", "unknown agent"),
])
def test_decodings_are_refused_where_they_mean_nothing(name, match):
    from agents import make_agent

    env = _scalars_env()
    with pytest.raises(ValueError, match=match):
        make_agent(name, env)
    env.close()


def test_median_decoding_needs_wait_or_mix_actions(tmp_path):
    """Flow-v0's actions are flows (a Box): there is no time to mix to take a median of."""
    from agents import make_agent

    env = _env("conjugation_env/Flow-v0")
    with pytest.raises(ValueError, match=r"Discrete\(2\) wait/mix"):
        make_agent("ppo-median:training/policies/flow_v0_ppo_terminal.zip", env)
    env.close()
