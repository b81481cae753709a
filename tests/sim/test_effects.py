"""Absent effects are never built or stepped."""

from __future__ import annotations

import numpy as np
import pytest

from conjugation_env.sim import DONOR, RECIPIENT, STAGES, Simulator, scene_from_mapping
from conjugation_env.sim.conjugation import Conjugation
from conjugation_env.sim.division import Division
from conjugation_env.sim.growth import Elongation
from conjugation_env.sim.physics import Physics
from conjugation_env.sim.programs import ProgramStage
from conjugation_env.sim.simulator import STAGE_TABLE
from conjugation_env.sim.washout import WashOut

from .helpers import scene_mapping

#: What runs each optional stage: (class, method).
STAGE_METHODS = {"springs": (Simulator, "_count_down_pili"), "program": (ProgramStage, "__call__"),
                 "division": (Division, "__call__"), "elongation": (Elongation, "__call__"),
                 "conjugation": (Conjugation, "__call__"), "washout": (WashOut, "__call__"),
                 "flow": (Physics, "sample_flow")}
EFFECT_OF = {name: effect for name, effect in STAGE_TABLE if effect is not None}


FLOW = {"inlets": [{"side": "left", "from": 50, "to": 250}],
        "outlets": [{"side": "right", "from": 50, "to": 250}]}


def _populated(effects, **kw):
    data = scene_mapping(
        effects, width=300, height=300, open_sides=["left"],
        populations=[{"role": "donor", "count": 5, "region": [100, 100, 200, 200],
                      "elongation": "random"},
                     {"role": "recipient", "count": 10, "region": [100, 100, 200, 200],
                      "elongation": "random"}],
        parameters={"growth_speed": 3, "p_d": 1.0, "p_t1": 1.0, "p_t2": 1.0}, **kw)
    if "flow" in effects:
        data["flow"] = FLOW
    return Simulator(scene_from_mapping(data), seed=2)


def test_scene_without_conjugation_has_no_pili_and_no_conjugation_time():
    sim = _populated(["growth", "division"])
    sim.run(150)
    assert sim.ledger.counts()["divided"] > 0          # the scene is alive
    assert sim.timings["conjugation"] == 0 and sim.timings["springs"] == 0
    assert sim.timings["program"] == 0 and sim.timings["washout"] == 0
    assert sim.timings["division"] > 0 and sim.timings["elongation"] > 0
    assert sim.conjugations == 0 and len(sim.world.space.constraints) == 0
    assert not sim.cells.conjugating.any()
    assert np.count_nonzero(sim.cells.role == 2) == 0
    assert set(sim.timing_report()) == {"division", "elongation", "physics"}


def test_scene_with_conjugation_does_time_it():
    """Control for the test above: the same scene with conjugation converts cells."""
    sim = _populated(["growth", "division", "conjugation"])
    sim.run(150)
    assert sim.conjugations > 0
    assert sim.timings["conjugation"] > 0 and sim.timings["springs"] > 0


def test_without_program_effect_there_are_no_program_columns():
    # a program name alone does not turn the effect on
    sim = _populated(["growth", "conjugation"], program="oscillator")
    assert sim.program is None
    assert sim.cells.program.shape == (sim.cells.n, 0)
    sim.run(60)
    assert sim.cells.program.shape == (sim.cells.n, 0)
    with_program = _populated(["growth", "conjugation", "program"], program="oscillator")
    assert with_program.cells.program.shape == (with_program.cells.n, 2)


@pytest.mark.parametrize("effects", [[], ["growth"], ["division"], ["conjugation"],
                                     ["growth", "division", "washout"],
                                     ["conjugation", "program"]])
def test_stages_of_absent_effects_are_never_called(monkeypatch, effects):
    def boom(self, *a, **k):
        raise AssertionError("stage of an absent effect was called")

    for stage, (owner, method) in STAGE_METHODS.items():
        if EFFECT_OF[stage] not in effects:
            monkeypatch.setattr(owner, method, boom)
    sim = _populated(effects, program="oscillator")
    sim.run(40)
    assert sim.iteration == 40
    assert set(sim.active_stages) == {s for s in STAGES if s == "physics"
                                      or EFFECT_OF[s] in effects}
    for stage in STAGES:
        if stage != "physics" and EFFECT_OF[stage] not in effects:
            assert sim.timings[stage] == 0


@pytest.mark.parametrize("stage", sorted(STAGE_METHODS))
def test_stages_of_present_effects_are_called(monkeypatch, stage):
    """Control: the same monkeypatch does fire when the effect is present."""
    def boom(self, *a, **k):
        raise RuntimeError(stage)

    monkeypatch.setattr(*STAGE_METHODS[stage], boom)
    sim = _populated([EFFECT_OF[stage]], program="oscillator")
    with pytest.raises(RuntimeError, match=stage):
        sim.run(3)


def test_absent_growth_means_constant_length_and_no_division():
    sim = Simulator(scene_from_mapping(scene_mapping(["conjugation"])), seed=0)
    d = sim.add_cell(100, 100, 0.0, DONOR, elongation=(15, 0))
    sim.add_cell(100, 109.6, 0.0, RECIPIENT)
    sim.run(100)
    assert sim.cells.n == 2 and sim.cells.elongation[sim.row_of_id[d]] == 15
