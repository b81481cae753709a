"""Gymnasium environments over the simulator (this subpackage imports gymnasium).

========================================  =============================================
id                                        what the agent does
========================================  =============================================
``conjugation_env/Mixing-v0``             mix the mixing chamber now or not (Fig. 5)
``conjugation_env/Flow-v0``               set the main-channel flow past the traps
``conjugation_env/Conjugation-v0``        any scene; ``action_mode`` mix / flow / flow+mix
========================================  =============================================

``import conjugation_env`` registers them; see each module's docstring for the
spaces, rewards and info, and :mod:`.observation` for the observation layout.

The PettingZoo env ``strains_v0`` (one agent per strain: conjugation effort and
growth, see :mod:`.strains`) is ``conjugation_env.strains_v0``; its class
:class:`StrainsParallelEnv` is exported here too, imported on first access (it
needs pettingzoo, the gymnasium envs do not).
"""

from __future__ import annotations

from typing import Any

import gymnasium

from .conjugation import ACTION_MODES, ConjugationEnv, decision_count
from .flow import FlowEnv
from .mixing import MixingEnv
from .registration import ENV_IDS, register_envs

__all__ = ["ACTION_MODES", "ConjugationEnv", "MixingEnv", "FlowEnv", "ENV_IDS", "register_envs",
           "decision_count", "make", "StrainsParallelEnv"]


def __getattr__(name: str) -> Any:
    """``StrainsParallelEnv``, imported on first access (it needs pettingzoo)."""
    if name == "StrainsParallelEnv":
        from .strains import StrainsParallelEnv

        return StrainsParallelEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make(env_id: str = "conjugation_env/Conjugation-v0", *,
         max_episode_steps: int | None = None, **kwargs: Any) -> gymnasium.Env:
    """``gymnasium.make(env_id, **kwargs)`` with ``max_episode_steps`` set to the
    decision count of *these* kwargs (``gymnasium.make`` uses the default one).

    An explicit ``max_episode_steps`` wins.  ``kwargs`` are the env's, plus
    ``gymnasium.make``'s own ``disable_env_checker``.
    """
    register_envs()
    if max_episode_steps is None:
        spec = gymnasium.spec(env_id)
        env_kwargs = {k: v for k, v in kwargs.items() if k not in _MAKE_ONLY}
        creator = gymnasium.envs.registration.load_env_creator(spec.entry_point)
        probe = creator(**{**spec.kwargs, **env_kwargs, "render_mode": None})
        max_episode_steps = probe.n_decisions
        probe.close()
    return gymnasium.make(env_id, max_episode_steps=max_episode_steps, **kwargs)


#: Keyword arguments of gymnasium.make itself (not passed to the env's constructor).
_MAKE_ONLY = {"disable_env_checker"}
