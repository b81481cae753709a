"""The experiment registry: an experiment registered here, in a test, is found and
run by the suite with no edit to the suite; bad experiments are refused."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from conjugation_env.runs import RunSpec, run
from conjugation_env.validation import (
    Evaluation,
    Experiment,
    Task,
    get,
    make_plan,
    register,
    registered,
    run_validation,
    unregister,
)
from conjugation_env.validation.registry import seeds, select
from conjugation_env.validation.report import row


@dataclass(frozen=True)
class ToySizes:
    replicates: int = 2
    minutes: float = 10.0
    fail_seed: int = -1


def toy_simulate(seed: int, minutes: float, fail_seed: int) -> dict[str, Any]:
    """A few minutes of ``plain`` (module level: the pool pickles it by reference)."""
    if seed == fail_seed:
        raise RuntimeError(f"toy failure at seed {seed}")
    sim = run(RunSpec("plain", seed=seed, minutes=minutes))
    return {"seed": seed, "total": sim.counts()["total"]}


def toy_tasks(sizes: ToySizes, seed_base: int) -> list[Task]:
    return [Task((s,), toy_simulate, dict(seed=s, minutes=sizes.minutes,
                                          fail_seed=sizes.fail_seed), 0.1)
            for s in seeds(seed_base, sizes.replicates)]


def toy_evaluate(sizes: ToySizes, results: dict, out: Path) -> Evaluation:
    totals = [r["total"] for r in select(results)]
    return Evaluation([row("T1", "toy (plain)", "the colony grows", f"{totals}",
                           "every replicate has >= 40 cells", min(totals) >= 40,
                           replicates=f"{len(totals)}")], ["**9. Toy.** measured."])


TOY = Experiment(name="toy", number=9, ids=("T1",), full=ToySizes(), quick=ToySizes(1),
                 tasks=toy_tasks, evaluate=toy_evaluate,
                 describe=lambda s: f"9. toy, {s.replicates} replicates.",
                 claims="9. Toy: the colony grows.")


@pytest.fixture
def toy():
    register(TOY)
    yield TOY
    unregister("toy")


def test_shipped_experiments_are_registered_in_order():
    names = [e.name for e in registered()]
    assert names[:5] == ["conjugation", "channel", "oscillator", "mixing", "geometry"]
    assert [e.number for e in registered()][:5] == [1, 2, 3, 4, 5]
    assert get("mixing").full.replicates == 15


def test_a_registered_experiment_is_found_and_run(toy, tmp_path):
    assert get("toy") is toy and registered()[-1] is toy
    assert "toy" in make_plan().sizes  # the default plan runs every registered one
    lines: list[str] = []
    rows = run_validation(False, tmp_path, 5, echo=lines.append, workers=1,
                          experiments=("toy",))
    assert [r["id"] for r in rows] == ["T1"] and rows[0]["measured"] == "[40, 40]"
    md = (tmp_path / "summary.md").read_text(encoding="utf-8")
    assert "9. toy, 2 replicates." in md and "**9. Toy.** measured." in md
    quick = run_validation(True, tmp_path / "quick", 5, echo=lambda s: None, workers=1,
                           experiments=("toy",))
    assert quick[0]["replicates"] == "1"


def test_a_failed_simulation_raises_naming_it(toy, tmp_path):
    with pytest.raises(RuntimeError, match=r"simulation \('toy', 6\) failed: RuntimeError: "
                                           r"toy failure at seed 6"):
        run_validation(False, tmp_path, 5, echo=lambda s: None, workers=1,
                       experiments=("toy",), sizes={"toy": {"fail_seed": 6}})


def test_rows_with_undeclared_ids_are_refused(tmp_path):
    bad = Experiment(name="bad_rows", number=9, ids=("B1",), full=ToySizes(1),
                     quick=ToySizes(1), tasks=toy_tasks, evaluate=toy_evaluate,
                     describe=lambda s: "9. bad.")
    register(bad)
    try:
        with pytest.raises(ValueError, match="row 'T1'.*an id among \\('B1',\\)"):
            run_validation(False, tmp_path, 5, echo=lambda s: None, workers=1,
                           experiments=("bad_rows",))
    finally:
        unregister("bad_rows")


def test_bad_experiments_are_refused(toy):
    with pytest.raises(ValueError, match="'toy' is already registered"):
        register(Experiment(**{**TOY.__dict__}))
    with pytest.raises(ValueError, match="name='a b': expected a Python identifier"):
        Experiment(**{**TOY.__dict__, "name": "a b"})
    with pytest.raises(ValueError, match="number=0: expected an integer >= 1"):
        Experiment(**{**TOY.__dict__, "number": 0})
    with pytest.raises(ValueError, match="quick=3: expected a dataclass instance"):
        Experiment(**{**TOY.__dict__, "quick": 3})
    with pytest.raises(TypeError, match="expected an Experiment"):
        register("toy")
