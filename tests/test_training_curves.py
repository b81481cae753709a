"""training/curves.py: learning curves over seeds from the runs' TensorBoard logs."""
from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("tensorboard")
pytest.importorskip("torch")

from torch.utils.tensorboard import SummaryWriter  # noqa: E402

from training import curves  # noqa: E402


def _fake_run(root, seed: int, slope: float) -> None:
    run = root / f"ppo_seed{seed}"
    (run / "tb").mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"env_id": "conjugation_env/Mixing-v0"}))
    w = SummaryWriter(str(run / "tb" / "ppo_1"))
    for step in range(500, 4001, 500):
        w.add_scalar("rollout/ep_rew_mean", 0.3 + slope * step, step)
        if step % 1000 == 0:
            w.add_scalar("eval/mean_reward", 0.25 + slope * step, step)
    w.close()


def test_curves_of_two_seeds_give_a_band_a_budget_and_a_picture(tmp_path):
    _fake_run(tmp_path, 0, 1e-5)
    _fake_run(tmp_path, 10, 3e-5)
    got = curves.read_runs(tmp_path)
    assert sorted((c.seed, c.tag) for c in got) == [
        (0, "eval/mean_reward"), (0, "rollout/ep_rew_mean"),
        (10, "eval/mean_reward"), (10, "rollout/ep_rew_mean")]
    train = [c for c in got if c.tag == "rollout/ep_rew_mean"]
    assert all(np.array_equal(c.steps, np.arange(500, 4001, 500)) for c in train)
    grid, mean, lo, hi = curves._band(train, "steps")
    assert grid[0] == 500 and grid[-1] == 4000
    assert lo[-1] == pytest.approx(0.3 + 4000e-5, abs=1e-6)
    assert hi[-1] == pytest.approx(0.3 + 4000 * 3e-5, abs=1e-6)
    assert mean[-1] == pytest.approx((lo[-1] + hi[-1]) / 2, abs=1e-6)
    out = curves.main([str(tmp_path), "--out", str(tmp_path / "c" / "mixing.png")])
    assert out.stat().st_size > 10_000
    rows = json.loads((tmp_path / "c" / "mixing.json").read_text())
    assert [(r["algo"], r["seed"], r["env_steps"]) for r in rows] == [("ppo", 0, 4000),
                                                                    ("ppo", 10, 4000)]
    assert rows[1]["last eval/mean_reward"] == pytest.approx(0.25 + 0.12, abs=1e-4)


def test_a_folder_without_runs_is_refused_by_name(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        curves.main([str(tmp_path), "--out", str(tmp_path / "x.png")])
    assert e.value.code == 2
    assert "no <algo>_seed<S> run folders" in capsys.readouterr().err


@pytest.mark.parametrize("config, label", [
    ({"env_id": "conjugation_env/Mixing-v0"}, "return (change of Y)"),
    ({"env_id": "conjugation_env/strains_v0"}, "return (change of Y minus the burden charge)"),
    ({"env_id": "conjugation_env/strains_v0", "env_kwargs": {"reward_mode": "competitive"}},
     "return (donors: transfers made; recipients: minus the share converted)"),
])
def test_the_return_axis_names_what_the_run_was_rewarded_for(config, label):
    """strains_v0's competitive return is not a change of Y: the axis says what it is."""
    assert curves.return_label(config) == label


def test_a_resumed_run_is_read_with_the_runs_it_continues(tmp_path):
    """``training.train --resume`` writes a new run folder that starts at the resumed
    step count; its curves include the earlier stages, and the wall time counts
    training only (not the hours between the stages)."""
    def stage(folder, steps, start_wall, resume=None):
        run = tmp_path / folder / "ppo_seed3"
        (run / "tb").mkdir(parents=True)
        (run / "config.json").write_text(json.dumps(
            {"env_id": "conjugation_env/Mixing-v0", "resume": resume}))
        w = SummaryWriter(str(run / "tb" / "ppo_0"))
        for i, step in enumerate(steps):
            w.add_scalar("rollout/ep_rew_mean", step * 1e-5, step, walltime=start_wall + 10 * i)
        w.close()
        return run

    first = stage("a", range(500, 2001, 500), 1000.0)
    second = stage("b", range(2500, 4001, 500), 50_000.0,
                   resume=str(first / "checkpoints" / "ppo_2000_steps.zip"))
    third = stage("c", range(4500, 5001, 500), 90_000.0, resume=str(second / "final_model.zip"))
    assert curves.resumed_stages(third) == [first, second, third]
    (train,) = curves.read_run(third)
    assert np.array_equal(train.steps, np.arange(500, 5001, 500))
    # 4 + 4 + 2 values 10 s apart within each stage; each stage starts where the last ended
    assert np.array_equal(train.wall, [0, 10, 20, 30, 30, 40, 50, 60, 60, 70])
    # a predecessor that is gone ends the chain: the curve starts at the resumed step
    lone = stage("d", range(2500, 3001, 500), 0.0, resume=str(tmp_path / "gone/ppo_seed3/x.zip"))
    assert curves.resumed_stages(lone) == [lone]
    assert curves.read_run(lone)[0].steps[0] == 2500
