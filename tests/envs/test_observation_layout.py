"""The observation layout (named parts, never indices) and the occupancy grid of arrays."""

from __future__ import annotations

import numpy as np
import pytest

from conjugation_env.envs.conjugation import ConjugationEnv
from conjugation_env.envs.observation import (
    SCALAR_NAMES,
    ObservationLayout,
    occupancy_grid,
    role_grid,
)

from .conftest import SHORT, make_short


def test_split_names_the_same_parts_of_dict_and_flat_observations():
    d = ConjugationEnv("mixing", **SHORT, grid_shape=(6, 8))
    f = ConjugationEnv("mixing", **SHORT, grid_shape=(6, 8), flat_obs=True)
    parts_d = d.observation_layout.split(d.reset(seed=1)[0])
    parts_f = f.observation_layout.split(f.reset(seed=1)[0])
    assert parts_d["grid"].shape == parts_f["grid"].shape == (3, 6, 8)
    np.testing.assert_array_equal(parts_d["grid"], parts_f["grid"])
    np.testing.assert_array_equal(parts_d["scalars"], parts_f["scalars"])
    for k, name in enumerate(SCALAR_NAMES):
        assert parts_d[name] == parts_f[name] == float(parts_d["scalars"][k])
    assert parts_d["mixes_left"] == 1.0 and parts_d["progress"] == 0.0


def test_without_the_grid_the_observation_is_the_same_scalars_alone():
    full = ConjugationEnv("mixing", **SHORT, grid_shape=6)
    bare = ConjugationEnv("mixing", **SHORT, grid_shape=6, grid_obs=False)
    flat = ConjugationEnv("mixing", **SHORT, grid_shape=6, grid_obs=False, flat_obs=True)
    obs = [env.reset(seed=2)[0] for env in (full, bare, flat)]
    for _ in range(3):
        assert set(obs[1]) == {"scalars"} and obs[2].shape == (len(SCALAR_NAMES),)
        np.testing.assert_array_equal(obs[0]["scalars"], obs[1]["scalars"])
        np.testing.assert_array_equal(obs[0]["scalars"], obs[2])
        parts = flat.observation_layout.split(obs[2])
        assert parts["grid"] is None and parts["Y"] == float(obs[0]["scalars"][4])
        obs = [env.step(1)[0] for env in (full, bare, flat)]
    assert bare.observation_layout.size == len(SCALAR_NAMES)
    with pytest.raises(ValueError, match="image_obs=True needs the grid: grid_obs=False"):
        ConjugationEnv("mixing", **SHORT, grid_obs=False, image_obs=True)


def test_layout_is_found_through_wrappers_and_matches_the_space():
    env = make_short("conjugation_env/Flow-v0", flat_obs=True)
    layout = ObservationLayout.of(env)
    assert layout is env.unwrapped.observation_layout and layout.flat
    assert env.observation_space.shape == (layout.size,)
    env.close()


def test_strains_layout_names_the_agent_scalars():
    pytest.importorskip("pettingzoo")
    from conjugation_env import strains_v0

    par = strains_v0.parallel_env(scene="plain", **SHORT, grid_shape=6, flat_obs=True)
    obs, infos = par.reset(seed=0)
    layout = ObservationLayout.of(par)
    parts = layout.split(obs["strain_1"])
    assert parts["grid"].shape == (4, 6, 6) and parts["strain_index"] == 1.0
    assert parts["donor_strain"] == float(infos["strain_1"]["donor_strain"])


def test_split_refuses_a_flat_observation_of_the_wrong_size():
    layout = ObservationLayout((4, 4), flat=True)
    with pytest.raises(ValueError, match=r"shape \(3,\).*\(56,\)"):
        layout.split(np.zeros(3))
    with pytest.raises(ValueError, match="scalars="):
        ObservationLayout((4, 4), scalars=("grid",))


def test_occupancy_grid_spreads_a_rod_over_the_bins_it_covers():
    # a horizontal rod of radius 5 and length 40 across the middle of a 100 x 100 domain
    grid = occupancy_grid(np.array([[50.0, 50.0]]), np.zeros(1), np.array([40.0]),
                          np.array([1]), cell_width=5.0, domain=(100.0, 100.0), shape=(2, 2))
    assert grid.shape == (3, 2, 2) and grid.dtype == np.float32
    assert not grid[0].any() and not grid[2].any()
    area = 2 * 5.0 * (40.0 - 10.0) + np.pi * 25.0
    assert grid[1].sum() * 50.0 * 50.0 == pytest.approx(area, rel=1e-6)
    with pytest.raises(ValueError, match=r"channel values 3\.\.3: expected integers in \[0, 2\]"):
        occupancy_grid(np.zeros((1, 2)), np.zeros(1), np.array([40.0]), np.array([3]),
                       cell_width=5.0, domain=(100.0, 100.0), shape=(2, 2))


def test_role_grid_is_the_occupancy_of_the_colony_by_role():
    env = ConjugationEnv("mixing", **SHORT, grid_shape=4)
    env.reset(seed=0)
    sim = env.sim
    lengths = sim.params.length + sim.cells.elongation.astype(np.float64)
    direct = occupancy_grid(sim.world.positions(), sim.world.angles(), lengths, sim.cells.role,
                            cell_width=sim.params.width,
                            domain=(sim.scene.width, sim.scene.height), shape=(4, 4),
                            rounding=sim.params.end_rounding)
    np.testing.assert_array_equal(role_grid(sim, (4, 4)), direct)
