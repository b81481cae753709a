"""Rewrite the README's generated tables from the files they summarise.

    python docs/update_readme.py        # after `conjugation-env validate --out docs/validation`

The validation table (between the markers ``<!-- validation-table:start -->``
and ``<!-- validation-table:end -->``) is made from ``docs/validation/summary.csv``
by :func:`conjugation_env.validation.report.readme_table`; ``tests/test_readme.py``
checks that the README holds exactly that table.
"""

from __future__ import annotations

import re
from pathlib import Path

from conjugation_env.validation.report import read_summary, readme_table

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SUMMARY = ROOT / "docs" / "validation" / "summary.csv"
START, END = "<!-- validation-table:start -->", "<!-- validation-table:end -->"


def with_table(readme: str, table: str) -> str:
    """``readme`` with the text between the markers replaced by ``table``."""
    pattern = re.compile(re.escape(START) + ".*?" + re.escape(END), re.S)
    if not pattern.search(readme):
        raise SystemExit(f"{README}: no {START} ... {END} block")
    return pattern.sub(lambda _: f"{START}\n{table}{END}", readme, count=1)


def main() -> None:
    table = readme_table(read_summary(SUMMARY))
    README.write_text(with_table(README.read_text(encoding="utf-8"), table), encoding="utf-8")
    print(f"{README}: validation table of {SUMMARY.relative_to(ROOT)} written")


if __name__ == "__main__":
    main()
