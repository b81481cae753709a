"""The README's generated tables agree with the files they summarise."""

from __future__ import annotations

from pathlib import Path

from conjugation_env.validation.report import read_summary, readme_table
from tests.scripts import load_script

ROOT = Path(__file__).resolve().parents[1]


def test_validation_table_is_the_one_of_docs_validation():
    mod = load_script("docs/update_readme.py")
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    table = readme_table(read_summary(ROOT / "docs" / "validation" / "summary.csv"))
    assert mod.with_table(readme, table) == readme, (
        "README's validation table differs from docs/validation/summary.csv: run "
        "python docs/update_readme.py")


def test_the_summary_counts_agree_with_its_rows():
    rows = read_summary(ROOT / "docs" / "validation" / "summary.csv")
    md = (ROOT / "docs" / "validation" / "summary.md").read_text(encoding="utf-8")
    passed = sum(r["result"] == "PASS" for r in rows)
    assert f"{passed} PASS, {len(rows) - passed} FAIL" in md
