"""Pickling, vector envs (gymnasium AsyncVectorEnv, SB3 SubprocVecEnv) and rendering."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

from conjugation_env.envs import MixingEnv

from .conftest import SHORT, SHORT_STEPS, make_short


def _mixing():
    import gymnasium as gym

    import conjugation_env  # noqa: F401

    return gym.make("conjugation_env/Mixing-v0", max_episode_steps=SHORT_STEPS, **SHORT)


def test_pickle_round_trip_mid_episode_continues_identically():
    env = MixingEnv(**SHORT)
    assert pickle.loads(pickle.dumps(env)).sim is None  # before reset too
    env.reset(seed=2)
    env.step(0)
    copy = pickle.loads(pickle.dumps(env))
    assert copy.sim is not env.sim and copy.sim.iteration == env.sim.iteration
    for a in (1, 0):
        oa, ra, *_ = env.step(a)
        ob, rb, *_ = copy.step(a)
        assert ra == rb and all(np.array_equal(oa[k], ob[k]) for k in oa)
    wrapped = make_short("conjugation_env/Flow-v0")
    wrapped.reset(seed=0)
    again = pickle.loads(pickle.dumps(wrapped))
    assert again.unwrapped.sim.iteration == wrapped.unwrapped.sim.iteration
    assert again.step(np.array([0.0], np.float32))[0]["grid"].shape == (3, 36, 36)


def test_async_vector_env_of_two_steps():
    envs = gym.vector.AsyncVectorEnv([_mixing, _mixing])
    try:
        obs, infos = envs.reset(seed=[0, 1])
        assert obs["grid"].shape == (2, 3, 36, 36) and obs["scalars"].shape == (2, 8)
        for _ in range(SHORT_STEPS):
            obs, rew, term, trunc, infos = envs.step(np.array([0, 1]))
        assert rew.shape == (2,) and term.all()   # TimeLimit marks the same step truncated
        assert list(infos["mixes_used"]) == [0, 1]
    finally:
        envs.close()


def test_sb3_subproc_vec_env_steps():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import SubprocVecEnv

    envs = SubprocVecEnv([_mixing, _mixing])
    try:
        envs.seed(0)
        obs = envs.reset()
        assert obs["grid"].shape == (2, 3, 36, 36)
        obs, rew, done, infos = envs.step(np.array([1, 0]))
        assert rew.shape == (2,) and [i["mixed"] for i in infos] == [True, False]
    finally:
        envs.close()


def test_rgb_array_frames():
    env = make_short("conjugation_env/Flow-v0", render_mode="rgb_array", render_width=240)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (80, 240, 3)  # traps is 600 x 200
    assert env.metadata["render_fps"] > 0


def test_render_without_a_mode_warns_and_returns_none():
    env = MixingEnv(**SHORT)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_human_mode_draws_into_a_figure_and_close_closes_it():
    import matplotlib.pyplot as plt

    before = set(plt.get_fignums())
    env = MixingEnv(**SHORT, render_mode="human", render_width=64)
    env.reset(seed=0)
    env.step(0)
    opened = set(plt.get_fignums()) - before
    assert len(opened) == 1  # one window, refreshed at every reset and step
    env.close()
    env.close()
    assert set(plt.get_fignums()) == before


def test_record_video_writes_a_file(tmp_path):
    pytest.importorskip("moviepy", reason="gymnasium's RecordVideo needs moviepy")
    from gymnasium.wrappers import RecordVideo

    env = make_short("conjugation_env/Mixing-v0", render_mode="rgb_array", render_width=128)
    env = RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda k: True,
                      disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        done = term or trunc
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 0
