"""The accuracy study's smoke test: its table has the promised columns, the
reference rows have zero error, and the files it writes are readable."""

from __future__ import annotations

import csv

import pytest

from tests.scripts import load_script


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("accuracy")
    mod = load_script("benchmarks/accuracy.py")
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


def test_traps_and_dense_blocks(tmp_path):
    """The flow scene and the dense colony: a reference row with zero error per block,
    the other rows timed against it, the dense block's cost per iteration given."""
    mod = load_script("benchmarks/accuracy.py")
    rows = mod.main(["--quick", "--blocks", "traps", "dense", "--out", str(tmp_path)])
    for block in ("traps", "dense"):
        mine = [r for r in rows if r["block"] == block]
        assert mine[0]["knob"] == "reference" and mine[0]["time_ratio"] == 1.0
        assert all(mine[0][c] == 0.0 for c in mod.ERRORS)
        assert len(mine) >= 2 and all(r["time_ratio"] > 0 for r in mine)
    assert all(r["ms_per_iteration"] > 0 for r in rows if r["block"] == "dense")
    text = (tmp_path / "accuracy.md").read_text()
    assert "**traps**" in text and "**dense**" in text
