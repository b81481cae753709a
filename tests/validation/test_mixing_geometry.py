"""The mixing and geometry experiments: their set-ups do what their docstrings say,
and their criteria fail on results that contradict the paper's claims."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conjugation_env.sim import Simulator, load_scene
from conjugation_env.sim.params import rod_area
from conjugation_env.validation.experiments import geometry, mixing
from conjugation_env.validation.stats import fisher_greater


# --- mixing: the two readings and the controls ------------------------------------
def _start_fraction(name: str) -> float:
    scene = load_scene(name)
    p = scene.build_parameters({})
    x0, y0, x1, y1 = scene.populations[0].region
    n = sum(pop.count for pop in scene.populations)
    assert all(pop.region == scene.populations[0].region for pop in scene.populations)
    return n * rod_area(p.width, p.length) / ((x1 - x0) * (y1 - y0))


@pytest.mark.parametrize("reading, lengths", [("A", (30, 20)), ("B", (15, 10))])
def test_mixing_readings_and_controls(reading, lengths):
    _, large, small, _ = mixing.READINGS[reading]
    big = load_scene(f"mixing:{large}").build_parameters({})
    assert (big.length, load_scene(f"mixing:{small}").build_parameters({}).length) == lengths
    for control, (_, area, ipm) in mixing.CONTROLS.items():
        variant, gs = mixing.control_group(reading, control)
        scene = load_scene(f"mixing:{variant}")
        p = scene.build_parameters({} if gs is None else {"growth_speed": gs})
        assert p.length == lengths[1] and p.real_Gt == big.real_Gt
        assert not p.transconjugants_donate
        assert [pop.count for pop in scene.populations] == [10, 20]  # D/R = 50 %
        same_ipm = p.iterations_per_minute == big.iterations_per_minute
        assert same_ipm == ipm
        ratio = _start_fraction(f"mixing:{variant}") / _start_fraction(f"mixing:{large}")
        assert (abs(ratio - 1) < 0.005) == area, (control, ratio)


def test_mixing_default_scene_is_unchanged():
    """The environments' scene: 1x3 at birth, untouched, the 200 x 200 region."""
    scene = load_scene("mixing")
    p = scene.build_parameters({})
    assert (p.width, p.length, p.growth_speed, scene.mix_at) == (5, 30, 30, ())
    assert [pop.region for pop in scene.populations] == [(155, 155, 355, 355)] * 2


def test_mixing_round_at_birth_reading_runs():
    sim = Simulator(load_scene("mixing:1x2_div"), seed=1)
    assert sim.params.length == 2 * sim.params.width
    sim.run(200)
    sim.check_invariants()


def _mixing_results(y: dict, sizes: mixing.Sizes, touch_gain: float = 0.2) -> dict:
    """Synthetic results: Y per (variant, growth_speed, mixed) from ``y`` (default 0.3)
    plus noise."""
    rng = np.random.default_rng(0)
    out = {}
    for task in mixing.tasks(sizes, 0):
        v, gs, mixed, seed = task.key
        before = 0.2 + 0.01 * rng.standard_normal()
        out[task.key] = {"Y": y.get((v, gs, mixed), 0.3) + 0.01 * rng.standard_normal(),
                         "Y_before_mix": 0.2, "iterations_per_minute": 9.0,
                         "start_area_fraction": 0.2, "touching_donor_early": 0.3,
                         "touching_donor_before_mix": before,
                         "touching_donor_after_mix": (before + touch_gain
                                                      + 0.01 * rng.standard_normal())
                         if mixed else math.nan}
    return out


def test_mixing_criteria_fail_when_smaller_cells_are_not_higher(tmp_path):
    sizes = mixing.Sizes(replicates=6)
    mixed_up = {(v, gs, True): 0.45 for v, gs in mixing.conditions(sizes)}
    ev = mixing.evaluate(sizes, _mixing_results(mixed_up, sizes), tmp_path)
    result = {r["id"]: r["result"] for r in ev.rows}
    assert [r["id"] for r in ev.rows] == list(mixing.EXPERIMENT.ids)
    assert {result[i] for i in ("4a", "4b", "4k", "4l", "4u")} == {"PASS"}
    assert {result[i] for ids in mixing.SIZE_IDS.values() for i in ids} == {"FAIL"}
    # higher Y for every smaller-cell condition passes the size rows
    higher = {**mixed_up, **{(*g, m): 0.6 for g in mixing.conditions(sizes)
                             if g[0] not in ("1x3", "1x3_div") for m in (False, True)}}
    ev = mixing.evaluate(sizes, _mixing_results(higher, sizes, touch_gain=0.0), tmp_path)
    result = {r["id"]: r["result"] for r in ev.rows}
    assert {result[i] for ids in mixing.SIZE_IDS.values() for i in ids} == {"PASS"}
    assert result["4u"] == "FAIL"  # the mix left the contacts as they were
    assert "| B | equal iterations per minute and area fraction |" in ev.notes[0]


# --- geometry: the set-ups ---------------------------------------------------------
def test_pipes_run_until_the_colony_washes_out_and_columns_avoid_the_meeting_points():
    for name in geometry.PIPES:
        assert load_scene(name).minutes == geometry.FULL.pipe_minutes == 1500
    scene = load_scene("pipe_columns")
    starts = [(pop.region[0] + pop.region[2]) / 2 for pop in scene.populations]
    meets = [(a + b) / 2 for a, b in zip(starts, starts[1:], strict=False)]
    assert starts == [250, 400, 550] and meets == [325, 475]
    sim = Simulator(scene, seed=0)
    xy = sim.world.positions()
    for column in scene.obstacles:
        assert min(abs(column.center[0] - m) for m in meets) >= 30
        gap = np.linalg.norm(xy - np.asarray(column.center), axis=1).min()
        assert gap > column.radius + sim.params.width  # no start cell on a column


def test_trap_placements_differ_only_in_positions():
    base = load_scene("traps")
    assert base.build_parameters({}).flow_strength == 40  # the environments' default
    for placement, (weak, strong) in geometry.PLACEMENTS.items():
        w, s = load_scene(f"traps:{weak}"), load_scene(f"traps:{strong}")
        pw, ps = w.build_parameters({}), s.build_parameters({})
        assert (pw.flow_strength, ps.flow_strength) == (10, 150)
        assert pw.replace(flow_strength=150) == ps
        assert w.populations == s.populations  # identical initial positioning
        assert [p.strain for p in w.populations] == [p.strain for p in base.populations]
        ys = [pop.region[1] for pop in w.populations[:3]]
        assert (len(set(ys)) == 3) == (placement == "stacked")


def _geometry_results(lost_weak: int, lost_strong: int, n: int) -> dict:
    """Synthetic results: pipes that wash out; traps with so many (replicate, trap)
    cases losing a strain."""
    rng = np.random.default_rng(1)
    out = {}
    t = np.arange(5.0, 101.0, 5.0)
    for scene in geometry.PIPES:
        for k in range(n):
            out[scene, k] = {"seed": k, "minutes": t, "washed": (t > 50).astype(float),
                             **{key: rng.uniform(0.1, 0.2, len(t)) for key in (
                                 "interstrain", "all_touch", "transverse", "outward")}}
    for scene in geometry.trap_scenes():
        lost = lost_strong if "strong" in scene else lost_weak
        for k in range(n):
            end = [[0 if 2 * k + trap < lost else 5, 5, 5] for trap in range(2)]
            out[scene, k] = {"seed": k, "strains": ["d", "a", "b"], "trap_start": [[3, 3, 3]] * 2,
                             "trap_end": end, "in_trap": rng.uniform(0.2, 0.4, 3),
                             "turning": rng.uniform(10, 30, 3)}
    return out


@pytest.mark.parametrize("weak, strong, verdicts", [
    (12, 0, ("PASS", "PASS")), (0, 0, ("FAIL", "FAIL")), (3, 2, ("PASS", "FAIL")),
    (4, 9, ("PASS", "FAIL"))])
def test_lost_strain_criteria(tmp_path, weak, strong, verdicts):
    ev = geometry.evaluate(geometry.FULL, _geometry_results(weak, strong, 12), tmp_path)
    rows = {r["id"]: r["result"] for r in ev.rows}
    assert list(rows) == list(geometry.EXPERIMENT.ids)
    for lost_id, fewer_id in (("5e", "5f"), ("5i", "5j")):
        assert (rows[lost_id], rows[fewer_id]) == verdicts
    # the pipes' synthetic outward share is below 0.5 and nothing differs between them
    assert {rows[i] for i in ("5a", "5b", "5c", "5g", "5m")} == {"FAIL"}


def test_fisher_greater():
    assert fisher_greater(5, 12, 0, 12) == pytest.approx(0.0186, abs=1e-4)
    assert fisher_greater(0, 12, 0, 12) == 1.0
    assert math.isnan(fisher_greater(0, 0, 1, 3))
    with pytest.raises(ValueError, match=r"k_a=5: expected a count in \[0, 4\]"):
        fisher_greater(5, 4, 0, 4)
