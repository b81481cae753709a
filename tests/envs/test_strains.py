"""``strains_v0``: the PettingZoo env with one agent per strain (conjugation_env.envs.strains).

Short episodes throughout (a few decisions of 5-10 simulated minutes), small
grids and small frames, so that the whole file runs in seconds.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

pytest.importorskip("pettingzoo", reason="strains_v0 needs pettingzoo (pip install -e '.[dev]')")

from gymnasium.utils.env_checker import data_equivalence  # noqa: E402
from pettingzoo.test import parallel_api_test, parallel_seed_test, render_test  # noqa: E402

from conjugation_env import strains_v0  # noqa: E402
from conjugation_env.sim.scene import load_scene, scene_from_mapping  # noqa: E402

#: Three decisions of 5 simulated minutes after 10 minutes of growth, an 8 x 8 grid.
SHORT = {"start_minutes": 10.0, "end_minutes": 25.0, "decision_minutes": 5.0, "grid_shape": 8,
         "render_width": 96}
SHORT_STEPS = 3
#: Fast, frequent transfers in the contact scene.
TRANSFER_PARAMETERS = {"p_d": 0.2, "c_time": 20}


def _contact_scene(doomed: bool = False):
    """The plain surface with two donor strains in rows touching a row of recipients
    (so that transfers start at once); ``doomed`` adds a recipient strain placed
    inside the wash-out margin of the left edge, gone after one iteration."""
    src = copy.deepcopy(dict(load_scene("plain").source))
    row = {"orientation": 0, "placement": "lattice", "elongation": "random"}
    src["populations"] = [
        {"strain": "donor_a", "role": "donor", "count": 5, "region": [100, 290, 300, 300.5],
         **row},
        {"strain": "recipient", "role": "recipient", "count": 10,
         "region": [100, 299, 500, 309.5], **row},
        {"strain": "donor_b", "role": "donor", "count": 5, "region": [300, 290, 500, 300.5],
         **row},
    ]
    if doomed:
        src["populations"].append({"strain": "doomed", "role": "recipient", "count": 2,
                                   "region": [2, 200, 8, 400], "orientation": 90})
    return scene_from_mapping(src, name="contact_doomed" if doomed else "contact")


@pytest.fixture(scope="module")
def contact_scene():
    return _contact_scene()


@pytest.fixture(scope="module")
def doomed_scene():
    return _contact_scene(doomed=True)


def _short(**kwargs):
    return strains_v0.parallel_env(**{**SHORT, **kwargs})


def _actions(env, rng):
    return {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}


def _effort_growth(effort_action, growth_action):
    return np.array([effort_action, growth_action], dtype=np.float32)


# --------------------------------------------------------------------------
# PettingZoo's own tests
# --------------------------------------------------------------------------
def test_parallel_api_traps():
    env = _short()
    assert env.metadata["name"] == "strains_v0" and env.metadata["is_parallelizable"]
    assert env.possible_agents == [f"strain_{k}" for k in range(6)]
    parallel_api_test(env, num_cycles=SHORT_STEPS + 2)


def test_parallel_api_with_a_dying_strain(doomed_scene):
    parallel_api_test(_short(scene=doomed_scene, start_minutes=0.0, end_minutes=15.0,
                             flat_obs=True), num_cycles=5)


def test_parallel_seed_test():
    parallel_seed_test(lambda: _short(scene="plain"), num_cycles=SHORT_STEPS)


def test_render_test():
    render_test(lambda render_mode=None: strains_v0.env(render_mode=render_mode, scene="plain",
                                                        **SHORT))


def test_rgb_array_frames():
    env = _short(render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[1] == SHORT["render_width"]


# --------------------------------------------------------------------------
# Spaces and observations
# --------------------------------------------------------------------------
def test_spaces_are_cached_and_observations_fit():
    env = _short()
    obs, infos = env.reset(seed=1)
    h, w = 8, 8
    for agent in env.possible_agents:
        assert env.observation_space(agent) is env.observation_space(agent)
        assert env.action_space(agent) is env.action_space(agent)
        assert env.action_space(agent).shape == (2,)
        space = env.observation_space(agent)
        assert space["grid"].shape == (4, h, w) and space["scalars"].shape == (14,)
        assert space.contains(obs[agent])
        assert infos[agent]["strain"] == env.scene.strains[int(agent.split("_")[1])]
    obs, *_ = env.step(_actions(env, np.random.default_rng(0)))
    # the own-strain channels of all agents add up to the three role channels
    own = sum(obs[a]["grid"][3] for a in env.possible_agents)
    np.testing.assert_allclose(own, obs["strain_0"]["grid"][:3].sum(axis=0), atol=1e-5)
    assert all(env.observation_space(a).contains(obs[a]) for a in obs)
    # scalars: donor flag and index
    assert obs["strain_0"]["scalars"][10] == 1.0 and obs["strain_1"]["scalars"][10] == 0.0
    assert obs["strain_0"]["scalars"][13] == 0.0 and obs["strain_5"]["scalars"][13] == 1.0


def test_flat_observation():
    env = _short(scene="plain", flat_obs=True)
    obs, _ = env.reset(seed=2)
    space = env.observation_space("strain_0")
    assert space.shape == (4 * 8 * 8 + 14,) and space.contains(obs["strain_0"])
    dict_env = _short(scene="plain")
    dict_obs, _ = dict_env.reset(seed=2)
    d = dict_obs["strain_0"]
    np.testing.assert_array_equal(obs["strain_0"],
                                  np.concatenate([d["grid"].ravel(), d["scalars"]]))
    assert env.state().shape == env.state_space.shape


# --------------------------------------------------------------------------
# Determinism and pickling
# --------------------------------------------------------------------------
def _trajectory(env, seed, steps):
    """Reset and step with fixed random actions; ``cache_hit`` (not part of the
    trajectory) is left out of the reset infos."""
    rng = np.random.default_rng(123)
    obs, infos = env.reset(seed=seed)
    for info in infos.values():
        info.pop("cache_hit")
    out = [(obs, infos)]
    for _ in range(steps):
        if not env.agents:
            break
        out.append(env.step(_actions(env, rng)))
    return out


def test_identical_seeds_identical_trajectories():
    a, b = _short(), _short()
    ta, tb = _trajectory(a, 5, SHORT_STEPS), _trajectory(b, 5, SHORT_STEPS)
    assert data_equivalence(ta, tb)
    # the same env again (a reset-cache hit) and a new seed
    assert data_equivalence(_trajectory(a, 5, SHORT_STEPS), ta)
    assert a.cache_info()["hits"] >= 1 and a.core is a.engine
    other = _trajectory(a, 6, 1)
    assert other[0][1]["strain_0"]["sim_seed"] != ta[0][1]["strain_0"]["sim_seed"]


def test_pickled_env_continues_alike():
    env = _short(scene="plain")
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    env.step(_actions(env, rng))
    twin = pickle.loads(pickle.dumps(env))
    actions = _actions(env, rng)
    assert data_equivalence(env.step(actions), twin.step(actions))


# --------------------------------------------------------------------------
# Actions
# --------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [np.array([1.5, 0.0], np.float32), np.array([np.nan, 0.0]),
                                 np.zeros(3, np.float32), "fast", [True, False]])
def test_bad_actions_raise_naming_agent_and_space(bad):
    env = _short(scene="plain")
    env.reset(seed=0)
    iteration = env.sim.iteration
    actions = {"strain_0": np.zeros(2, np.float32), "strain_1": bad}
    with pytest.raises(ValueError, match=r"strain_1.*Box\(-1\.0, 1\.0, \(2,\), float32\)"):
        env.step(actions)
    assert env.sim.iteration == iteration  # nothing simulated


def test_missing_and_unknown_agents():
    env = _short(scene="plain")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="strain_1"):
        env.step({"strain_0": np.zeros(2, np.float32)})
    with pytest.raises(ValueError, match="strain_9"):
        env.step({"strain_0": np.zeros(2), "strain_1": np.zeros(2), "strain_9": np.zeros(2)})


def test_bad_kwargs():
    with pytest.raises(ValueError, match="reward_mode"):
        strains_v0.parallel_env(reward_mode="selfish")
    with pytest.raises(ValueError, match="burden"):
        strains_v0.parallel_env(burden=1.5)
    with pytest.raises(ValueError, match="max_effort"):
        strains_v0.parallel_env(max_effort=0.0)


def test_burden_formula(contact_scene):
    env = _short(scene=contact_scene, start_minutes=0.0, end_minutes=20.0,
                 parameters=TRANSFER_PARAMETERS, burden=0.4, max_effort=3.0)
    env.reset(seed=0)
    # donor strain: f = 1; effort (0.2+1)/2*3 = 1.8, g = (0.5+1)/2 = 0.75
    actions = {a: _effort_growth(0.2, 0.5) for a in env.agents}
    _, _, _, _, infos = env.step(actions)
    donor, recipient = infos["strain_0"], infos["strain_1"]
    assert donor["effort"] == pytest.approx(1.8) and donor["growth_modulation"] == 0.75
    assert donor["growth_chance"] == pytest.approx(0.75 * (1 - 0.4 * 1.8 / 3.0))
    assert env.sim.strain_conjugation[0] == pytest.approx(1.8)
    assert env.sim.strain_growth[0] == pytest.approx(donor["growth_chance"])
    assert recipient["growth_chance"] == 0.75  # no carrier at the decision instant
    # next decision: the recipient strain's carrier share as of the step's start
    f = recipient["plasmid_cells"] / recipient["cells"]
    _, _, _, _, infos = env.step(actions)
    assert infos["strain_1"]["growth_chance"] == pytest.approx(0.75 * (1 - 0.4 * f * 1.8 / 3.0))


# --------------------------------------------------------------------------
# Rewards
# --------------------------------------------------------------------------
def test_cooperative_return_is_the_rise_in_y_without_a_burden_price(contact_scene):
    env = _short(scene=contact_scene, start_minutes=0.0, end_minutes=30.0,
                 decision_minutes=10.0, parameters=TRANSFER_PARAMETERS, burden_price=0.0)
    _, infos = env.reset(seed=0)
    y0 = infos["strain_0"]["Y"]
    returns = dict.fromkeys(env.agents, 0.0)
    rng = np.random.default_rng(0)
    while env.agents:
        _, rewards, terminations, truncations, infos = env.step(_actions(env, rng))
        assert len(set(rewards.values())) == 1  # shared
        for a, r in rewards.items():
            returns[a] += r
    # the last decision is the task's end: terminated, never truncated
    assert all(terminations.values()) and not any(truncations.values())
    y1 = infos["strain_0"]["Y"]
    assert y1 > y0
    for a in returns:
        assert returns[a] == pytest.approx(y1 - y0, abs=1e-12)


def test_cooperative_reward_charges_the_growth_the_burden_cost(contact_scene):
    """reward = dY - burden_price * lost / (length * N): ``lost`` the growth opportunities
    of each strain in the step times the chance the burden took away."""
    env = _short(scene=contact_scene, start_minutes=0.0, end_minutes=40.0,
                 decision_minutes=20.0, parameters=TRANSFER_PARAMETERS)
    assert env.burden_price == 0.5  # the default
    _, infos = env.reset(seed=0)
    sim = env.sim
    y0, trials0, cells0 = infos["strain_0"]["Y"], sim.growth_trials_by_strain.copy(), sim.cells.n
    full = {a: _effort_growth(1, 1) for a in env.agents}  # max effort, growth 1
    _, rewards, _, _, infos = env.step(full)
    chance = np.array([infos[a]["growth_chance"] for a in env.possible_agents])
    lost = (sim.growth_trials_by_strain - trials0) * (1.0 - chance)
    assert lost.sum() > 0
    assert [infos[a]["growth_lost"] for a in env.possible_agents] == pytest.approx(lost)
    charge = 0.5 * lost.sum() / (sim.params.length * cells0)
    assert infos["strain_0"]["burden_charge"] == pytest.approx(charge)
    y1 = infos["strain_0"]["Y"]
    for r in rewards.values():
        assert r == pytest.approx(y1 - y0 - charge, abs=1e-12)
    # effort 0 costs no growth, so the reward is the rise in Y alone
    y0 = y1
    _, rewards, _, _, infos = env.step({a: _effort_growth(-1, 1) for a in env.agents})
    assert all(i["growth_lost"] == 0.0 and i["burden_charge"] == 0.0 for i in infos.values())
    assert set(rewards.values()) == {infos["strain_0"]["Y"] - y0}
    with pytest.raises(ValueError, match=r"burden_price=-1: expected a finite number >= 0"):
        strains_v0.parallel_env(burden_price=-1)


def test_competitive_rewards(contact_scene):
    env = _short(scene=contact_scene, start_minutes=0.0, end_minutes=30.0,
                 decision_minutes=10.0, parameters=TRANSFER_PARAMETERS,
                 reward_mode="competitive")
    totals = {"transfers_b": 0, "reward_b": 0.0}
    for seed in range(2):
        env.reset(seed=seed)
        while env.agents:
            before = env.sim.conjugations
            # donor_a (strain_0) makes no effort; donor_b (strain_2) the most
            actions = {"strain_0": _effort_growth(-1, 1), "strain_1": _effort_growth(0, 1),
                       "strain_2": _effort_growth(1, 1)}
            _, rewards, _, _, infos = env.step(actions)
            made = env.sim.conjugations - before
            at_risk = sum(i["at_risk"] for i in infos.values())
            assert sum(i["transfers"] for i in infos.values()) == made
            assert sum(i["conversions"] for i in infos.values()) == made
            assert infos["strain_0"]["transfers"] == 0 and rewards["strain_0"] == 0.0
            assert rewards["strain_2"] == pytest.approx(
                infos["strain_2"]["transfers"] / max(1, at_risk))
            rec = infos["strain_1"]
            assert rewards["strain_1"] == pytest.approx(-rec["conversions"]
                                                        / max(1, rec["at_risk"]))
            assert -1.0 <= rewards["strain_1"] <= 0.0 <= rewards["strain_2"] <= 1.0
            totals["transfers_b"] += infos["strain_2"]["transfers"]
            totals["reward_b"] += rewards["strain_2"]
    assert totals["transfers_b"] > 0 and totals["reward_b"] > 0.0


# --------------------------------------------------------------------------
# Dead strains
# --------------------------------------------------------------------------
def test_a_strain_that_dies_is_terminated_and_removed(doomed_scene):
    env = _short(scene=doomed_scene, start_minutes=0.0, end_minutes=15.0)
    _, infos = env.reset(seed=0)
    assert env.agents == env.possible_agents and infos["strain_3"]["cells"] == 2
    actions = {a: np.zeros(2, np.float32) for a in env.agents}
    obs, rewards, terminations, truncations, infos = env.step(actions)
    assert terminations == {"strain_0": False, "strain_1": False, "strain_2": False,
                            "strain_3": True}
    assert not any(truncations.values())
    assert "strain_3" in obs and infos["strain_3"]["cells"] == 0
    assert not obs["strain_3"]["grid"][3].any()
    assert env.agents == ["strain_0", "strain_1", "strain_2"]
    obs, *_ = env.step(actions)  # an action for the dead agent is ignored
    assert set(obs) == {"strain_0", "strain_1", "strain_2"}


def test_a_strain_extinct_at_reset_terminates_at_the_first_step(doomed_scene):
    env = _short(scene=doomed_scene, start_minutes=5.0, end_minutes=15.0)
    obs, infos = env.reset(seed=0)
    assert "strain_3" in env.agents and infos["strain_3"]["cells"] == 0
    _, _, terminations, _, _ = env.step({a: np.zeros(2, np.float32) for a in env.agents})
    assert terminations["strain_3"] and "strain_3" not in env.agents


# --------------------------------------------------------------------------
# Parameter sharing: SuperSuit vector env + SB3 PPO
# --------------------------------------------------------------------------
def _vec_env(par_env):
    ss = pytest.importorskip("supersuit")
    vec = ss.pettingzoo_env_to_vec_env_v1(strains_v0.black_death(par_env))
    return ss.concat_vec_envs_v1(vec, 1, num_cpus=0, base_class="stable_baselines3")


def test_black_death_vector_env_ends_and_resets_episodes(doomed_scene):
    par = _short(scene=doomed_scene, start_minutes=0.0, end_minutes=15.0, flat_obs=True)
    vec = _vec_env(par)
    assert vec.num_envs == 4
    obs = vec.reset()
    assert obs.shape == (4, 4 * 8 * 8 + 14)
    zero = np.zeros((4, 2), np.float32)
    for step in range(1, 2 * SHORT_STEPS + 1):
        obs, rewards, dones, infos = vec.step(zero)
        if step % SHORT_STEPS == 1:  # the doomed strain's last, real observation
            assert not dones.any()
            assert obs[3].any() and not obs[3][3 * 64:4 * 64].any()  # own channel empty
        elif step % SHORT_STEPS:  # then it is black: zero observation and reward
            assert not dones.any()
            assert not obs[3].any() and rewards[3] == 0.0
        else:  # the episode end reaches the vector env, which resets
            assert dones.all()
            assert "terminal_observation" in infos[0]
            # no time-limit mark: SB3 bootstraps no value beyond the task's end
            assert not any(i.get("TimeLimit.truncated", False) for i in infos)
            assert obs[3].any()  # the new episode's doomed strain, alive again
    vec.close()


def test_parameter_sharing_ppo_smoke():
    pytest.importorskip("supersuit")
    pytest.importorskip("stable_baselines3")
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed

    torch.set_num_threads(1)
    par = _short(scene="traps", flat_obs=True, grid_shape=6, end_minutes=40.0,
                 decision_minutes=10.0, initial_states=2, reward_mode="competitive")
    # PPO(seed=...) would call the vector env's seed(), which SuperSuit's lacks:
    # seed torch/numpy here and the env's generator by one reset
    set_random_seed(0)
    par.reset(seed=0)
    vec = _vec_env(par)
    assert vec.num_envs == 6  # one slot per strain, one shared policy
    model = PPO("MlpPolicy", vec, n_steps=32, batch_size=64, n_epochs=2, device="cpu",
                policy_kwargs={"net_arch": [32, 32]})
    model.learn(total_timesteps=384)
    assert model.num_timesteps >= 384
    action, _ = model.predict(vec.reset(), deterministic=True)
    assert action.shape == (6, 2)
    vec.close()
