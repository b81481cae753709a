"""The conjugation-env command line: outputs, refusals, resume, the consumers' commands."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from click.testing import CliRunner

from conjugation_env.cli import main
from conjugation_env.sim.metrics import read_metrics_csv
from conjugation_env.sim.snapshot import load_snapshot
from tests.refusals import one_line_error


def run_cli(*args: str):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def test_run_writes_every_output(tmp_path):
    out = tmp_path / "plain"
    res = run_cli("run", "plain", "--minutes", "20", "--seed", "2", "--out", str(out),
                  "--no-progress")
    assert res.exit_code == 0, res.output
    for name in ("metrics.csv", "final.npz", "colony.png", "timeseries.png", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    header, cols = read_metrics_csv(out / "metrics.csv")
    assert header["scene"] == "plain" and header["seed"] == 2
    assert header["parameters"]["c_time"] == 450  # the scene's override is recorded
    assert np.allclose(cols["minutes"], np.arange(len(cols["minutes"])), atol=0.2)
    assert cols["minutes"][-1] >= 19.9
    summary = json.loads((out / "summary.json").read_text())
    assert summary["total"] == summary["ledger_alive"] >= 40
    assert set(summary["stage_seconds"]) == {"springs", "division", "elongation",
                                             "conjugation", "washout", "physics"}
    sim = load_snapshot(out / "final.npz")[0]
    assert sim.iteration == summary["iterations"]
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]


def test_bad_parameter_exits_nonzero_with_its_name(tmp_path):
    res = CliRunner().invoke(main, ["run", "plain", "--set", "p_t1=1.5", "--out",
                                    str(tmp_path)])
    assert res.exit_code != 0
    assert "p_t1" in res.output and "[0, 1]" in res.output
    res = CliRunner().invoke(main, ["run", "plain", "--set", "nonsense=1", "--out",
                                    str(tmp_path)])
    assert res.exit_code != 0 and "nonsense" in res.output
    res = CliRunner().invoke(main, ["run", "no_such_scene", "--out", str(tmp_path)])
    assert res.exit_code != 0 and "no_such_scene" in res.output


def test_scenes_lists_shipped_scenes():
    res = run_cli("scenes")
    assert res.exit_code == 0
    names = [line.split()[0] for line in res.output.splitlines()]
    assert "plain" in names and "channel" in names
    assert "test2" in res.output


def test_resume_continues_like_the_uninterrupted_run(tmp_path):
    common = ["--seed", "1", "--snapshot-every", "10", "--no-progress"]
    full = tmp_path / "full"
    assert run_cli("run", "channel:test2", "--minutes", "40", "--out", str(full),
                   *common).exit_code == 0
    # an "interrupted" run: stopped at 25 min, its last snapshot is from 20 min
    part = tmp_path / "part"
    assert run_cli("run", "channel:test2", "--minutes", "25", "--out", str(part),
                   *common).exit_code == 0
    res = run_cli("run", "channel:test2", "--minutes", "40", "--out", str(part), "--resume",
                  *common)
    assert res.exit_code == 0, res.output
    _, a = read_metrics_csv(full / "metrics.csv")
    _, b = read_metrics_csv(part / "metrics.csv")
    assert np.all(np.diff(b["iteration"]) > 0)  # the sample at the resumed iteration once
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    sa, sb = load_snapshot(full / "final.npz")[0], load_snapshot(part / "final.npz")[0]
    assert np.array_equal(sa.world.positions(), sb.world.positions())


def test_resume_refuses_another_runs_snapshot(tmp_path):
    out = tmp_path / "r"
    assert run_cli("run", "plain", "--minutes", "12", "--snapshot-every", "5", "--out",
                   str(out), "--no-progress").exit_code == 0
    res = CliRunner().invoke(main, ["run", "plain", "--minutes", "20", "--seed", "9",
                                    "--resume", "--out", str(out), "--no-progress"])
    assert res.exit_code != 0 and "another run" in res.output


def test_mix_at_schedules_a_mix(tmp_path):
    out = tmp_path / "m"
    res = run_cli("run", "mixing:1x2", "--minutes", "30", "--mix-at", "10", "--mix-at", "20",
                  "--out", str(out), "--no-progress")
    assert res.exit_code == 0, res.output
    assert json.loads((out / "summary.json").read_text())["mixes"] == 2
    res = CliRunner().invoke(main, ["run", "mixing:1x2", "--minutes", "5", "--mix-at", "-1",
                                    "--out", str(out)])
    assert res.exit_code != 0


def test_movie_writes_a_gif(tmp_path):
    import imageio.v3 as iio

    out = tmp_path / "mv"
    res = run_cli("run", "plain", "--minutes", "10", "--movie", "--movie-every", "5",
                  "--movie-width", "160", "--out", str(out), "--no-progress")
    assert res.exit_code == 0, res.output
    frames = iio.imread(out / "movie.gif", index=None)
    assert frames.shape[0] == 3 and frames.shape[2] == 160  # t = 0, 5, 10 min


def test_run_accuracy_preset_is_recorded_and_set_wins(tmp_path):
    out = tmp_path / "fast"
    res = run_cli("run", "plain", "--minutes", "2", "--accuracy", "fast", "--set",
                  "iterations=7", "--out", str(out), "--no-progress")
    assert res.exit_code == 0, res.output
    header, _ = read_metrics_csv(out / "metrics.csv")
    assert header["parameters"]["solver_mode"] == "auto"  # from the preset
    assert header["parameters"]["iterations"] == 7  # --set wins over it
    res = CliRunner().invoke(main, ["run", "plain", "--accuracy", "ultra", "--no-progress"])
    assert res.exit_code != 0 and "fast" in res.output and "reference" in res.output


def test_train_backend_routes_to_rllib_or_refuses():
    r = CliRunner().invoke(main, ["train", "conjugation_env/Mixing-v0", "--backend", "rllib",
                                  "--help"])
    assert r.exit_code == 0 and "--env-runners" in r.output and "--address" in r.output, r.output
    r = CliRunner().invoke(main, ["train", "conjugation_env/Mixing-v0", "--backend=tf"])
    assert r.exit_code == 1 and "expected sb3 (default) or rllib" in r.output, r.output


def test_resume_past_the_end_adds_only_the_final_sample(tmp_path):
    """A snapshot later than the new end: nothing to run, and no sample twice."""
    out = tmp_path / "r"
    assert run_cli("run", "plain", "--minutes", "3", "--snapshot-every", "2.2", "--out",
                   str(out), "--no-progress").exit_code == 0
    res = run_cli("run", "plain", "--minutes", "1", "--snapshot-every", "2.2", "--resume",
                  "--out", str(out), "--no-progress")
    assert res.exit_code == 0, res.output
    _, cols = read_metrics_csv(out / "metrics.csv")
    assert list(cols["iteration"]) == [0, 5, 9, 10]  # the snapshot's, then its own end


def test_consumer_commands_are_listed_from_their_entry_points():
    from conjugation_env.cli import CommandGroup

    assert isinstance(main, CommandGroup)
    res = run_cli("--help")
    assert res.exit_code == 0
    assert "Train a policy" in res.output and "Run policies on the same held-out" in res.output
    assert {"train", "evaluate", "run", "validate"} <= set(main.list_commands(None))
    res = run_cli("evaluate", "--help")  # imported now, with its options
    assert res.exit_code == 0 and "--references" in res.output and "--backend" in res.output


def test_a_missing_consumer_package_is_one_line(monkeypatch):
    from importlib.metadata import EntryPoint

    import conjugation_env.cli as cli

    missing = EntryPoint("train", "no_such_consumer.commands:train", cli.COMMANDS_GROUP)
    monkeypatch.setattr(cli, "entry_points", lambda group: [missing])
    res = CliRunner().invoke(main, ["--help"])
    assert res.exit_code == 0 and "(from no_such_consumer.commands)" in res.output
    assert "evaluate" not in res.output  # only what is declared
    res = CliRunner().invoke(main, ["train", "conjugation_env/Mixing-v0"])
    assert res.exit_code == 1
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "no_such_consumer.commands:train" in lines[0], res.output
    assert "cannot be imported" in lines[0]


def test_a_missing_optional_dependency_is_one_line(monkeypatch, tmp_path):
    import training.evaluate

    def evaluate(*args, **kwargs):
        raise ModuleNotFoundError("No module named 'gymnasium'", name="gymnasium")

    monkeypatch.setattr(training.evaluate, "evaluate", evaluate)
    res = CliRunner().invoke(main, ["evaluate", "conjugation_env/Mixing-v0", "--out",
                                    str(tmp_path)])
    assert res.exit_code == 1
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "gymnasium" in lines[0] and "conjugation_env[train]" in lines[0]


def _never_run(monkeypatch):
    """Make a simulation fail loudly: the checks must refuse before any runs."""
    import conjugation_env.runs

    def run(*args, **kwargs):
        raise AssertionError("simulated before checking the output folder")

    monkeypatch.setattr(conjugation_env.runs, "run", run)


def test_output_folder_problems_are_one_line_before_the_run(tmp_path, monkeypatch):
    _never_run(monkeypatch)
    afile = tmp_path / "afile"
    afile.write_text("")
    res = CliRunner().invoke(main, ["run", "plain", "--out", str(afile / "sub")])
    assert one_line_error(res) == (f"Error: --out {afile / 'sub'}: cannot make this folder: "
                                   f"{afile} is a file")
    assert res.exit_code == 1
    out = tmp_path / "out"
    (out / "metrics.csv").mkdir(parents=True)
    res = CliRunner().invoke(main, ["run", "plain", "--out", str(out)])
    assert one_line_error(res) == (f"Error: --out {out}: {out / 'metrics.csv'} is a folder, "
                                   "where the output file metrics.csv goes; remove it or "
                                   "choose another --out")
    (out / "metrics.csv").rmdir()
    (out / "movie.mp4").mkdir()
    res = CliRunner().invoke(main, ["run", "plain", "--out", str(out), "--movie",
                                    "--movie-format", "mp4"])
    assert "movie.mp4 is a folder" in one_line_error(res)
    assert not [p.name for p in out.iterdir() if p.name != "movie.mp4"]  # nothing left


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes in a read-only folder: the "
                    "permission bits would not refuse the write this test checks")
def test_a_read_only_out_folder_is_one_line_before_the_run(tmp_path, monkeypatch):
    _never_run(monkeypatch)
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        res = CliRunner().invoke(main, ["run", "plain", "--out", str(out)])
    finally:
        out.chmod(0o755)
    assert one_line_error(res) == (f"Error: --out {out}: cannot write in this folder "
                                   "(Permission denied)")


def test_validate_and_sweep_check_their_output_folder_first(tmp_path, monkeypatch):
    import conjugation_env.sweep
    import conjugation_env.validation

    def refuse(*args, **kwargs):
        raise AssertionError("ran before checking the output folder")

    monkeypatch.setattr(conjugation_env.validation, "run_validation", refuse)
    monkeypatch.setattr(conjugation_env.sweep, "run_sweep", refuse)
    afile = tmp_path / "afile"
    afile.write_text("")
    res = CliRunner().invoke(main, ["validate", "--quick", "--out", str(afile / "v")])
    assert one_line_error(res) == (f"Error: --out {afile / 'v'}: cannot make this folder: "
                                   f"{afile} is a file")
    spec = tmp_path / "s.toml"
    spec.write_text('scenes = ["plain"]\nseeds = [0]\nminutes = 1\n')
    (tmp_path / "sw" / "results.csv").mkdir(parents=True)
    res = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "sw")])
    assert "results.csv is a folder" in one_line_error(res)
    res = CliRunner().invoke(main, ["sweep", str(tmp_path / "missing.toml")])
    assert "missing.toml: cannot be read" in one_line_error(res)


def test_a_variant_of_a_scene_without_variants_says_so():
    res = CliRunner().invoke(main, ["run", "plain:nosuchvariant"])
    assert one_line_error(res) == (
        "Error: no scene 'plain:nosuchvariant': scene 'plain' has no variants; run it as "
        "'plain' ('conjugation-env scenes' lists the scenes with variants)")
    res = CliRunner().invoke(main, ["run", "mixing:nosuchvariant"])
    line = one_line_error(res)
    assert "no variant 'nosuchvariant'; known: ['1x2'," in line  # the list, where there is one


def test_run_progress_bar_ends_on_the_final_state(tmp_path):
    out = tmp_path / "p"
    res = CliRunner().invoke(main, ["run", "plain", "--minutes", "60", "--out", str(out)])
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    y = res.stdout.split("Y=")[1].split(",")[0]  # the result line's Y (4 decimals)
    final = res.stderr.strip().split("\r")[-1]  # the bar as it was left
    assert "270/270" in final, final
    assert f"cells={summary['total']}" in final and f"Y={y}" in final, final


def test_an_unwritable_out_folder_is_one_line(tmp_path, monkeypatch):
    """What the read-only test checks, where the permission bits cannot (root): a folder
    that refuses the probe file is refused in one line, before the run."""
    import conjugation_env.cli as cli

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    _never_run(monkeypatch)
    monkeypatch.setattr(cli.tempfile, "NamedTemporaryFile", refuse)
    res = CliRunner().invoke(main, ["run", "plain", "--out", str(tmp_path)])
    assert one_line_error(res) == (f"Error: --out {tmp_path}: cannot write in this folder "
                                   "(Permission denied)")
