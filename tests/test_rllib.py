"""RLlib PPO smoke test: a few hundred steps on Mixing-v0 and strains_v0, checkpoint,
``rllib:PATH`` behind the agents interface, and the same ``evaluate`` command."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

pytest.importorskip("ray.rllib", reason="the RLlib smoke test needs ray[rllib] "
                    "(pip install 'conjugation_env[rllib]')")

MIXING = "conjugation_env/Mixing-v0"
KW = {"start_minutes": 10.0, "end_minutes": 30.0, "decision_minutes": 5.0}
#: Tiny PPO: 64 env steps per iteration, one epoch, one small layer.
HP = {"train_batch_size_per_learner": 64, "minibatch_size": 32, "num_epochs": 1,
      "model": {"fcnet_hiddens": [16]}}


@pytest.fixture(scope="module")
def local_ray():
    import ray
    import torch

    torch.set_num_threads(1)
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield ray
    ray.shutdown()


def test_mixing_train_checkpoint_evaluate(tmp_path, local_ray):
    from agents import make_agent
    from agents.rllib import RLlibPolicy
    from conjugation_env.envs import make
    from training.evaluate import evaluate
    from training.rllib_train import load_rllib_hyperparams, train_rllib

    assert load_rllib_hyperparams(MIXING)["env_kwargs"]["flat_obs"] is True  # shipped YAML
    ckpt = train_rllib(MIXING, iterations=2, env_runners=1, seed=1, out=tmp_path / "train",
                       env_kwargs=KW, hyperparams=HP, echo=lambda s: None)
    assert (ckpt / "rllib_checkpoint.json").is_file()
    run_dir = ckpt.parent
    with open(run_dir / "progress.csv") as f:
        progress = list(csv.DictReader(f))
    assert [int(r["iteration"]) for r in progress] == [1, 2]
    assert float(progress[-1]["env_steps"]) >= 128
    config = json.loads((run_dir / "config.json").read_text())
    assert config["env_kwargs"] == {"flat_obs": True, **KW} and config["seed"] == 1

    env = make(MIXING, flat_obs=True, **KW)
    agent = make_agent(f"rllib:{ckpt}", env)
    assert isinstance(agent, RLlibPolicy)
    obs, info = env.reset(seed=10_000)
    action = agent.act(obs, info)
    assert env.action_space.contains(action) and action == agent.act(obs, info)
    dict_env = make(MIXING, **KW)  # not what it was trained on: a clear refusal
    with pytest.raises(ValueError, match="flat_obs"):
        agent.act(*dict_env.reset(seed=0))
    env.close()
    dict_env.close()

    out = tmp_path / "eval"
    res = evaluate(MIXING, ["untouched", f"rllib:{ckpt}"], episodes=2, out=out,
                   env_kwargs={**KW, "flat_obs": True}, echo=None)
    assert [s["policy"] for s in res["summary"]] == ["untouched", f"rllib:{ckpt}"]
    assert all(s["n"] == 2 and np.isfinite(s["mean_Y"]) for s in res["summary"])
    assert (out / "summary.md").read_text().count("| rllib:") == 1


def test_strains_parameter_sharing_checkpoint(tmp_path, local_ray):
    from agents.rllib import RLlibPolicy
    from conjugation_env import strains_v0
    from training.rllib_train import SHARED_MODULE, make_rllib_env, train_rllib

    wrapped = make_rllib_env("strains_v0", {"flat_obs": True, **KW})
    assert len(wrapped.possible_agents) == 6  # traps: six strains
    wrapped.close()
    ckpt = train_rllib("strains_v0", iterations=1, env_runners=0, out=tmp_path, env_kwargs=KW,
                       hyperparams={**HP, "train_batch_size_per_learner": 96},
                       echo=lambda s: None)
    assert json.loads((ckpt.parent / "config.json").read_text())["module_id"] == SHARED_MODULE
    policy = RLlibPolicy(ckpt)  # the shared module acts for every strain
    env = strains_v0.parallel_env(flat_obs=True, **KW)
    obs, infos = env.reset(seed=10_000)
    actions = {a: policy.act(obs[a], infos[a]) for a in env.agents}
    for a, act in actions.items():
        assert env.action_space(a).contains(act), (a, act)
    env.step(actions)
    env.close()
    # and through the evaluate command, against the model's own behaviour
    from training.evaluate import evaluate

    res = evaluate("strains_v0", [f"rllib:{ckpt}"], episodes=2, out=tmp_path / "ev",
                   env_kwargs={"flat_obs": True, **KW}, echo=None)
    assert [s["policy"] for s in res["summary"]] == ["untouched", f"rllib:{ckpt}"]
    assert all(0.0 <= e["final_Y"] <= 1.0 for e in res["episodes"])
    assert res["pairwise"][0]["wins"] + res["pairwise"][0]["ties"] + \
        res["pairwise"][0]["losses"] == 2
