"""Registration of the Gymnasium environments (imports gymnasium).

Called by ``import conjugation_env`` when gymnasium is (or gets) imported; see
:mod:`conjugation_env`.  It imports no env module (their defaults are in
:mod:`.episodes`): gymnasium's import may come from inside one.
``max_episode_steps`` is each env's decision count with its default kwargs; the
env itself terminates at its last decision (``TimeLimit`` then also marks it
truncated).
"""

from __future__ import annotations

import gymnasium

from .episodes import CONJUGATION, FLOW, MIXING

__all__ = ["ENV_IDS", "register_envs"]

#: id -> (entry point, max_episode_steps)
ENV_IDS: dict[str, tuple[str, int]] = {
    "conjugation_env/Mixing-v0": ("conjugation_env.envs.mixing:MixingEnv",
                                  MIXING.decisions),
    "conjugation_env/Flow-v0": ("conjugation_env.envs.flow:FlowEnv", FLOW.decisions),
    "conjugation_env/Conjugation-v0": ("conjugation_env.envs.conjugation:ConjugationEnv",
                                       CONJUGATION.decisions),
}


def register_envs() -> None:
    """Register every env id (idempotent: ids already registered are left alone)."""
    for env_id, (entry_point, steps) in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=steps)
