"""Actions, rewards, the mix budget, observations, determinism and bad input."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from conjugation_env.envs import ConjugationEnv, FlowEnv, MixingEnv
from conjugation_env.envs.observation import SCALAR_NAMES, role_grid

from .conftest import SHORT, make_short


def _rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info["Y"])]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, info["Y"]))
    return out


def _same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    return np.array_equal(a, b)


@pytest.mark.parametrize("env_cls,actions", [
    (MixingEnv, [0, 1, 0]),
    (FlowEnv, [np.array([0.8], np.float32), np.array([-1.0], np.float32),
               np.array([0.2], np.float32)]),
])
def test_identical_seeds_give_identical_trajectories(env_cls, actions):
    a, b = env_cls(**SHORT), env_cls(**SHORT)
    run_a, run_b = _rollout(a, 7, actions), _rollout(b, 7, actions)
    run_a2 = _rollout(a, 7, actions)  # the same env again: served from its reset cache
    for (oa, ra, ya), (ob, rb, yb), (oc, rc, yc) in zip(run_a, run_b, run_a2, strict=True):
        assert _same(oa, ob) and _same(oa, oc)
        assert ra == rb == rc and ya == yb == yc
    assert a.cache_hits == 1
    other = _rollout(b, 8, actions)
    assert not all(_same(x[0], y[0]) for x, y in zip(run_a, other, strict=True))


def test_return_is_final_minus_initial_y_and_the_budget_holds():
    env = MixingEnv(start_minutes=60.0, end_minutes=140.0, decision_minutes=20.0,
                    mix_budget=1)
    obs, info = env.reset(seed=3)
    y0, total, log = info["Y"], 0.0, []
    for a in [1, 1, 0, 1]:
        obs, r, term, trunc, info = env.step(a)
        total += r
        log.append((info["mixed"], info["mix_refused"], info["mixes_left"]))
        assert obs["scalars"][SCALAR_NAMES.index("mixes_left")] == info["mixes_left"]
    assert term and not trunc   # the task's end: terminal, nothing to bootstrap
    assert obs["scalars"][SCALAR_NAMES.index("progress")] == 1.0
    assert log == [(True, False, 0), (False, True, 0), (False, False, 0), (False, True, 0)]
    assert env.sim.mixes == 1 and info["mixes_used"] == 1
    assert math.isclose(total, info["Y"] - y0, abs_tol=1e-12)
    with pytest.raises(RuntimeError, match="episode is over"):
        env.step(0)


def test_mix_cost_is_charged_only_for_mixes_performed():
    env = MixingEnv(**SHORT, mix_budget=1, mix_cost=0.25)
    env.reset(seed=0)
    _, r1, *_, info1 = env.step(1)
    _, r2, *_, info2 = env.step(1)  # refused: nothing happens, nothing is charged
    assert info1["reward_terms"]["mix_cost"] == 0.25
    assert math.isclose(r1, info1["reward_terms"]["delta_Y"] - 0.25)
    assert info2["mix_refused"] and info2["reward_terms"]["mix_cost"] == 0.0
    assert r2 == info2["reward_terms"]["delta_Y"]


def test_flow_action_maps_onto_zero_to_max_flow_and_costs_energy():
    env = FlowEnv(**SHORT, max_flow=100.0, flow_cost=0.3)
    env.reset(seed=0)
    costs = []
    for a, flow in [(-1.0, 0.0), (0.0, 50.0), (1.0, 100.0)]:
        obs, r, term, trunc, info = env.step(np.array([a], np.float32))
        assert info["flow_strength"] == pytest.approx(flow)
        assert env.sim.flow_strength == pytest.approx(flow)
        assert obs["scalars"][SCALAR_NAMES.index("flow")] == pytest.approx(flow / 100.0)
        costs.append(info["reward_terms"]["flow_cost"] / info["step_minutes"])
        assert r == pytest.approx(info["reward_terms"]["delta_Y"]
                                  - info["reward_terms"]["flow_cost"])
        assert set(info["washed_out"]) == {"donor", "recipient", "transconjugant", "total"}
        assert info["washed_out_step"] >= 0
    assert costs[0] == 0.0 and costs[2] == pytest.approx(4 * costs[1])  # ~ flow squared
    env.reset(seed=0)
    total = sum(env.step(1.0)[4]["reward_terms"]["flow_cost"] for _ in range(3))
    assert total == pytest.approx(0.3)  # flow_cost: a whole episode at max_flow


def test_flow_plus_mix_thresholds_the_second_component():
    env = ConjugationEnv("traps", "flow+mix", **SHORT, mix_budget=2)
    assert env.action_space.shape == (2,)
    env.reset(seed=0)
    assert env.step(np.array([0.0, -0.5], np.float32))[4]["mixed"] is False
    assert env.step(np.array([0.0, 0.5], np.float32))[4]["mixed"] is True


def test_observation_layout_dict_and_flat_agree():
    d = ConjugationEnv("mixing", **SHORT, grid_shape=(8, 12))
    f = ConjugationEnv("mixing", **SHORT, grid_shape=(8, 12), flat_obs=True)
    od, info = d.reset(seed=1)
    of, _ = f.reset(seed=1)
    assert od["grid"].shape == (3, 8, 12) and od["grid"].dtype == np.float32
    assert of.shape == (3 * 8 * 12 + len(SCALAR_NAMES),) == f.observation_space.shape
    assert np.array_equal(of, np.concatenate([od["grid"].ravel(), od["scalars"]]))
    assert d.observation_space.contains(od) and f.observation_space.contains(of)
    s = od["scalars"]
    assert s[SCALAR_NAMES.index("progress")] == 0.0
    assert s[SCALAR_NAMES.index("Y")] == pytest.approx(info["Y"])
    # every role present has grid mass, none absent has
    mass = od["grid"].sum(axis=(1, 2))
    counts = info["counts"]
    for k, role in enumerate(("donor", "recipient", "transconjugant")):
        assert (mass[k] > 0) == (counts[role] > 0)


def test_grid_rows_run_from_the_top_of_the_domain():
    env = ConjugationEnv("mixing", **SHORT, grid_shape=4)
    env.reset(seed=0)
    sim = env.sim
    xy = sim.world.positions().copy()
    xy[:, 1] = 480.0  # everyone near the top wall
    xy[:, 0] = 40.0   # and the left one
    sim.world.set_positions(xy)
    grid = role_grid(sim, (4, 4))
    assert grid[:, 0, 0].sum() > 0 and grid[:, 1:, :].sum() == 0 and grid[:, :, 1:].sum() == 0


@pytest.mark.parametrize("action", [2, -1, 0.5, np.nan, True, "1", np.array([0, 1])])
def test_bad_discrete_actions_raise_a_clear_error(action):
    env = MixingEnv(**SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action=.*Discrete\(2\)"):
        env.step(action)


@pytest.mark.parametrize("action", [np.array([1.5], np.float32), np.array([np.nan], np.float32),
                                    np.array([0.1, 0.2]), -2.0, "x", None])
def test_bad_box_actions_raise_a_clear_error(action):
    env = FlowEnv(**SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action=.*Box\(-1\.0, 1\.0, \(1,\)"):
        env.step(action)


def test_nan_action_message_says_nan():
    env = gym.make("conjugation_env/Flow-v0", **SHORT, max_episode_steps=3)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([np.nan], np.float32))


def test_plain_numbers_are_accepted_as_box_actions():
    env = FlowEnv(**SHORT)
    env.reset(seed=0)
    assert env.step(0.0)[4]["flow_strength"] == pytest.approx(75.0)
    assert env.step([1.0])[4]["flow_strength"] == pytest.approx(150.0)


@pytest.mark.parametrize("kwargs,match", [
    ({"decision_minutes": 0}, "decision_minutes=0: expected a finite number > 0"),
    ({"decision_minutes": -5.0}, "decision_minutes"),
    ({"decision_minutes": 0.01}, "decision_minutes=0.01: expected at least one iteration"),
    ({"action_mode": "steer"}, "action_mode='steer': expected one of 'mix', 'flow', 'flow\\+mix'"),
    ({"action_mode": "flow"}, "action_mode='flow' needs a scene with the 'flow' effect"),
    ({"scene": "traps", "action_mode": "flow", "max_flow": 0.0}, "max_flow=0.0: expected"),
    ({"scene": "traps", "action_mode": "flow", "max_flow": math.inf}, "max_flow=inf"),
    ({"mix_budget": -1}, "mix_budget=-1: expected an integer >= 0"),
    ({"mix_budget": 1.5}, "mix_budget=1.5"),
    ({"grid_shape": 3}, r"grid_shape=3: expected .* in \[4, 512\]"),
    ({"grid_shape": (36, 2)}, "grid_shape"),
    ({"start_minutes": -1.0}, "start_minutes=-1.0: expected a finite number in \\[0, 1e\\+06\\]"),
    ({"start_minutes": 100.0, "end_minutes": 50.0}, "end_minutes=50.0"),
    ({"mix_cost": -0.1}, "mix_cost=-0.1"),
    ({"flow_cost": float("nan")}, "flow_cost=nan"),
    ({"cache_size": -1}, "cache_size=-1"),
    ({"render_mode": "ansi"}, "render_mode='ansi'"),
    ({"render_width": 101}, "render_width=101"),
    ({"parameters": {"p_d": 2.0}}, "p_d"),
    ({"scene": "no_such_scene"}, "no_such_scene"),
])
def test_bad_kwargs_raise_errors_naming_the_kwarg(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ConjugationEnv(**kwargs)


def test_presets_refuse_kwargs_they_fix():
    with pytest.raises(ValueError, match="action_mode"):
        MixingEnv(action_mode="flow")
    with pytest.raises(ValueError, match="mix_budget"):
        FlowEnv(mix_budget=1)


def test_step_before_reset_is_an_error():
    with pytest.raises(RuntimeError, match="reset"):
        MixingEnv(**SHORT).step(0)


def test_info_reports_what_the_brief_lists():
    env = make_short("conjugation_env/Mixing-v0", timing_info=True)
    _, info = env.reset(seed=0)
    assert {"Y", "counts", "washed_out", "mixes_used", "minutes", "cache_hit"} <= set(info)
    assert info["minutes"] == pytest.approx(SHORT["start_minutes"])
    *_, info = env.step(0)
    assert info["minutes"] == pytest.approx(SHORT["start_minutes"] + SHORT["decision_minutes"])
    assert info["step_minutes"] == pytest.approx(SHORT["decision_minutes"])
    assert info["sim_seconds"] > 0 and "physics" in info["stage_seconds"]
    assert env.unwrapped.last_step_seconds == info["sim_seconds"]


@pytest.mark.parametrize("env_id", ["conjugation_env/Mixing-v0", "conjugation_env/Flow-v0"])
def test_sb3_sees_the_episode_end_as_terminal_and_bootstraps_no_value(env_id):
    """The last decision is the task's end (Y is read there), so SB3's vector env must
    not report ``TimeLimit.truncated``: on a truncated episode SB3 adds the value of the
    last observation to the last reward, a value the episode does not have (with it,
    PPO learned never to mix)."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: make_short(env_id)])
    venv.seed(0)
    venv.reset()
    action = np.zeros((1,) + venv.action_space.shape, dtype=venv.action_space.dtype)
    dones = [False]
    while not dones[0]:
        _, _, dones, infos = venv.step(action)
    assert infos[0]["TimeLimit.truncated"] is False and "terminal_observation" in infos[0]
    venv.close()
