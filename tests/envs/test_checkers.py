"""Gymnasium's and Stable-Baselines3's env checkers on every registered env."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from .conftest import ENV_IDS, make_short

#: SB3's checker treats any 3-D Box as an image and asks for uint8 in [0, 255]; the
#: grid is float32 in [0, 1] by design (normalised), which SB3 consumes through
#: MultiInputPolicy (flattened, or a CNN with normalize_images=False).  These two
#: advisories are expected for the Dict observation and nothing else is.
SB3_FLOAT_GRID_ADVICE = ("observation grid is an image but its `dtype`",
                         "observation space grid is an image but the upper and lower bounds")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_check_env_passes_without_warnings(env_id):
    from gymnasium.utils.env_checker import check_env

    env = make_short(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # also makes the rgb_array and human variants
    env.close()
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("flat_obs", [True, False], ids=["flat", "dict"])
def test_sb3_check_env_passes(env_id, flat_obs):
    pytest.importorskip("stable_baselines3", reason="SB3's checker needs stable-baselines3")
    from stable_baselines3.common.env_checker import check_env

    env = make_short(env_id, flat_obs=flat_obs)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, warn=True)
    env.close()
    messages = [str(w.message) for w in caught]
    if flat_obs:
        assert messages == []
    else:
        unexpected = [m for m in messages if not any(a in m for a in SB3_FLOAT_GRID_ADVICE)]
        assert unexpected == []


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env_passes_with_warnings_as_errors_for_image_obs(env_id):
    """``image_obs=True``: the grid is a uint8 channel-first image, so SB3's checker
    (and the Gymnasium checker it runs) has nothing to warn about, and
    MultiInputPolicy puts its CNN on the grid."""
    pytest.importorskip("stable_baselines3", reason="SB3's checker needs stable-baselines3")
    from stable_baselines3.common.env_checker import check_env
    from stable_baselines3.common.preprocessing import is_image_space

    env = make_short(env_id, image_obs=True)
    grid = env.observation_space["grid"]
    assert (grid.dtype, grid.shape, int(grid.low.min()), int(grid.high.max())) == (
        np.uint8, (3, 36, 36), 0, 255)
    assert is_image_space(grid)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)
    env.close()


def test_image_obs_is_the_float_grid_scaled_to_255_and_refused_with_flat_obs():
    env_id = ENV_IDS[0]
    plain, image = make_short(env_id), make_short(env_id, image_obs=True)
    a, _ = plain.reset(seed=3)
    b, _ = image.reset(seed=3)
    assert a["grid"].dtype == np.float32  # the default is unchanged
    assert b["grid"].dtype == np.uint8 and b["grid"].max() > 0
    assert np.array_equal(b["grid"], np.rint(a["grid"] * np.float32(255)).astype(np.uint8))
    assert np.array_equal(a["scalars"], b["scalars"])
    plain.close()
    image.close()
    with pytest.raises(ValueError, match="image_obs=True needs the Dict observation"):
        make_short(env_id, image_obs=True, flat_obs=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("flat_obs", [True, False], ids=["flat", "dict"])
def test_sb3_check_env_passes_with_warnings_as_errors_without_the_grid(env_id, flat_obs):
    """``grid_obs=False``: the scalars alone, ``Dict(scalars=Box(8,))`` or ``Box(8,)``."""
    pytest.importorskip("stable_baselines3", reason="SB3's checker needs stable-baselines3")
    from stable_baselines3.common.env_checker import check_env

    env = make_short(env_id, grid_obs=False, flat_obs=flat_obs)
    space = env.observation_space
    assert (space.shape if flat_obs else space["scalars"].shape) == (8,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)
    env.close()
