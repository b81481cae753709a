"""A few hundred PPO steps, saved, loaded behind SB3Policy, evaluated against untouched."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from tests.refusals import one_line_error

pytest.importorskip("stable_baselines3")

ENV = "conjugation_env/Mixing-v0"
ROOT = Path(__file__).resolve().parents[1]
KW = {"flat_obs": True, "start_minutes": 10.0, "end_minutes": 30.0, "decision_minutes": 5.0}


def assert_saved_model_acts(algo: str, path: Path) -> None:
    """The model saved at ``path`` loads behind ``algo:PATH`` as an SB3Policy and gives
    an action of the env's space on a held-out seed."""
    from agents import SB3Policy, make_agent
    from conjugation_env.envs import make

    env = make(ENV, **KW)
    agent = make_agent(f"{algo}:{path}", env)
    assert isinstance(agent, SB3Policy)
    obs, info = env.reset(seed=10_000)
    assert env.action_space.contains(agent.act(obs, info))
    env.close()


@pytest.mark.parametrize("env_id, name", [
    ("conjugation_env/Mixing-v0", "mixing_v0_ppo.zip"),
    ("conjugation_env/Mixing-v0", "mixing_v0_ppo_retrained.zip"),
    ("conjugation_env/Flow-v0", "flow_v0_ppo.zip"),
    ("conjugation_env/Flow-v0", "flow_v0_ppo_retrained.zip"),
])
def test_the_committed_policies_act_on_their_env(env_id, name):
    """Every committed Gymnasium policy the README evaluates loads behind ``ppo:PATH``
    and gives an action of its env's space (default kwargs) on a held-out seed."""
    from agents import SB3Policy, make_agent
    from conjugation_env.envs import make

    env = make(env_id)
    agent = make_agent(f"ppo:{ROOT / 'training' / 'policies' / name}", env)
    assert isinstance(agent, SB3Policy)
    obs, info = env.reset(seed=10_000)
    assert env.action_space.contains(agent.act(obs, info))
    env.close()


def test_train_save_load_evaluate(tmp_path):
    import torch

    from training.evaluate import SUMMARY_COLUMNS, evaluate
    from training.train import load_hyperparams, train

    torch.set_num_threads(1)
    assert load_hyperparams("ppo", ENV)["policy"] == "MultiInputPolicy"  # the shipped YAML
    hp = {"policy": "MlpPolicy", "n_steps": 32, "batch_size": 32, "n_epochs": 1,
          "env_kwargs": KW}
    path = train(ENV, "ppo", timesteps=256, n_envs=1, seed=1, out=tmp_path / "train",
                 hyperparams=hp, eval_freq=128, eval_episodes=2, save_freq=128,
                 progress_bar=False, verbose=0, echo=lambda s: None)
    assert path.is_file() and (path.parent / "best" / "best_model.zip").is_file()

    assert_saved_model_acts("ppo", path)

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
    pairs = res["pairwise"]
    assert [(p["policy"], p["reference"]) for p in pairs] == [(f"ppo:{path}", "untouched")]
    assert pairs[0]["wins"] + pairs[0]["ties"] + pairs[0]["losses"] == 2
    assert "| untouched | 2 |" in (out / "pairwise.md").read_text()


def test_dqn_trains_on_mixing_with_the_shipped_settings_and_acts(tmp_path):
    """The shipped DQN YAML for Mixing-v0 (a budget like PPO's, exploration decaying over
    half of it) trains a few hundred steps on a short episode grid, and the saved
    model acts behind ``dqn:PATH``."""
    import torch

    from training.train import load_hyperparams, train

    torch.set_num_threads(1)
    hp = load_hyperparams("dqn", ENV)
    assert hp["n_timesteps"] == 16000 and hp["gamma"] == 1.0
    assert hp["buffer_size"] >= hp["n_timesteps"]  # every transition of a run is kept
    hp.update(policy="MlpPolicy", learning_starts=32, env_kwargs=KW)
    path = train(ENV, "dqn", timesteps=192, seed=2, out=tmp_path / "train",
                 hyperparams=hp, eval_freq=96, eval_episodes=1, save_freq=96,
                 progress_bar=False, verbose=0, echo=lambda s: None)
    assert path.is_file()
    assert_saved_model_acts("dqn", path)


def test_cli_evaluate_and_train_help(tmp_path):
    from click.testing import CliRunner

    from conjugation_env.cli import main

    r = CliRunner().invoke(main, ["evaluate", ENV, "--policies", "schedule", "--episodes", "2",
                                  "--out", str(tmp_path), "--env-kwargs", json.dumps(KW)])
    assert r.exit_code == 0, r.output
    assert "| schedule | 2 |" in r.output and "| untouched | 2 |" in r.output
    # paired comparison against a second reference, on the same seeds
    r = CliRunner().invoke(main, ["evaluate", ENV, "--policies", "schedule:15", "--episodes",
                                  "3", "--references", "untouched,schedule", "--out",
                                  str(tmp_path / "p"), "--env-kwargs", json.dumps(KW)])
    assert r.exit_code == 0, r.output
    with open(tmp_path / "p" / "pairwise.csv") as f:
        pairs = list(csv.DictReader(f))
    assert {(p["policy"], p["reference"]) for p in pairs} == {
        ("schedule", "untouched"), ("schedule:15", "untouched"), ("untouched", "schedule"),
        ("schedule:15", "schedule")}
    for p in pairs:
        assert int(p["wins"]) + int(p["ties"]) + int(p["losses"]) == 3
        lo, mean, hi = float(p["ci95_low"]), float(p["mean_diff"]), float(p["ci95_high"])
        assert lo <= mean <= hi
    r = CliRunner().invoke(main, ["train", "--help"])  # forwarded to training.train's argparse
    assert r.exit_code == 0 and "--algo" in r.output, r.output


def test_resume_from_checkpoint_with_normalize(tmp_path):
    """--resume from a checkpoint picks up the VecNormalize statistics saved with it."""
    import torch
    from stable_baselines3 import PPO

    from agents.sb3 import find_vecnormalize
    from training.train import train

    torch.set_num_threads(1)
    hp = {"policy": "MlpPolicy", "n_steps": 32, "batch_size": 32, "n_epochs": 1,
          "env_kwargs": KW}
    common = dict(hyperparams=hp, n_envs=1, normalize=True, eval_freq=10_000, eval_episodes=1,
                  save_freq=64, progress_bar=False, verbose=0, echo=lambda s: None)
    first = train(ENV, "ppo", timesteps=64, seed=2, out=tmp_path / "a", **common)
    ckpt = first.parent / "checkpoints" / "ppo_64_steps.zip"
    assert ckpt.is_file()
    assert find_vecnormalize(ckpt) == ckpt.parent / "ppo_vecnormalize_64_steps.pkl"
    assert find_vecnormalize(first) == first.parent / "vecnormalize.pkl"
    resumed = train(ENV, "ppo", timesteps=64, seed=2, out=tmp_path / "b", resume=ckpt, **common)
    assert PPO.load(resumed, device="cpu").num_timesteps >= 128  # continued, not restarted
    (ckpt.parent / "ppo_vecnormalize_64_steps.pkl").unlink()
    (first.parent / "vecnormalize.pkl").unlink()
    with pytest.raises(FileNotFoundError, match="no VecNormalize statistics"):
        train(ENV, "ppo", timesteps=64, seed=2, out=tmp_path / "c", resume=ckpt, **common)
    with pytest.raises(FileNotFoundError, match="no such model file"):
        train(ENV, "ppo", timesteps=64, seed=2, out=tmp_path / "c", resume=tmp_path / "x.zip",
              **common)


def test_train_strains_shared_policy_and_evaluate(tmp_path):
    """The multi-agent script: one PPO policy for every strain, saved and evaluated."""
    pytest.importorskip("supersuit")
    from click.testing import CliRunner

    from conjugation_env.cli import main

    hp = {"policy": "MlpPolicy", "n_steps": 8, "batch_size": 16, "n_epochs": 1,
          "policy_kwargs": {"net_arch": [16, 16]},
          "env_kwargs": {"scene": "plain", "start_minutes": 10.0, "end_minutes": 40.0,
                         "decision_minutes": 10.0, "grid_shape": 4}}
    hp_file = tmp_path / "hp.yml"
    import yaml

    hp_file.write_text(yaml.safe_dump({"conjugation_env/strains_v0": hp}))
    r = CliRunner().invoke(main, ["train", "strains_v0", "--timesteps", "48", "--hyperparams",
                                  str(hp_file), "--out", str(tmp_path), "--eval-episodes", "2",
                                  "--no-progress"])
    assert r.exit_code == 0, r.output
    run = tmp_path / "strains_v0" / "ppo_seed0"
    assert (run / "final_model.zip").is_file()
    ev = json.loads((run / "evaluation.json").read_text())
    assert ev["seeds"] == [10_000, 10_001]
    assert len(ev["final_Y_trained"]) == len(ev["final_Y_untouched"]) == 2
    assert all(0.0 <= y <= 1.0 for y in ev["final_Y_trained"] + ev["final_Y_untouched"])
    assert json.loads((run / "config.json").read_text())["n_agents"] == 2  # plain: 2 strains
    assert "| shared PPO | 2 |" in (run / "evaluation.md").read_text()

    # the same policy and the model's own behaviour through `evaluate`, paired by seed
    model = run / "final_model.zip"
    kw = {**hp["env_kwargs"], "flat_obs": True}
    r = CliRunner().invoke(main, ["evaluate", "strains_v0", "--policies",
                                  f"untouched,random,ppo:{model}", "--episodes", "2",
                                  "--references", "untouched", "--out", str(tmp_path / "ev"),
                                  "--env-kwargs", json.dumps(kw)])
    assert r.exit_code == 0, r.output
    res = json.loads((tmp_path / "ev" / "results.json").read_text())
    y = {p: [e["final_Y"] for e in res["episodes"] if e["policy"] == p] for p in res["policies"]}
    assert y["untouched"] == ev["final_Y_untouched"]  # same seeds, same trajectories
    assert y[f"ppo:{model}"] == ev["final_Y_trained"]
    assert len(y["random"]) == 2 and all(0.0 <= v <= 1.0 for v in y["random"])
    assert {(p["policy"], p["reference"]) for p in res["pairwise"]} == {
        ("random", "untouched"), (f"ppo:{model}", "untouched")}
    r = CliRunner().invoke(main, ["evaluate", "strains_v0", "--policies", f"ppo:{model}",
                                  "--episodes", "1", "--references", "untouched",
                                  "--out", str(tmp_path / "ev2"),
                                  "--env-kwargs", json.dumps(hp["env_kwargs"])])
    assert r.exit_code != 0 and "flat_obs" in str(r.exception) + r.output
    r = CliRunner().invoke(main, ["train", "strains_v0", "--seed", "10000", "--hyperparams",
                                  str(hp_file), "--out", str(tmp_path)])
    assert r.exit_code == 1, r.output
    assert r.output.strip().splitlines() == [
        "Error: seed=10000: expected an integer in [0, 9999] (held-out evaluation seeds start "
        "at 10000)"]


def test_initial_action_probs_sets_the_untrained_policy():
    import torch
    from stable_baselines3 import PPO

    from conjugation_env.envs import make
    from training.train import set_initial_action_probs

    torch.set_num_threads(1)
    env = make(ENV, **KW)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, device="cpu", seed=0)
    set_initial_action_probs(model, [0.95, 0.05])
    for seed in (10_000, 10_001):
        obs, _ = env.reset(seed=seed)
        t, _ = model.policy.obs_to_tensor(obs)
        probs = model.policy.get_distribution(t).distribution.probs.detach().numpy()[0]
        assert probs == pytest.approx([0.95, 0.05], abs=0.01)
    for bad in ([0.5, 0.6], [1.0, 0.0], [1.0]):
        with pytest.raises(ValueError, match="initial_action_probs"):
            set_initial_action_probs(model, bad)
    env.close()


def test_export_policy_predicts_the_same_from_a_smaller_file(tmp_path):
    import numpy as np
    import torch
    from stable_baselines3 import PPO

    from conjugation_env.envs import make
    from training.export import export_policy

    torch.set_num_threads(1)
    env = make(ENV, **KW)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, device="cpu", seed=0)
    model.learn(64)  # Adam now holds moment estimates
    model.save(tmp_path / "full.zip")
    out = export_policy(tmp_path / "full.zip", tmp_path / "policies" / "small.zip")
    assert out.stat().st_size < 0.7 * (tmp_path / "full.zip").stat().st_size
    full, small = PPO.load(tmp_path / "full.zip"), PPO.load(out)
    for seed in range(3):
        obs, _ = env.reset(seed=10_000 + seed)
        t, _ = full.policy.obs_to_tensor(obs)
        p_full = full.policy.get_distribution(t).distribution.probs.detach().numpy()
        p_small = small.policy.get_distribution(t).distribution.probs.detach().numpy()
        assert np.array_equal(p_full, p_small)
    env.close()


def test_one_episode_loop_gives_the_env_loops_records():
    """run_episodes (one loop over an Episodes adapter) against each env's own loop,
    written out by hand: the same records, to the last bit."""
    import numpy as np

    from agents import make_agent
    from agents.strains import make_strain_agent
    from conjugation_env import strains_v0
    from conjugation_env.envs import make
    from training.evaluate import EPISODE_COLUMNS, run_episodes

    rows = run_episodes(ENV, "random", [10_000, 10_001], KW, first_episode=3)
    assert [tuple(r) for r in rows] == [EPISODE_COLUMNS] * 2
    env = make(ENV, **KW)
    agent = make_agent("random", env)
    for row, seed in zip(rows, (10_000, 10_001), strict=True):
        obs, info = env.reset(seed=seed)
        agent.reset(seed=seed)
        ret, steps, mixed = 0.0, 0, []
        while True:
            minutes = float(info["minutes"])
            obs, reward, term, trunc, info = env.step(agent.act(obs, info))
            ret, steps = ret + float(reward), steps + 1
            mixed += [minutes] if info.get("mixed") else []
            if term or trunc:
                break
        assert row == {"policy": "random", "episode": row["episode"], "seed": seed,
                       "sim_seed": row["sim_seed"], "final_Y": float(info["Y"]),
                       "return": ret, "steps": steps, "mixes": int(info["mixes_used"]),
                       "mix_minutes": ";".join(f"{m:g}" for m in mixed),
                       "return_donors": "", "return_recipients": ""}  # one agent: no groups
    assert [r["episode"] for r in rows] == [3, 4]
    env.close()

    kw = {"scene": "plain", "start_minutes": 10.0, "end_minutes": 40.0,
          "decision_minutes": 10.0, "grid_shape": 4}
    rows = run_episodes("strains_v0", "random", [10_000], kw)
    par = strains_v0.parallel_env(**kw)
    agent = make_strain_agent("random", par)
    obs, infos = par.reset(seed=10_000)
    agent.reset(seed=10_000)
    returns, steps = dict.fromkeys(par.possible_agents, 0.0), 0
    while par.agents:
        obs, rewards, _, _, infos = par.step(
            {a: agent.act(a, obs[a], infos[a]) for a in par.agents})
        for a, r in rewards.items():
            returns[a] += float(r)
        steps += 1
    assert rows[0]["return"] == float(np.mean(list(returns.values())))
    assert (rows[0]["steps"], rows[0]["final_Y"], rows[0]["mixes"]) == (steps, par.sim.Y, 0)
    # the two sides of the game: plain's strain 0 holds the donors, strain 1 the recipients
    assert par.donor_strain.tolist() == [True, False]
    assert rows[0]["return_donors"] == returns["strain_0"]
    assert rows[0]["return_recipients"] == returns["strain_1"]
    par.close()


def test_bad_train_and_evaluate_input_is_one_line(tmp_path, monkeypatch):
    from click.testing import CliRunner

    import training.evaluate
    from conjugation_env.cli import main

    def refuse(*args, **kwargs):
        raise AssertionError("evaluated before checking the arguments")

    monkeypatch.setattr(training.evaluate, "evaluate", refuse)
    afile = tmp_path / "afile"
    afile.write_text("")
    cases = [
        (["train", ENV, "--seed", "6000"], "Error: seed=6000: expected an integer in [0, 4998] "
         "with n_envs=2 (the training envs take seed + i for i < n_envs, below 5000; the "
         "EvalCallback env seed + 5000; held-out evaluation seeds start at 10000)"),
        (["train", "conjugation_env/Nope-v0"], "Error: env_id='conjugation_env/Nope-v0': no "
         "such env (known: conjugation_env/Mixing-v0, conjugation_env/Flow-v0, "
         "conjugation_env/Conjugation-v0; strains_v0 for the PettingZoo env)"),
        (["train", ENV, "--algo", "foo"], "Error: argument --algo: invalid choice: 'foo' "
         "(choose from 'ppo', 'dqn', 'sac')"),
        (["train", ENV, "--resume", str(tmp_path / "x.zip")],
         f"Error: resume={str(tmp_path / 'x.zip')!r}: no such model file"),
        (["train", ENV, "--out", str(afile)], f"Error: --out {afile}/conjugation_env_Mixing-v0/"
         f"ppo_seed0: cannot make this folder: {afile} is a file"),
        (["evaluate", "conjugation_env/Nope-v0"], "Error: ENV_ID 'conjugation_env/Nope-v0': "
         "no such env (known: conjugation_env/Mixing-v0, conjugation_env/Flow-v0, "
         "conjugation_env/Conjugation-v0, strains_v0)"),
        (["evaluate", ENV, "--policies", "bogus"], "Error: --policies bogus: unknown agent "
         "'bogus': expected one of "),
        (["evaluate", ENV, "--policies", "ppo:nofile.zip"],
         "Error: --policies ppo:nofile.zip: no model file nofile.zip"),
        (["evaluate", ENV, "--references", "untouched,schedule:x"],
         "Error: --references schedule:x: agent 'schedule:x': expected schedule:NUMBER"),
        (["evaluate", ENV, "--env-kwargs", '{"foo": 1}'],
         f'Error: {ENV} with --env-kwargs {{"foo": 1}}: '),
        (["evaluate", ENV, "--env-kwargs", "{bad"], "Error: Invalid value for --env-kwargs: "
         "'{bad' is not JSON"),
    ]
    for args, expected in cases:
        res = CliRunner().invoke(main, [*args, *(["--out", str(tmp_path / "o")]
                                                 if "--out" not in args else [])])
        assert one_line_error(res).startswith(expected), (args, res.output)
    out = tmp_path / "ev"
    (out / "summary.md").mkdir(parents=True)
    res = CliRunner().invoke(main, ["evaluate", ENV, "--out", str(out)])
    assert "summary.md is a folder" in one_line_error(res)


def test_train_help_names_the_command_and_the_seed_rule():
    from click.testing import CliRunner

    from conjugation_env.cli import main

    res = CliRunner().invoke(main, ["train", "--help"])
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert text.startswith("usage: conjugation-env train ")
    assert "training seed, 0 <= seed <= 5000 - n_envs: the training envs take seed + i, the " \
           "EvalCallback env seed + 5000, all below the held-out seeds (from 10000)" in text
    res = CliRunner().invoke(main, ["train", "strains_v0", "--help"])
    assert " ".join(res.output.split()).startswith("usage: conjugation-env train strains_v0 ")


def test_evaluate_shows_its_episodes_in_a_progress_bar(tmp_path):
    from click.testing import CliRunner

    from conjugation_env.cli import main

    args = ["evaluate", ENV, "--policies", "schedule", "--episodes", "2",
            "--references", "untouched", "--env-kwargs", json.dumps(KW)]
    res = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "a")])
    assert res.exit_code == 0, res.output
    bar = res.stderr.strip().split("\r")
    assert "untouched 1/2" in res.stderr and "schedule 1/2" in res.stderr  # after each episode
    assert "4/4" in bar[-1] and "schedule 2/2" in bar[-1], bar[-1]
    res = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "b"), "--no-progress"])
    assert res.exit_code == 0 and res.stderr == "", res.stderr


def test_the_train_bar_counts_the_steps_sb3_takes(tmp_path, capsys):
    from types import SimpleNamespace

    from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit

    from training.progress import planned_steps, rollout_steps
    from training.train import train

    ppo = SimpleNamespace(n_envs=2, n_steps=264)  # Mixing-v0's shipped PPO settings
    assert rollout_steps(ppo) == 528 and planned_steps(ppo, 2000) == 2112
    dqn = SimpleNamespace(n_envs=2, train_freq=TrainFreq(4, TrainFrequencyUnit.STEP))
    assert planned_steps(dqn, 2000) == 2000 and planned_steps(dqn, 2001) == 2008
    said = []
    hp = {"policy": "MlpPolicy", "n_steps": 32, "batch_size": 32, "n_epochs": 1,
          "env_kwargs": KW}
    train(ENV, "ppo", timesteps=40, n_envs=1, seed=1, out=tmp_path, hyperparams=hp,
          eval_freq=10_000, eval_episodes=1, save_freq=10_000, progress_bar=True, verbose=0,
          echo=said.append)
    assert "timesteps 40: SB3 learns in whole rollouts of 32 steps, so it takes 64" in said
    final = capsys.readouterr().err.strip().split("\r")[-1]
    assert "64/64" in final, final


def test_tune_caches_the_choice_and_evaluate_pairs_against_tuned_and_oracle(tmp_path,
                                                                            monkeypatch,
                                                                            capsys):
    """python -m training.tune on 2 training seeds, then evaluate with the default
    references (untouched, schedule, tuned-schedule) and the oracle upper bound."""
    from agents.tuning import cache_file, cache_key
    from training import tune
    from training.evaluate import evaluate

    cache = tmp_path / "tuned"
    short = {"start_minutes": 10.0, "end_minutes": 30.0, "decision_minutes": 5.0}
    assert tune.main([ENV, "--seeds", "2", "--env-kwargs", json.dumps(short),
                      "--out", str(cache)]) == 0
    printed = capsys.readouterr().out
    doc = json.loads(cache_file(cache, cache_key(ENV, short, range(2))).read_text())
    assert sorted(doc["scores"]) == ["schedule:10", "schedule:15", "schedule:20",
                                     "schedule:25", "untouched"]
    chosen = doc["choices"]["schedule"]["protocol"]
    assert f"{ENV}: {chosen} (best mean return of 5 schedule protocols on training seeds 0..1)" \
        in printed

    def no_runs(*args, **kwargs):
        raise AssertionError("the cached scores should have been used")

    monkeypatch.setattr(tune, "run_tasks", no_runs)
    assert tune.tune(ENV, env_kwargs=short, seeds=range(2), cache_dir=cache).protocol == chosen
    monkeypatch.undo()

    out = tmp_path / "eval"
    res = evaluate(ENV, ["oracle"], episodes=2, out=out, env_kwargs=short, references=None,
                   tune_seeds=range(2), tuned_cache=cache, echo=None)
    assert res["policies"] == ["untouched", "schedule", "tuned-schedule", "oracle"]
    assert res["tuned"]["tuned-schedule"]["protocol"] == chosen
    y = {(r["policy"], r["seed"]): r["final_Y"] for r in res["episodes"]}
    for seed in (10_000, 10_001):  # the oracle is the best of every candidate, seed by seed
        assert y["oracle", seed] >= max(y[p, seed] for p in res["policies"][:3])
    summary = (out / "summary.md").read_text()
    assert f"| tuned-schedule = {chosen} | 2 |" in summary
    assert "| oracle (upper bound) | 2 |" in summary
    assert "not a policy but an upper bound" in summary
    assert {(p["policy"], p["reference"]) for p in res["pairwise"]} >= {
        ("oracle", "untouched"), ("oracle", "schedule"), ("oracle", "tuned-schedule"),
        ("tuned-schedule", "schedule")}
    with open(out / "oracle.csv") as f:
        oracle = list(csv.DictReader(f))
    assert [int(r["seed"]) for r in oracle] == [10_000, 10_001]
    assert all(r["protocol"] in doc["scores"] for r in oracle)
    with pytest.raises(ValueError, match="tune_seeds overlap the evaluation seeds"):
        evaluate(ENV, ["tuned-schedule"], episodes=2, out=out, env_kwargs=short,
                 tune_seeds=[10_001], echo=None)
    with pytest.raises(ValueError, match="the oracle is an upper bound, not a reference"):
        evaluate(ENV, [], episodes=2, out=out, env_kwargs=short, references=["oracle"],
                 echo=None)


def test_tune_refuses_held_out_seeds_in_one_line(capsys):
    from training import tune

    with pytest.raises(SystemExit) as e:
        tune.main([ENV, "--seed-base", "9990", "--seeds", "15"])
    assert e.value.code == 2
    assert capsys.readouterr().err == (
        "error: tuning seeds 9990..10004: expected distinct training seeds in [0, 9999] "
        "(held-out seeds start at 10000)\n")
    with pytest.raises(SystemExit):
        tune.main(["conjugation_env/Nope-v0"])
    err = capsys.readouterr().err
    assert err.startswith("error: env id 'conjugation_env/Nope-v0': ") and err.count("\n") == 1


def test_evaluate_strains_against_the_tuned_constant_effort(tmp_path):
    from training.evaluate import evaluate

    kw = {"scene": "plain", "start_minutes": 10.0, "end_minutes": 30.0,
          "decision_minutes": 10.0, "grid_shape": 4}
    res = evaluate("strains_v0", ["constant-effort:2"], episodes=2, out=tmp_path, env_kwargs=kw,
                   references=["default"], tune_seeds=range(2), tuned_cache=tmp_path / "c",
                   echo=None)
    assert res["policies"] == ["untouched", "tuned-effort", "tuned-action", "constant-effort:2"]
    assert res["tuned"]["tuned-effort"]["protocol"].startswith("constant-effort:")
    assert res["tuned"]["tuned-effort"]["n_candidates"] == 5
    # the growth modulation is the other lever: 5 efforts x growth 1, 0.75, 0.5, 0.25
    assert res["tuned"]["tuned-action"]["n_candidates"] == 20
    assert res["tuned"]["tuned-action"]["mean_return"] >= res["tuned"]["tuned-effort"][
        "mean_return"]  # a superset of the effort candidates, on the same seeds
    # each side of the game has its own return: the summary's means are the episodes'
    for row in res["summary"]:
        eps = [e for e in res["episodes"] if e["policy"] == row["policy"]]
        assert row["mean_return_donors"] == pytest.approx(
            sum(e["return_donors"] for e in eps) / len(eps))
        assert row["mean_return_recipients"] == pytest.approx(
            sum(e["return_recipients"] for e in eps) / len(eps))
    assert "donor strains' return" in (tmp_path / "summary.md").read_text()
    # the burden-charged return is the objective: paired differences of it too
    ret = {(e["policy"], e["seed"]): e["return"] for e in res["episodes"]}
    for pair in res["pairwise_return"]:
        d = [ret[pair["policy"], s] - ret[pair["reference"], s] for s in res["seeds"]]
        assert pair["mean_diff"] == pytest.approx(sum(d) / len(d))
    assert "mean Δreturn (paired)" in (tmp_path / "pairwise_return.md").read_text()


def test_readme_supersuit_snippet_is_a_short_run_with_a_progress_bar(monkeypatch):
    """The README's parameter-sharing snippet, run with PPO replaced by a recorder: its
    rollouts (n_steps x agent slots) fit its budget several times over, it shows a
    progress bar, and the budget is a minute's work here (~25 ms per agent step)."""
    pytest.importorskip("supersuit")
    import re
    from pathlib import Path

    import stable_baselines3

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    snippet = next(b for b in blocks if "sb3_vec_env" in b)
    seen = {}

    class Recorder:
        def __init__(self, policy, env, n_steps=2048, **kwargs):
            seen.update(slots=env.num_envs, n_steps=n_steps)

        def learn(self, total_timesteps, progress_bar=False, **kwargs):
            seen.update(total=total_timesteps, progress_bar=progress_bar)
            return self

    monkeypatch.setattr(stable_baselines3, "PPO", Recorder)
    exec(compile(snippet, "README.md", "exec"), {})
    assert seen["progress_bar"] is True
    assert seen["slots"] == 6 and seen["n_steps"] * seen["slots"] * 4 <= seen["total"]
    assert seen["total"] <= 4_000


def test_check_policy_refuses_tuned_and_oracle_names_that_do_not_fit_the_env():
    """What the command line can check before any episode: a tuned baseline or oracle
    needs a family that fits the env (no cached choice needed), "default" expands."""
    from training.evaluate import check_policy

    short = {"start_minutes": 10.0, "end_minutes": 30.0, "decision_minutes": 5.0}
    for name in ("default", "tuned-schedule", "oracle", "oracle:schedule", "schedule:15"):
        check_policy(ENV, name, short)
    for name, msg in (("tuned-constant", "family='constant' needs an env that controls the flow"),
                      ("oracle:effort", "family='effort' needs the strains_v0 env"),
                      ("oracle:nope", "family='nope': expected one of schedule, constant"),
                      ("nope", "unknown agent 'nope'")):
        with pytest.raises(ValueError, match=msg):
            check_policy(ENV, name, short)


def test_the_cli_takes_tuned_baselines_the_oracle_and_a_tune_command(tmp_path, monkeypatch):
    """``conjugation-env evaluate`` accepts ``oracle`` and the tuned names (it used to
    refuse them as unknown agents) and compares with the default references;
    ``conjugation-env tune`` forwards to training.tune, its refusals in one line."""
    from click.testing import CliRunner

    import training.evaluate
    from conjugation_env.cli import main

    seen = {}

    def record(env_id, names, **kwargs):
        seen.update(names=names, references=kwargs["references"])

    monkeypatch.setattr(training.evaluate, "evaluate", record)
    res = CliRunner().invoke(main, ["evaluate", ENV, "--policies", "oracle,tuned-schedule",
                                    "--no-progress", "--out", str(tmp_path / "ev")])
    assert res.exit_code == 0, res.output
    assert seen == {"names": ["oracle", "tuned-schedule"], "references": ["default"]}
    res = CliRunner().invoke(main, ["tune", ENV, "--seeds", "0"])
    assert res.exit_code == 2
    assert "error: --seeds 0 --workers 1: expected integers >= 1" in res.output
    assert "usage: conjugation-env tune" in CliRunner().invoke(main, ["tune", "-h"]).output


def test_evaluate_with_workers_runs_a_torch_policy_after_the_parent_used_torch(tmp_path):
    """``evaluate --workers 2`` with a trained policy hung: the CLI loads every model in
    the parent to check it, and the forked workers then waited forever at their first
    torch operation on the parent's OpenMP pool (episodes now run torch on one thread)."""
    short = {"start_minutes": 10.0, "end_minutes": 30.0, "decision_minutes": 5.0}
    script = f"""
import torch
torch.set_num_threads(2)
torch.ones(2000, 2000) @ torch.ones(2000, 2000)  # start the OpenMP thread pool
from conjugation_env.cli import main
main(["evaluate", "{ENV}", "--policies", "ppo:training/policies/mixing_v0_ppo.zip",
      "--references", "untouched", "--episodes", "2", "--workers", "2", "--no-progress",
      "--out", {str(tmp_path / "ev")!r}, "--env-kwargs", {json.dumps(json.dumps(short))}])
"""
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=240, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-2000:]
    rows = json.loads((tmp_path / "ev" / "results.json").read_text())["episodes"]
    assert len(rows) == 4


def test_policy_lists_keep_names_with_number_lists_whole():
    """--policies splits at commas, but a name's own numbers stay with it: a flow
    schedule or a two-sided constant effort is one policy, not several."""
    from training.commands import split_names

    assert split_names("untouched, flow-schedule:0,340,150,constant-effort:2,0 ,random,") == [
        "untouched", "flow-schedule:0,340,150", "constant-effort:2,0", "random"]
    assert split_names("ppo:runs/a.zip,constant:93.75") == ["ppo:runs/a.zip", "constant:93.75"]
    assert split_names("3,untouched") == ["3", "untouched"]  # refused later, by name


@pytest.mark.parametrize("env_id, policy, doc, run, kwargs", [
    (ENV, "mixing_v0_ppo_scalars.zip", "mixing_ppo_scalars_48k/evaluation", "ppo_seed10",
     {"grid_obs": False}),
    ("conjugation_env/Flow-v0", "flow_v0_ppo_terminal.zip", "flow_terminal/evaluation",
     "ppo_seed10", {}),
    ("strains_v0", "strains_v0_ppo_cooperative.zip", "strains_cooperative/evaluation",
     "ppo_seed20", {"flat_obs": True, "grid_shape": 12, "reward_mode": "cooperative"}),
    ("strains_v0", "strains_v0_ppo_competitive.zip", "strains_competitive_long/evaluation",
     "strains_competitive_long/strains_v0/ppo_seed10",
     {"flat_obs": True, "grid_shape": 12, "reward_mode": "competitive"}),
])
def test_a_committed_policy_reproduces_its_documented_episode(env_id, policy, doc, run, kwargs):
    """training/policies/mixing_v0_ppo_scalars.zip, flow_v0_ppo_terminal.zip,
    strains_v0_ppo_cooperative.zip and strains_v0_ppo_competitive.zip are exports of
    runs documented under
    docs/training/retrained: on held-out seed 10000 each gives the documented episode
    (final Y, return, mixes)."""
    from training.evaluate import run_episodes

    with open(ROOT / "docs/training/retrained" / doc / "episodes.csv") as f:
        documented = next(r for r in csv.DictReader(f)  # SB3's own (argmax) action
                          if r["policy"].startswith("ppo:") and f"/{run}/" in r["policy"]
                          and r["seed"] == "10000")
    row = run_episodes(env_id, f"ppo:training/policies/{policy}", [10_000], kwargs)[0]
    assert (row["mixes"], row["mix_minutes"]) == (int(documented["mixes"]),
                                                   documented["mix_minutes"])
    assert row["final_Y"] == float(documented["final_Y"])
    assert row["return"] == pytest.approx(float(documented["return"]), abs=1e-12)
