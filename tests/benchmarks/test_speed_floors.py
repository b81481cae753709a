"""The speed benchmarks that set each goal against pymunk's own floor: their tables
print what their headers promise, and their arithmetic is the one the README quotes."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.scripts import ROOT


def _run(script: str, *args: str) -> list[list[str]]:
    res = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), *args],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    return [line.split() for line in res.stdout.strip().splitlines()]


def test_against_original_times_each_count_against_the_bare_step():
    lines = _run("against_original.py", "--cells", "250", "--rounds", "1",
                 "--settings", "balanced", "--donors", "plain", "oscillator")
    assert lines[0][:4] == ["setting", "donors", "target", "cells"]
    rows = lines[1:]
    assert [r[1] for r in rows] == ["plain", "oscillator"]
    original = {"plain": 2.7, "oscillator": 8.3}
    for setting, donors, target, cells, mn, med, bare_mn, bare_med, orig, speed, floor in rows:
        assert setting == "balanced" and int(target) == 250
        assert int(cells) >= 250  # timed once the colony has passed the count
        assert 0 < float(mn) <= float(med) and 0 < float(bare_mn) <= float(bare_med)
        assert float(orig) == original[donors]
        assert float(speed.rstrip("x")) == pytest.approx(float(orig) / float(med), rel=0.03)
        assert float(floor.rstrip("x")) == pytest.approx(float(orig) / float(bare_med),
                                                         rel=0.03)


def test_against_original_refuses_a_window_smaller_than_the_scene(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    from tests.scripts import load_script

    mod = load_script("benchmarks/against_original.py")
    scene = mod.surface_scene(1000.0, oscillator=True)
    assert (scene.width, scene.height) == (1000.0, 1000.0)
    assert "program" in scene.effects
    with pytest.raises(ValueError, match="--window=500"):
        mod.surface_scene(500.0, oscillator=False)


def test_episode_cost_reports_the_episode_against_its_pymunk_floor():
    lines = _run("episode_cost.py", "--episodes", "1", "--accuracy", "fast", "--probe", "2")
    assert "Mixing-v0" in " ".join(lines[0])
    row = lines[-1]
    assert row[0] == "fast" and len(row) == 1 + 4 * 3 + 1
    episode, floor, ratio = float(row[1]), float(row[4]), float(row[7])
    assert episode > 0 and floor > 0
    assert ratio == pytest.approx(episode / floor, rel=0.02, abs=2e-3)
    assert int(row[-1]) > 60  # the colony grew from the 60 cells the episode starts with


def test_env_throughput_reports_the_speed_up_and_what_holds_it_back():
    lines = _run("env_throughput.py", "--ids", "conjugation_env/Mixing-v0", "--steps", "2",
                 "--envs", "2", "--repeats", "2", "--no-sb3")
    text = [" ".join(line) for line in lines]
    singles = [t for line, t in zip(lines, text, strict=True) if line[1] == "single"]
    vectors = [t for line, t in zip(lines, text, strict=True)
               if line[1:3] == ["async", "x2"] and "the single run before it" in t]
    assert len(singles) == len(vectors) == 2
    assert all("simulator" in t and "ms per step" in t for t in singles + vectors)
    assert all("lockstep wait" in t for t in vectors)
    summary = text[-1]
    assert "speed-up over 2 repeats" in summary and "of 2x" in summary


def test_grown_space_times_the_same_colony_four_ways():
    lines = _run("grown_space.py", "--cells", "60", "--iterations", "40", "--steps", "2",
                 "--rounds", "1")
    assert lines[0][:3] == ["iteration", "cells", "fresh"]
    (iteration, cells, fresh, own, reindexed, moved), = lines[1:]
    assert int(iteration) == 40 and int(cells) >= 60
    assert float(fresh) > 0 and min(float(own), float(reindexed), float(moved)) > 0


def test_moving_a_space_keeps_every_body_shape_and_pilus(monkeypatch):
    """The moved space holds the same objects, and the old one is left empty."""
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    from tests.scripts import load_script

    mod = load_script("benchmarks/grown_space.py")
    sim = mod._grown(60, 40, seed=0)
    old = sim.world.space
    bodies, shapes, pili = set(old.bodies), set(old.shapes), set(old.constraints)
    new = mod.moved_into_new_space(sim)
    assert set(new.bodies) == bodies and len(new.shapes) == len(shapes)
    assert set(new.constraints) == pili
    assert (new.iterations, new.collision_slop) == (old.iterations, old.collision_slop)
    assert not old.bodies and not old.constraints
    new.step(sim.params.pymunk_steps)
