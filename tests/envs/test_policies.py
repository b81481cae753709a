"""SB3 policies consume the observations: MLP (flat and Dict) and a CNN on the grid."""

from __future__ import annotations

import numpy as np
import pytest

from .conftest import make_short

pytest.importorskip("stable_baselines3", reason="the policy tests need stable-baselines3")


@pytest.mark.parametrize("policy,flat_obs,cnn", [
    ("MlpPolicy", True, False),            # one flat Box -> MLP
    ("MultiInputPolicy", False, False),    # Dict, the float grid flattened -> MLP
    ("MultiInputPolicy", False, True),     # Dict, NatureCNN on the (3, 36, 36) grid
])
def test_ppo_builds_learns_a_little_and_predicts(policy, flat_obs, cnn):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.torch_layers import NatureCNN

    torch.set_num_threads(1)
    env = make_short("conjugation_env/Mixing-v0", flat_obs=flat_obs)
    kwargs = {"normalize_images": False} if cnn else {}
    model = PPO(policy, env, n_steps=4, batch_size=4, n_epochs=1, policy_kwargs=kwargs,
                seed=0, device="cpu")
    extractor = model.policy.features_extractor
    if cnn:
        assert isinstance(extractor.extractors["grid"], NatureCNN)
    model.learn(total_timesteps=4)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(np.asarray(action).item())
    env.close()
