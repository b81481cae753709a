"""Registration of the Gymnasium environments (imports gymnasium).

Called by ``import conjugation_env`` when gymnasium is (or gets) imported; see
:mod:`conjugation_env`.  ``max_episode_steps`` is each env's decision count
with its default kwargs, so that ``truncated`` comes from ``TimeLimit``.
"""

from __future__ import annotations

import gymnasium

from . import flow, mixing
from .conjugation import DECISION_MINUTES, START_MINUTES
from .engine import decision_count

__all__ = ["ENV_IDS", "register_envs"]

#: Default Conjugation-v0 episode: the mixing scene's 560 min from 120 min.
_CONJUGATION_STEPS = decision_count(START_MINUTES, 560.0, DECISION_MINUTES)

#: id -> (entry point, max_episode_steps)
ENV_IDS: dict[str, tuple[str, int]] = {
    "conjugation_env/Mixing-v0": ("conjugation_env.envs.mixing:MixingEnv",
                                  mixing.MAX_EPISODE_STEPS),
    "conjugation_env/Flow-v0": ("conjugation_env.envs.flow:FlowEnv", flow.MAX_EPISODE_STEPS),
    "conjugation_env/Conjugation-v0": ("conjugation_env.envs.conjugation:ConjugationEnv",
                                       _CONJUGATION_STEPS),
}


def register_envs() -> None:
    """Register every env id (idempotent: ids already registered are left alone)."""
    for env_id, (entry_point, steps) in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=steps)
