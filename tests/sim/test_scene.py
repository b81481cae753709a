"""Scenes: validation errors, TOML/YAML files, variants, shipped scenes."""

from __future__ import annotations

import copy
import textwrap

import numpy as np
import pytest

from conjugation_env.sim import (
    EFFECTS,
    SceneError,
    Simulator,
    load_scene,
    scene_from_mapping,
    shipped_scenes,
)

from .helpers import scene_mapping

GOOD = scene_mapping(["growth", "division", "washout"], width=300, height=100,
                     open_sides=["left", {"side": "right", "from": 10, "to": 90}],
                     walls=[{"a": [0, 5], "b": [300, 5]},
                            {"points": [[0, 95], [150, 90], [300, 95]], "radius": 2}],
                     obstacles=[{"center": [150, 50], "radius": 8}],
                     populations=[{"strain": "s1", "role": "donor", "count": 3,
                                   "region": [20, 20, 120, 80]},
                                  {"strain": "s2", "role": "recipient", "count": 4,
                                   "region": [180, 20, 280, 80], "orientation": 90}],
                     parameters={"growth_speed": 10}, monitor={"region": [100, 0, 200, 100]})


def _bad(change, *words):
    data = copy.deepcopy(GOOD)
    change(data)
    with pytest.raises(SceneError) as e:
        scene_from_mapping(data)
    for w in words:
        assert w in str(e.value), str(e.value)


def test_good_mapping_is_read_in_full():
    s = scene_from_mapping(GOOD)
    assert s.effects == frozenset({"growth", "division", "washout"})
    assert (s.width, s.height) == (300, 100)
    assert [(b.side, b.lo, b.hi) for b in s.open_boundaries] == [("left", 0, 100),
                                                                 ("right", 10, 90)]
    assert len(s.walls) == 3 and s.walls[2].radius == 2  # the polyline is 2 segments
    assert s.obstacles[0].center == (150, 50)
    assert s.strains == ("s1", "s2")
    assert s.populations[1].orientation == 90
    assert s.monitor_region == (100, 0, 200, 100)
    assert s.build_parameters().growth_speed == 10
    assert s.build_parameters({"growth_speed": 3}).growth_speed == 3
    sim = Simulator(s, seed=0)
    assert sim.cells.n == 7
    assert sorted(sim.cells.strain.tolist()) == [0, 0, 0, 1, 1, 1, 1]


def test_unknown_top_level_key():
    _bad(lambda d: d.update(colour="red"), "colour", "unknown key")


def test_unknown_effect():
    _bad(lambda d: d.update(effects=["growth", "teleport"]), "teleport", "effects")


def test_zero_length_wall():
    _bad(lambda d: d["walls"].append({"a": [10, 10], "b": [10, 10]}), "walls[2]",
         "zero-length")
    _bad(lambda d: d["walls"].append({"points": [[1, 1], [5, 5], [5, 5]]}), "zero-length")


@pytest.mark.parametrize("region", [[20, 20, 320, 80], [-1, 20, 100, 80], [20, 20, 100, 101]])
def test_population_region_outside_domain(region):
    _bad(lambda d: d["populations"][0].update(region=region), "populations[0].region",
         "outside the domain")


def test_washout_without_open_boundary():
    _bad(lambda d: d["domain"].update(open=[]), "washout", "open boundary")


@pytest.mark.parametrize("change, words", [
    (lambda d: d["domain"].update(width=0), ["domain.width"]),
    (lambda d: d["domain"].update(open=["north"]), ["north"]),
    (lambda d: d["domain"].update(open=[{"side": "left", "from": 50, "to": 20}]),
     ["domain.open[0]"]),
    (lambda d: d["populations"][0].update(role="alien"), ["alien"]),
    (lambda d: d["populations"][0].update(count=-1), ["count"]),
    (lambda d: d["populations"][0].update(count=2.5), ["count"]),
    (lambda d: d["populations"][0].pop("region"), ["region"]),
    (lambda d: d["populations"][0].update(region=[50, 20, 40, 80]), ["x0 < x1"]),
    (lambda d: d["populations"][0].update(placement="spiral"), ["spiral"]),
    (lambda d: d.update(populations=[]), ["at least one population"]),
    (lambda d: d["walls"][0].update(radius=0), ["walls[0].radius"]),
    (lambda d: d["walls"][0].pop("b"), ["walls[0]"]),
    (lambda d: d["obstacles"][0].pop("radius"), ["obstacles[0]"]),
    (lambda d: d.update(parameters={"p_d": 2}), ["parameters", "p_d", "[0, 1]"]),
    (lambda d: d.update(parameters={"bogus": 2}), ["bogus"]),
    (lambda d: d.update(effects=["program"]), ["program"]),
    (lambda d: d.update(program="clock"), ["clock", "unknown program"]),
    (lambda d: d["monitor"].update(region=[0, 0, 400, 100]), ["monitor.region"]),
    (lambda d: d.update(minutes=-5), ["minutes"]),
    (lambda d: d.update(outputs={"metrics_interval": 0}), ["metrics_interval"]),
])
def test_other_errors_name_the_key(change, words):
    _bad(change, *words)


@pytest.mark.parametrize("change, text", [
    (lambda d: d.update(minutes=-5),
     "scene 'test': minutes=-5: expected a finite number in (0, 1e+06] (simulated minutes)"),
    (lambda d: d["walls"][0].update(radius=0),
     "walls[0].radius=0: expected a finite number > 0 (lattice units)"),
    (lambda d: d["populations"][1].update(region=[180, 20, "x", 80]),
     "populations[1].region[2]='x': expected a finite number"),
    (lambda d: d["populations"][0].update(placement="spiral"),
     "populations[0].placement='spiral': expected one of 'random', 'lattice', 'even', 'reference'"),
])
def test_bad_values_are_named_with_the_accepted_range(change, text):
    """Numbers and names are checked by conjugation_env.checks: key, value and range."""
    _bad(change, text)


def test_not_a_table():
    with pytest.raises(SceneError):
        scene_from_mapping(["not", "a", "table"])


def test_malformed_toml(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\neffects = ["growth"\n[domain\n')
    with pytest.raises(SceneError, match="malformed TOML") as e:
        load_scene(path)
    assert str(path) in str(e.value)


def test_malformed_yaml(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: x\neffects: [growth\n  - : :\n")
    with pytest.raises(SceneError, match="malformed YAML"):
        load_scene(path)


def test_unknown_file_format_and_missing_scene(tmp_path):
    path = tmp_path / "scene.json"
    path.write_text("{}")
    with pytest.raises(SceneError, match="unknown format"):
        load_scene(path)
    with pytest.raises(SceneError, match="no scene"):
        load_scene(tmp_path / "nothing_here.toml")
    with pytest.raises(SceneError, match="plain"):   # lists the shipped scenes
        load_scene("no_such_scene")


YAML_SCENE = """\
name: tiny
description: a YAML scene
effects: [growth, conjugation]
domain: {width: 120, height: 80}
walls:
  - {a: [0, 2], b: [120, 2]}
populations:
  - {strain: d, role: donor, count: 2, region: [10, 10, 60, 70]}
  - {strain: r, role: recipient, count: 3, region: [60, 10, 110, 70], placement: random}
parameters: {p_d: 0.5, growth_speed: 7}
"""


@pytest.mark.parametrize("suffix", [".yaml", ".yml"])
def test_yaml_scene_loads(tmp_path, suffix):
    path = tmp_path / f"tiny{suffix}"
    path.write_text(YAML_SCENE)
    s = load_scene(path)
    assert s.name == "tiny" and s.description == "a YAML scene"
    assert s.effects == frozenset({"growth", "conjugation"})
    assert s.strains == ("d", "r")
    p = s.build_parameters()
    assert (p.p_d, p.growth_speed) == (0.5, 7)
    sim = Simulator(s, seed=1)
    assert sim.cells.n == 5
    sim.run(10)
    sim.check_invariants()


def test_toml_and_yaml_give_the_same_scene(tmp_path):
    import yaml

    data = yaml.safe_load(YAML_SCENE)
    toml = textwrap.dedent("""\
        name = "tiny"
        description = "a YAML scene"
        effects = ["growth", "conjugation"]
        domain = {width = 120, height = 80}
        walls = [{a = [0, 2], b = [120, 2]}]
        parameters = {p_d = 0.5, growth_speed = 7}

        [[populations]]
        strain = "d"
        role = "donor"
        count = 2
        region = [10, 10, 60, 70]

        [[populations]]
        strain = "r"
        role = "recipient"
        count = 3
        region = [60, 10, 110, 70]
        placement = "random"
        """)
    (tmp_path / "tiny.toml").write_text(toml)
    assert load_scene(tmp_path / "tiny.toml") == scene_from_mapping(data)


def test_effects_default_and_all_known():
    data = copy.deepcopy(GOOD)
    del data["effects"]
    s = scene_from_mapping(data)
    assert s.effects == frozenset({"growth", "division", "conjugation"})
    assert set(EFFECTS) == {"growth", "division", "conjugation", "program", "washout", "flow"}


# --- shipped scenes -------------------------------------------------------------
def test_shipped_scenes_exist():
    shipped = shipped_scenes()
    assert {"plain", "channel"} <= set(shipped)
    for path in shipped.values():
        assert path.exists()


@pytest.mark.parametrize("name", sorted(shipped_scenes()))
def test_every_shipped_scene_builds_and_steps(name):
    scene = load_scene(name)
    sim = Simulator(scene, seed=0)
    assert sim.cells.n > 0
    sim.run(5)
    sim.check_invariants()


def test_plain_scene_matches_the_paper():
    s = load_scene("plain")
    p = s.build_parameters()
    assert (p.width, p.length, p.growth_speed, p.c_time) == (5, 15, 30, 450)
    assert (p.p_d, p.p_t1, p.p_t2) == (0.001, 0.02, 0.05)
    assert {"growth", "division", "conjugation"} <= s.effects
    sim = Simulator(s, seed=0)
    assert sim.counts()["donor"] == 20 and sim.counts()["recipient"] == 20


def test_cross_scene_matches_the_reference_script():
    """The reference's cross.py: wall centrelines 117 and 183 (radius 5, arms 56 wide
    inside), 20 donors in the left arm and 20 recipients in the right, c_time 10."""
    s = load_scene("cross")
    p = s.build_parameters()
    assert (p.width, p.length, p.growth_speed, p.c_time, p.network_steps) == (5, 15, 30, 10, 18)
    assert (p.p_d, p.p_t1, p.p_t2) == (0.001, 0.02, 0.05)
    assert {w.radius for w in s.walls} == {5}
    assert {c for w in s.walls for c in (*w.a, *w.b)} == {0, 117, 183, 300}
    sim = Simulator(s, seed=0)
    xy, role = sim.world.positions(), sim.cells.role
    assert sim.counts()["donor"] == 20 and sim.counts()["recipient"] == 20
    assert (xy[role == 0, 0] < 117).all() and (xy[role == 1, 0] > 183).all()
    assert (xy[:, 1] > 122 + 5).all() and (xy[:, 1] < 178 - 5).all()


@pytest.mark.parametrize("variant, n", [("test1", 12), ("test2", 12), ("test3", 12)])
def test_channel_variants(variant, n):
    scene = load_scene(f"channel:{variant}")
    assert scene.name == f"channel:{variant}"
    sim = Simulator(scene, seed=0)
    assert sim.cells.n == n
    xy = sim.world.positions()
    # all cells inside the channel between the walls
    assert (xy[:, 1] > 5).all() and (xy[:, 1] < 80).all()
    # random angles (as every reference script), clear of both walls at any angle
    assert np.ptp(sim.world.angles()) > 0.5
    assert (xy[:, 1] >= 17).all() and (xy[:, 1] <= 68).all()
    if variant == "test2":
        assert (xy[:, 0] >= 200).all() and (xy[:, 0] <= 400).all()
    sim.run(5)
    sim.check_invariants()


def test_channel_test1_has_more_cells_in_the_centre():
    sim = Simulator(load_scene("channel:test1"), seed=0)
    x = sim.world.positions()[:, 0]
    centre = ((x >= 200) & (x <= 400)).sum()
    assert centre >= 8 and centre > len(x) - centre


def test_channel_test3_spreads_cells_along_the_channel():
    sim = Simulator(load_scene("channel:test3"), seed=0)
    x = np.sort(sim.world.positions()[:, 0])
    region = (30, 570)
    assert x[0] < region[0] + 0.15 * (region[1] - region[0])
    assert x[-1] > region[1] - 0.15 * (region[1] - region[0])
    gaps = np.diff(x)
    assert gaps.max() < 2 * gaps.min() + 1e-9  # evenly: no crowding at one end


def test_unknown_variant():
    with pytest.raises(SceneError, match="test9"):
        load_scene("channel:test9")
    with pytest.raises(SceneError, match="variant"):
        load_scene("plain:test1")
