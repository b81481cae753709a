"""``strains_v0.sb3_vec_env``: SuperSuit's parameter-sharing vector env for SB3, without the
"render_mode attribute is not defined" warning SB3's wrappers gave around it."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("supersuit", reason="sb3_vec_env needs supersuit (pip install -e '.[dev]')")
pytest.importorskip("stable_baselines3", reason="sb3_vec_env needs stable-baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize  # noqa: E402

from conjugation_env import strains_v0  # noqa: E402

SHORT = {"scene": "plain", "start_minutes": 10.0, "end_minutes": 30.0, "decision_minutes": 10.0,
         "grid_shape": 4, "flat_obs": True}
NO_RENDER_MODE = r"The `render_mode` attribute is not defined"


def test_sb3_wrappers_and_ppo_see_the_render_mode_without_warning():
    """The training path (VecMonitor, VecNormalize, PPO) with that warning as an error."""
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message=NO_RENDER_MODE)
        vec = VecMonitor(strains_v0.sb3_vec_env(strains_v0.parallel_env(**SHORT), 2))
        assert VecNormalize(vec).render_mode is None
        assert vec.num_envs == 4 and vec.get_attr("render_mode") == [None] * 4
        assert vec.get_attr("render_mode", [1, 3]) == [None, None]
        obs = vec.reset()
        assert obs.shape == (4, 4 * 4 * 4 + 14)
        _, rewards, dones, _ = vec.step(np.zeros((4, 2), np.float32))
        assert rewards.shape == dones.shape == (4,)
        PPO("MlpPolicy", vec, n_steps=4, batch_size=8, n_epochs=1,
            policy_kwargs={"net_arch": [8]}).learn(16)


def test_a_rendering_env_passes_its_render_mode_on():
    par = strains_v0.parallel_env(**SHORT, render_mode="rgb_array", render_width=64)
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message=NO_RENDER_MODE)
        vec = VecMonitor(strains_v0.sb3_vec_env(par))
    assert vec.render_mode == "rgb_array"


def test_supersuits_own_sb3_wrapper_is_what_warned():
    """The cause: SuperSuit's concatenated env has no get_attr (remove the repair once
    this stops warning)."""
    import supersuit as ss

    vec = ss.pettingzoo_env_to_vec_env_v1(strains_v0.black_death(
        strains_v0.parallel_env(**SHORT)))
    vec = ss.concat_vec_envs_v1(vec, 1, num_cpus=0, base_class="stable_baselines3")
    with pytest.warns(UserWarning, match=NO_RENDER_MODE):
        VecMonitor(vec)
