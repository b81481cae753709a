"""Gymnasium's and Stable-Baselines3's env checkers on every registered env."""

from __future__ import annotations

import warnings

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
