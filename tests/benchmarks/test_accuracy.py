"""The accuracy study's smoke test: its table has the promised columns, the
reference rows have zero error, and the files it writes are readable."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _load():
    spec = importlib.util.spec_from_file_location("accuracy_bench",
                                                  ROOT / "benchmarks" / "accuracy.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("accuracy")
    mod = _load()
    rows = mod.main(["--quick", "--blocks", "physics", "program", "--out", str(out)])
    return mod, rows, out


def test_table_columns_and_files(quick):
    mod, rows, out = quick
    with open(out / "accuracy.csv", newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == mod.COLUMNS
        table = list(reader)
    assert len(table) == len(rows) > 0
    for col in ("setting", "wall_s", "time_ratio", "overlap_mean", "overlap_max",
                "count_dmean", "count_ks", "Y_dmean", "Y_ks", "density_dmean", "density_ks",
                "program_error"):
        assert col in mod.COLUMNS
    assert "| setting |" in (out / "accuracy.md").read_text()
    assert (out / "accuracy_pareto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_reference_rows_have_zero_error(quick):
    mod, rows, _ = quick
    refs = [r for r in rows if r["knob"] == "reference"]
    assert {r["block"] for r in refs} == {"physics", "program"}
    for r in refs:
        assert r["time_ratio"] == 1.0
        for col in mod.ERRORS:
            assert r[col] == 0.0, (r["setting"], col)
    others = [r for r in rows if r["knob"] != "reference"]
    # a cruder setting is measured against the reference, not against itself
    assert any(r["program_error"] > 0 for r in others if r["block"] == "program")
