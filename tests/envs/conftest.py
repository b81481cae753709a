"""Shared settings of the env tests: short episodes, so that every test stays fast."""

from __future__ import annotations

import pytest

pytest.importorskip("gymnasium", reason="the env tests need gymnasium (pip install -e '.[dev]')")

import matplotlib  # noqa: E402

matplotlib.use("Agg")

#: Registered ids.
ENV_IDS = ("conjugation_env/Mixing-v0", "conjugation_env/Flow-v0",
           "conjugation_env/Conjugation-v0")
#: Three decisions of 5 simulated minutes after 10 minutes of growth.
SHORT = {"start_minutes": 10.0, "end_minutes": 25.0, "decision_minutes": 5.0}
SHORT_STEPS = 3
#: Per-id kwargs for the short versions (Conjugation-v0 on traps with flow+mix).
KWARGS = {
    "conjugation_env/Mixing-v0": dict(SHORT),
    "conjugation_env/Flow-v0": dict(SHORT),
    "conjugation_env/Conjugation-v0": dict(SHORT, scene="traps", action_mode="flow+mix"),
}


def make_short(env_id: str, **kwargs):
    """``gymnasium.make`` of the short version of ``env_id``."""
    import gymnasium as gym

    import conjugation_env  # noqa: F401  (registers the ids)

    return gym.make(env_id, max_episode_steps=SHORT_STEPS, **{**KWARGS[env_id], **kwargs})
