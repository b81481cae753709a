"""Sweeps: spec checks, one row per run, resume, failures, process vs Ray backends."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from conjugation_env.cli import main
from conjugation_env.parallel import BackendError, run_tasks
from conjugation_env.sweep import (
    SweepError,
    load_spec,
    read_journal,
    run_sweep,
    simulate,
    spec_from_mapping,
)

#: Inputs and metrics only: what must not depend on where a run ran.
VOLATILE = ("wall_seconds", "host")

SMALL = {"name": "small", "scenes": ["plain"], "seeds": [0, 1], "minutes": 30,
         "grid": {"p_d": [0.001, 0.05]},
         "protocols": {"untouched": {}, "mixed": {"mix_at": [15]}}}

#: A box where a lattice of number_donors donors fits for 2 cells, not for 40.
TINY_SCENE = """
name = "tiny"
minutes = 10
effects = ["growth", "division", "conjugation"]
[domain]
width = 120
height = 60
[[populations]]
strain = "d"
role = "donor"
region = [10, 10, 110, 50]
placement = "lattice"
orientation = 0
[[populations]]
strain = "r"
role = "recipient"
count = 2
region = [10, 35, 110, 55]
placement = "lattice"
orientation = 0
"""


def table(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return [{k: v for k, v in r.items() if k not in VOLATILE} for r in csv.DictReader(f)]


def test_spec_runs_are_the_product_with_stable_keys(tmp_path):
    spec = spec_from_mapping(SMALL)
    assert len(spec.runs) == 1 * 2 * 2 * 2
    assert {(r.protocol, r.mix_at) for r in spec.runs} == {("untouched", ()),
                                                           ("mixed", (15.0,))}
    assert {r.overrides["p_d"] for r in spec.runs} == {0.001, 0.05}
    again = spec_from_mapping({**SMALL, "seeds": [1, 0], "grid": {"p_d": [0.05, 0.001]}})
    assert {r.key for r in again.runs} == {r.key for r in spec.runs}
    longer = spec_from_mapping({**SMALL, "minutes": 31})
    assert not {r.key for r in longer.runs} & {r.key for r in spec.runs}
    # the same spec as a TOML file and as a YAML file
    (tmp_path / "s.toml").write_text(
        'scenes = ["plain"]\nseeds = [0, 1]\nminutes = 30\n[grid]\np_d = [0.001, 0.05]\n'
        '[protocols.untouched]\n[protocols.mixed]\nmix_at = [15]\n')
    (tmp_path / "s.yaml").write_text(
        "scenes: [plain]\nseeds: [0, 1]\nminutes: 30\ngrid: {p_d: [0.001, 0.05]}\n"
        "protocols: {untouched: {}, mixed: {mix_at: [15]}}\n")
    keys = {r.key for r in spec.runs}
    assert {r.key for r in load_spec(tmp_path / "s.toml").runs} == keys
    assert {r.key for r in load_spec(tmp_path / "s.yaml").runs} == keys


@pytest.mark.parametrize("patch, where", [
    ({"grdi": {}}, "'grdi'"),
    ({"scenes": []}, "scenes"),
    ({"scenes": ["plain", "no_such_scene"]}, "scenes[1]"),
    ({"seeds": [0, -1]}, "seeds[1]"),
    ({"seeds": {"start": 0}}, "seeds"),
    ({"seeds": [3, 3]}, "seeds"),
    ({"minutes": 0}, "minutes"),
    ({"minutes": float("inf")}, "minutes"),
    ({"grid": {"p_dd": [0.1]}}, "grid.p_dd"),
    ({"grid": {"p_d": [0.001, 2.0]}}, "grid.p_d[1]"),
    ({"grid": {"p_d": []}}, "grid.p_d"),
    ({"parameters": {"c_time": -1}}, "parameters.c_time"),
    ({"parameters": {"p_d": 0.1}}, "grid.p_d"),
    ({"protocols": {"mixed": {"mix_at": [30]}}}, "protocols.mixed.mix_at"),
    ({"protocols": {"mixed": {"mix_at": [-1]}}}, "protocols.mixed.mix_at[0]"),
    ({"protocols": {"mixed": {"mix": [15]}}}, "protocols.mixed.mix"),
    ({"protocols": {"mixed": {"parameters": {"p_d": 0.1}}}},
     "protocols.mixed.parameters.p_d"),
])
def test_bad_spec_names_the_key(patch, where):
    with pytest.raises(SweepError) as e:
        spec_from_mapping({**SMALL, **patch}, label="s.toml")
    assert f"s.toml: {where}" in str(e.value)


@pytest.mark.parametrize("patch, text", [
    ({"minutes": 0}, "minutes=0: expected a finite number > 0 (simulated minutes)"),
    ({"seeds": [0, -1]}, "seeds[1]=-1: expected an integer >= 0"),
    ({"seeds": {"start": 0, "count": 0}}, "seeds.count=0: expected an integer >= 1"),
    ({"grid": {"p_d": [0.001, 2.0]}},
     "grid.p_d[1]: p_d=2.0: expected a finite number in [0, 1] (probability)"),
])
def test_bad_values_are_named_with_the_accepted_range(patch, text):
    with pytest.raises(SweepError) as e:
        spec_from_mapping({**SMALL, **patch}, label="s.toml")
    assert str(e.value) == f"sweep spec s.toml: {text}"


def test_an_accuracy_preset_in_a_spec_is_a_run_input():
    spec = spec_from_mapping({**SMALL, "parameters": {"accuracy": "fast"}, "grid": {}})
    assert {r.overrides["accuracy"] for r in spec.runs} == {"fast"}
    params = spec.parameters[spec.runs[0].key]
    assert params.iterations == 5 and params.solver_mode == "auto"
    other = spec_from_mapping({**SMALL, "parameters": {"accuracy": "reference"}, "grid": {}})
    assert {r.key for r in spec.runs}.isdisjoint(r.key for r in other.runs)


def test_bad_spec_file_and_cli_exit(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('scenes = ["plain"]\nseeds = [0]\n[grid]\np_d = [0.001, 5]\n')
    r = CliRunner().invoke(main, ["sweep", str(bad), "--out", str(tmp_path / "o")])
    assert r.exit_code == 1 and "grid.p_d[1]" in r.output and "p_d" in r.output, r.output
    assert not (tmp_path / "o").exists()
    (tmp_path / "broken.toml").write_text("scenes = [plain")
    with pytest.raises(SweepError, match="malformed TOML"):
        load_spec(tmp_path / "broken.toml")
    (tmp_path / "s.json").write_text("{}")
    with pytest.raises(SweepError, match="unknown format"):
        load_spec(tmp_path / "s.json")
    with pytest.raises(SweepError, match="cannot be read"):
        load_spec(tmp_path / "missing.toml")


def test_rows_hold_inputs_and_final_metrics(tmp_path):
    spec = spec_from_mapping(SMALL)
    res = run_sweep(spec, tmp_path, workers=1, progress=False, echo=None)
    assert res.ran == 8 and res.skipped == 0 and not res.failed
    rows = table(tmp_path / "results.csv")
    assert [r["key"] for r in rows] == [r.key for r in spec.runs]  # spec order
    for r, run in zip(rows, spec.runs, strict=True):
        assert (r["scene"], r["protocol"], int(r["seed"])) == (run.scene, run.protocol,
                                                              run.seed)
        assert r["status"] == "ok" and r["error"] == ""
        assert int(r["total"]) == int(r["donor"]) + int(r["recipient"]) + int(
            r["transconjugant"])
        assert int(r["mixes"]) == (1 if run.protocol == "mixed" else 0)
        assert r["mix_at"] == ("15" if run.protocol == "mixed" else "")
        assert float(r["sim_minutes"]) == pytest.approx(30, abs=0.25)
        for k in ("Y", "washed_out", "ledger_created", "density", "conjugations"):
            assert r[k] != "", k
    # the row's metrics are those of the same simulation run directly
    run = spec.runs[5]
    assert spec.run_spec(run).simulator().params == spec.parameters[run.key]
    direct = simulate(spec.run_spec(run))
    assert rows[5]["Y"] == str(direct["Y"]) and rows[5]["total"] == str(direct["total"])
    assert json.loads((tmp_path / "spec.json").read_text())["runs"] == 8


def test_resume_runs_only_what_is_missing(tmp_path):
    spec = spec_from_mapping(SMALL)
    run_sweep(spec, tmp_path, workers=2, progress=False, echo=None)
    first = table(tmp_path / "results.csv")
    journal = tmp_path / "runs.jsonl"
    lines = journal.read_text().splitlines()
    assert len(lines) == 8
    again = run_sweep(spec, tmp_path, workers=2, progress=False, echo=None)
    assert (again.ran, again.skipped) == (0, 8)
    assert journal.read_text().splitlines() == lines  # nothing redone
    # an interrupted sweep: three runs finished, the last record torn mid-write
    journal.write_text("\n".join(lines[:3]) + "\n" + lines[3][:40])
    assert len(read_journal(journal)) == 3
    resumed = run_sweep(spec, tmp_path, workers=2, progress=False, echo=None)
    assert (resumed.ran, resumed.skipped) == (5, 3)
    assert table(tmp_path / "results.csv") == first
    assert len(read_journal(journal)) == 8
    # a bigger spec reuses the runs it shares
    bigger = spec_from_mapping({**SMALL, "seeds": [0, 1, 2]})
    res = run_sweep(bigger, tmp_path, workers=1, progress=False, echo=None)
    assert (res.ran, res.skipped) == (4, 8)


def test_failed_run_is_reported_and_the_others_kept(tmp_path):
    (tmp_path / "tiny.toml").write_text(TINY_SCENE)
    spec_file = tmp_path / "sweep.yaml"
    spec_file.write_text("scenes: [tiny.toml]\nseeds: [0, 1]\ngrid: {number_donors: [2, 40]}\n")
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["sweep", str(spec_file), "--out", str(out), "--workers", "2",
                                  "--no-progress"])
    assert r.exit_code == 1, r.output
    assert "2 failed" in r.output and "PlacementError" in r.output
    rows = table(out / "results.csv")
    assert [(r["number_donors"], r["status"]) for r in rows] == [
        ("2", "ok"), ("2", "ok"), ("40", "failed"), ("40", "failed")]
    assert all("does not fit" in r["error"] for r in rows[2:])
    assert rows[0]["donor"] == "2" and rows[2]["donor"] == ""
    rec = read_journal(out / "runs.jsonl")[next(r["key"] for r in rows if r["number_donors"]
                                                 == "40")]
    assert "Traceback" in rec["traceback"]
    # --keep-failed: nothing is run again; by default the failures are retried
    r = CliRunner().invoke(main, ["sweep", str(spec_file), "--out", str(out), "--keep-failed",
                                  "--no-progress"])
    assert r.exit_code == 1 and "0 to run" in r.output, r.output
    r = CliRunner().invoke(main, ["sweep", str(spec_file), "--out", str(out), "--no-progress",
                                  "--dry-run"])
    assert r.exit_code == 0 and "4 runs" in r.output and "2 already done" in r.output


def test_backend_errors():
    with pytest.raises(BackendError, match="backend='dask'"):
        list(run_tasks(simulate, [{}], backend="dask"))
    with pytest.raises(BackendError, match="workers=0"):
        list(run_tasks(simulate, [{}], workers=0))
    with pytest.raises(BackendError, match="--backend ray"):
        list(run_tasks(simulate, [{}], address="auto"))


def test_ray_missing_is_a_clear_error(tmp_path, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_ray(name, *a, **k):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    spec = tmp_path / "s.toml"
    spec.write_text('scenes = ["plain"]\nseeds = [0]\nminutes = 1\n')
    r = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "o"),
                                  "--backend", "ray", "--no-progress"])
    assert r.exit_code == 1 and "conjugation_env[ray]" in r.output, r.output


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray", reason="the Ray backend test needs ray "
                              "(pip install 'conjugation_env[ray]')")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield ray
    ray.shutdown()


def test_ray_sweep_matches_the_process_pool(tmp_path, local_ray):
    spec = spec_from_mapping(SMALL)
    run_sweep(spec, tmp_path / "process", workers=2, progress=False, echo=None)
    res = run_sweep(spec, tmp_path / "ray", backend="ray", progress=False, echo=None)
    assert res.ran == 8 and not res.failed
    assert local_ray.is_initialized()  # the caller's session is used, not shut down
    ours, theirs = table(tmp_path / "process" / "results.csv"), table(
        tmp_path / "ray" / "results.csv")
    assert ours == theirs
    assert len({r["Y"] for r in ours}) > 1  # the runs differ from each other


def test_parquet_table(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet", reason="Parquet output needs pyarrow")
    spec = spec_from_mapping({**SMALL, "seeds": [0]})
    run_sweep(spec, tmp_path, fmt="both", workers=1, progress=False, echo=None)
    t = pq.read_table(tmp_path / "results.parquet").to_pylist()
    rows = table(tmp_path / "results.csv")
    assert [r["key"] for r in t] == [r["key"] for r in rows]
    assert [str(r["Y"]) for r in t] == [r["Y"] for r in rows]


ENV_KW = {"start_minutes": 10.0, "end_minutes": 30.0, "decision_minutes": 5.0}


def _evaluate_rows(tmp_path, name, **kw):
    from training.evaluate import evaluate

    res = evaluate("conjugation_env/Mixing-v0", ["schedule", "random"], episodes=3,
                   out=tmp_path / name, env_kwargs=ENV_KW, echo=None, **kw)
    return res["episodes"]


def test_evaluate_batches_give_the_serial_rows(tmp_path):
    pytest.importorskip("gymnasium")
    serial = _evaluate_rows(tmp_path, "serial")
    assert [(r["policy"], r["episode"]) for r in serial] == [
        (p, i) for p in ("untouched", "schedule", "random") for i in range(3)]
    assert _evaluate_rows(tmp_path, "pool", workers=4) == serial  # 2 batches per policy


def test_validate_and_evaluate_on_ray(tmp_path, local_ray):
    pytest.importorskip("gymnasium")
    from conjugation_env.validation import run_validation

    tiny = {"experiments": ("conjugation",),
            "sizes": {"conjugation": {"replicates": 2, "minutes": 60, "n_permutations": 19}}}
    rows = run_validation(False, tmp_path / "v_ray", 11, echo=lambda s: None, **tiny,
                          backend="ray", workers=2)
    serial = run_validation(False, tmp_path / "v", 11, echo=lambda s: None, **tiny, workers=1)
    assert rows == serial
    assert _evaluate_rows(tmp_path, "ray", backend="ray", workers=2) == _evaluate_rows(
        tmp_path, "serial")


@pytest.mark.parametrize("name, runs", [("mixing_protocols.toml", 60),
                                        ("eight_runs.toml", 8), ("p_d_grid.yaml", 30)])
def test_example_specs_load(name, runs):
    spec = load_spec(Path(__file__).parent.parent / "docs" / "sweeps" / name)
    assert len(spec.runs) == runs
