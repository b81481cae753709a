"""A few hundred PPO steps, saved, loaded behind SB3Policy, evaluated against untouched."""

from __future__ import annotations

import csv
import json
import math

import pytest

pytest.importorskip("stable_baselines3")

ENV = "conjugation_env/Mixing-v0"
KW = {"flat_obs": True, "start_minutes": 10.0, "end_minutes": 30.0, "decision_minutes": 5.0}


def test_train_save_load_evaluate(tmp_path):
    import torch

    from agents import SB3Policy, make_agent
    from conjugation_env.envs import make
    from conjugation_env.evaluate import SUMMARY_COLUMNS, evaluate
    from training.train import load_hyperparams, train

    torch.set_num_threads(1)
    assert load_hyperparams("ppo", ENV)["policy"] == "MultiInputPolicy"  # the shipped YAML
    hp = {"policy": "MlpPolicy", "n_steps": 32, "batch_size": 32, "n_epochs": 1,
          "env_kwargs": KW}
    path = train(ENV, "ppo", timesteps=256, n_envs=1, seed=1, out=tmp_path / "train",
                 hyperparams=hp, eval_freq=128, eval_episodes=2, save_freq=128,
                 progress_bar=False, verbose=0, echo=lambda s: None)
    assert path.is_file() and (path.parent / "best" / "best_model.zip").is_file()

    env = make(ENV, **KW)
    agent = make_agent(f"ppo:{path}", env)
    assert isinstance(agent, SB3Policy)
    obs, info = env.reset(seed=10_000)
    assert env.action_space.contains(agent.act(obs, info))
    env.close()

    out = tmp_path / "eval"
    res = evaluate(ENV, ["untouched", f"ppo:{path}"], episodes=2, out=out, env_kwargs=KW,
                   echo=None)
    with open(out / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * 2
    assert {int(r["seed"]) for r in rows} == {10_000, 10_001}
    with open(out / "summary.csv") as f:
        summary = list(csv.DictReader(f))
    assert tuple(summary[0]) == SUMMARY_COLUMNS
    assert [s["policy"] for s in summary] == ["untouched", f"ppo:{path}"]
    for s in res["summary"]:
        for k in ("mean_Y", "sd_Y", "ci95_low", "ci95_high", "gain_Y", "mean_return"):
            assert math.isfinite(s[k]), (s["policy"], k)
        assert s["ci95_low"] <= s["mean_Y"] <= s["ci95_high"]
    assert res["summary"][0]["gain_Y"] == 0.0
    assert json.loads((out / "results.json").read_text())["seeds"] == [10_000, 10_001]
    assert "| untouched | 2 |" in (out / "summary.md").read_text()
    assert (out / "final_Y.png").stat().st_size > 0


def test_cli_evaluate_and_train_help(tmp_path):
    from click.testing import CliRunner

    from conjugation_env.cli import main

    r = CliRunner().invoke(main, ["evaluate", ENV, "--policies", "schedule", "--episodes", "2",
                                  "--out", str(tmp_path), "--env-kwargs", json.dumps(KW)])
    assert r.exit_code == 0, r.output
    assert "| schedule | 2 |" in r.output and "| untouched | 2 |" in r.output
    r = CliRunner().invoke(main, ["train", "--help"])  # forwarded to training.train's argparse
    assert r.exit_code == 0 and "--algo" in r.output, r.output
