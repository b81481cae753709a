"""The validation runner: a tiny run of every shipped experiment (1 replicate, short
durations, through ``sizes=``), its files, the pool, the plan and its errors."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from conjugation_env.validation import ROW_KEYS, make_plan, registered, run_validation

#: Sizes of a tiny run: one replicate of every condition, short runs.
TINY = {"conjugation": {"replicates": 1, "minutes": 80, "n_permutations": 49},
        "channel": {"replicates": 1, "minutes": 60},
        "oscillator": {"replicates": 1, "minutes": 120},
        "mixing": {"replicates": 1, "minutes": 60, "mix_at": 40},
        "geometry": {"pipe_replicates": 1, "trap_replicates": 1, "pipe_minutes": 60,
                     "trap_minutes": 60}}
SHIPPED = ("conjugation", "channel", "oscillator", "mixing", "geometry")
EXPECTED_IDS = ["1a", "1b", "1d", "1e", "2a", "2b", "2c", "3a", "3b", "3c", "3d",
                "4a", "4b", "4c", "4d", "S4e", "S4f", "S4g", "S4h", "S4i", "S4j",
                "4k", "4l", "4m", "4n", "S4o", "S4p", "S4q", "S4r", "S4s", "S4t", "4u",
                "5a", "5b", "5c", "5g", "5m", "5d", "5e", "5f", "5k", "5h", "5i", "5j", "5l"]
FIGURES = ("conjugation_dynamics.png", "channel.png", "oscillator.png", "mixing.png",
           "geometry.png")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("validation")
    lines: list[str] = []
    rows = run_validation(quick=False, out=out, seed_base=3, echo=lines.append, workers=1,
                          experiments=SHIPPED, sizes=TINY)
    return rows, out, lines


def test_tiny_run_rows(tiny_run):
    rows, _, _ = tiny_run
    assert [r["id"] for r in rows] == EXPECTED_IDS
    for r in rows:
        assert tuple(r) == ROW_KEYS
        assert r["result"] in ("PASS", "FAIL")
        assert r["claim"] and r["measured"] and r["criterion"] and r["experiment"]
        assert r["figure"].endswith(".png")
    # donors of the deterministic oscillator are in exact synchrony
    assert next(r for r in rows if r["id"] == "3a")["result"] == "PASS"


@pytest.mark.parametrize("experiment", [e for e in registered() if e.name in SHIPPED],
                         ids=lambda e: e.name)
def test_every_experiment_gives_its_listed_rows(tiny_run, experiment):
    rows, _, _ = tiny_run
    assert [r["id"] for r in rows if r["id"] in experiment.ids] == list(experiment.ids)
    assert experiment.claims.strip().startswith(f"{experiment.number}.")
    assert experiment.describe(experiment.full).startswith(f"{experiment.number}.")


def test_tiny_run_files(tiny_run):
    rows, out, lines = tiny_run
    for name in ("summary.csv", "summary.md", "results.json", *FIGURES):
        assert (out / name).stat().st_size > 0, name
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]
    with open(out / "summary.csv", newline="", encoding="utf-8") as f:
        table = list(csv.DictReader(f))
    assert [t["id"] for t in table] == [r["id"] for r in rows]
    assert list(table[0]) == list(ROW_KEYS)
    md = (out / "summary.md").read_text(encoding="utf-8")
    assert "| id | experiment | claim | source | measured | criterion | result |" in md
    assert "Parameter choices and deviations" in md and "iterations per" in md
    assert md.count("**PASS**") + md.count("**FAIL**") == len(rows)
    raw = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert raw["config"]["name"] == "custom" and raw["seed_base"] == 3
    assert raw["config"]["experiments"] == list(SHIPPED)
    assert raw["config"]["sizes"]["mixing"]["mix_at"] == 40
    # conjugation: 1 replicate in 3 conditions; channel: 3 placements; oscillator: 1;
    # mixing: 10 (variant, growth_speed) groups, untouched and mixed; geometry: 3 pipes,
    # 4 trap conditions
    assert len(raw["results"]) == (3 + 3 + 1 + 20 + 7)
    assert {r["key"][0] for r in raw["results"]} == set(SHIPPED)
    text = "\n".join(lines)
    assert "estimated" in text and all(r["id"] in text for r in rows)


def test_single_experiment_and_pool(tmp_path: Path):
    """One experiment alone, through the two-worker pool: same rows as serially."""
    sizes = {"conjugation": {"replicates": 2, "minutes": 60, "n_permutations": 19}}
    rows = run_validation(False, tmp_path / "a", 11, echo=lambda s: None, workers=2,
                          experiments=("conjugation",), sizes=sizes)
    serial = run_validation(False, tmp_path / "b", 11, echo=lambda s: None, workers=1,
                            experiments=("conjugation",), sizes=sizes)
    assert [r["id"] for r in rows] == ["1a", "1b", "1d", "1e"]
    assert rows == serial


def test_run_sizes_and_estimate():
    full, quick = make_plan(), make_plan(quick=True)
    assert full.name == "full" and quick.name == "quick"
    assert full.sizes["mixing"].replicates == 15
    assert quick.sizes["mixing"].replicates < full.sizes["mixing"].replicates
    assert len([t for t in full.tasks(0) if t[0] in SHIPPED]) == 120 + 36 + 12 + 300 + 84
    tiny = make_plan(sizes=TINY, experiments=SHIPPED)
    assert quick.estimate_seconds() < 4 * 60
    assert tiny.estimate_seconds() < quick.estimate_seconds() < full.estimate_seconds()
    assert tiny.sizes["geometry"].sample == full.sizes["geometry"].sample  # not overridden


@pytest.mark.parametrize("kwargs, message", [
    ({"experiments": ("nope",)}, "experiment='nope': expected one of conjugation"),
    ({"sizes": {"mixing": {"replicas": 2}}}, "unknown 'replicas'; expected some of"),
    ({"sizes": {"mixing": {"replicates": 0}}}, "mixing replicates=0: expected an integer >= 1"),
    ({"sizes": {"mixing": {"mix_at": 600}}}, "mix_at=600: expected a finite number in [0, 560]"),
    ({"experiments": ("conjugation",), "sizes": {"mixing": {"replicates": 2}}},
     "sizes for 'mixing': not among the experiments run"),
])
def test_bad_plans_name_the_value(kwargs, message):
    with pytest.raises(ValueError) as err:
        make_plan(**kwargs)
    assert message in str(err.value)
