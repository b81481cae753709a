"""A tiny run of the experiment 'reference' through run_validation: its rows, notes and
figures; the scalars are judged only in runs as long as the reference's."""

from __future__ import annotations

from pathlib import Path

import pytest

from conjugation_env.validation import get, run_validation
from conjugation_env.validation.experiments.reference import IDS, Sizes

TINY = {"reference": {"pipe_replicates": 1, "pipe_minutes": 60, "surface_replicates": 2,
                      "surface_minutes": 400}}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference")
    rows = run_validation(quick=False, out=out, seed_base=5, echo=lambda _: None, workers=1,
                          experiments=["reference"], sizes=TINY)
    return rows, out


def test_rows(tiny):
    rows, _ = tiny
    ids = [r["id"] for r in rows]
    assert ids == [i for i in IDS if i in ids]  # in the declared order
    assert "Rpipe-N" in ids and "Rsurf-first_T_time" in ids
    assert not [i for i in ids if i == "Rpipe-t_full"]  # a 60-min pipe: no scalars
    for r in rows:
        assert r["result"] in ("PASS", "FAIL")
        assert r["source"].startswith("reference code statistics (")
        assert r["measured"] and r["criterion"] and r["figure"].endswith(".png")
    n = next(r for r in rows if r["id"] == "Rpipe-N")
    assert "holds at" in n["measured"] and "reference against itself" in n["measured"]


def test_notes_and_figures(tiny):
    _, out = tiny
    md = (out / "summary.md").read_text(encoding="utf-8")
    assert "| statistic | reference 60 min | this 60 min |" in md
    assert "| statistic | reference 300 min | this 300 min | reference 400 min |" in md
    assert "expected effects of the deliberate departures" in md
    for name in ("reference_pipe.png", "reference_surface.png"):
        assert (Path(out) / name).stat().st_size > 0


def test_experiment_is_registered_with_its_sizes():
    e = get("reference")
    assert e.claims.startswith("6.") and e.describe(e.full).startswith("6.")
    assert (e.full.pipe_replicates, e.full.pipe_minutes) == (12, 900)
    assert (e.full.surface_replicates, e.full.surface_minutes) == (20, 400)
    assert len(e.tasks(e.full, 0)) == 12 + 20
    assert [t.key for t in e.tasks(e.quick, 7)] == [("pipe", 7), ("pipe", 8), ("surface", 7),
                                                    ("surface", 8)]
    with pytest.raises(ValueError, match="pipe_minutes"):
        Sizes(pipe_minutes=1000)
