"""The scenes reference_pipe and reference_surface reproduce the reference code's set-ups,
and the placement 'reference' places cells as the reference code does."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conjugation_env.runs import sample_iteration
from conjugation_env.sim import Simulator, load_scene, scene_from_mapping
from conjugation_env.sim.placement import PlacementError
from conjugation_env.validation.reference_tables import summary

REFERENCE = dict(width=5, length=15, growth_speed=30, real_Gt=100, max_overlap=5,
                 pymunk_steps=0.2, bac_mass=10, bac_friction=10, washout_margin=10)


def test_pipe_is_the_reference_pipe():
    scene = load_scene("reference_pipe")
    assert (scene.width, scene.height, scene.minutes) == (600, 150, 900)
    assert [(w.a, w.b, w.radius) for w in scene.walls] == [
        ((0, 37.5), (600, 37.5), 5), ((0, 112.5), (600, 112.5), 5)]
    assert sorted(b.side for b in scene.open_boundaries) == ["left", "right"]
    assert scene.effects == {"growth", "division", "washout"}
    (pop,) = scene.populations
    assert (pop.count, pop.region, pop.placement, pop.orientation, pop.elongation) == (
        20, (0, 52.5, 600, 97.5), "reference", None, "birth")
    p = scene.build_parameters()
    assert {k: getattr(p, k) for k in REFERENCE} == REFERENCE
    assert scene.monitor_region == (150, 42.5, 450, 107.5)


def test_surface_is_the_reference_surface():
    scene = load_scene("reference_surface")
    assert (scene.width, scene.height, scene.minutes, scene.walls) == (600, 600, 400, ())
    assert sorted(b.side for b in scene.open_boundaries) == ["bottom", "left", "right", "top"]
    assert "conjugation" in scene.effects
    donors, recipients = scene.populations
    assert (donors.role, donors.count, donors.region) == (0, 20, (220, 240, 300, 360))
    assert (recipients.role, recipients.count, recipients.region) == (1, 20,
                                                                      (300, 240, 380, 360))
    assert {pop.placement for pop in scene.populations} == {"reference"}
    p = scene.build_parameters()
    assert {k: getattr(p, k) for k in REFERENCE} == REFERENCE
    assert (p.p_d, p.p_t1, p.p_t2, p.c_time, p.transconjugants_donate) == (
        0.001, 0.02, 0.05, 450, True)


@pytest.mark.parametrize("name, n", [("reference_pipe", 20), ("reference_surface", 40)])
def test_cells_start_as_the_reference_places_them(name, n):
    """A pole in the region, the centre half a birth length from it along the axis,
    whole-degree angles, birth length."""
    scene = load_scene(name)
    angles, poles_ok = [], []
    for seed in range(30):
        sim = Simulator(scene, seed=seed)
        assert sim.cells.n == n and (sim.cells.elongation == 0).all()
        xy, ang = sim.world.positions(), sim.world.angles()
        pole = xy - 7.5 * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        regions = np.repeat([pop.region for pop in scene.populations],
                            [pop.count for pop in scene.populations], axis=0)
        poles_ok.append(((pole >= regions[:, :2] - 1e-9) & (pole <= regions[:, 2:] + 1e-9))
                        .all())
        angles.append(np.degrees(ang))
    assert all(poles_ok)
    deg = np.concatenate(angles)
    np.testing.assert_allclose(deg, np.round(deg), atol=1e-9)
    assert deg.min() >= 0 and deg.max() <= 360


def test_reference_placement_allows_overlaps_and_keeps_centres_in_the_domain():
    data = {"name": "crowd", "effects": [], "domain": {"width": 100, "height": 100},
            "populations": [{"role": "recipient", "count": 60, "region": [0, 0, 20, 20],
                             "placement": "reference"}]}
    sim = Simulator(scene_from_mapping(data), seed=1)  # 'random' could not place 60 here
    xy = sim.world.positions()
    assert sim.cells.n == 60 and (xy >= 0).all() and (xy <= 100).all()
    data["populations"][0]["placement"] = "random"
    with pytest.raises(PlacementError):
        Simulator(scene_from_mapping(data), seed=1)
    data["populations"][0].update(placement="reference", orientation=90)
    sim = Simulator(scene_from_mapping(data), seed=1)
    np.testing.assert_allclose(sim.world.angles(), math.pi / 2)


@pytest.mark.parametrize("kind, name", [("pipe", "reference_pipe"),
                                        ("surface", "reference_surface")])
def test_the_sample_grid_is_the_reference_grid(kind, name):
    """The sample at minute t after iteration ceil(4.5 t): the reference's `ite`."""
    p = load_scene(name).build_parameters()
    ite = summary(kind)["ite"]
    assert [sample_iteration(p, t) for t in ite.t] == list(ite.mean)
