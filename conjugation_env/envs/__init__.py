"""Gymnasium environments over the simulator, and the PettingZoo env ``strains_v0``.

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
growth, see :mod:`.strains`) is ``conjugation_env.strains_v0``.

Both kinds wrap one gym-free episode engine (:mod:`.engine`: time grid,
pre-growth, reset cache, seeding) and share the observation layout
(:mod:`.observation`), the action checks (:mod:`.spaces`) and rendering
(:mod:`.rendering`).  The names below are imported on first access, so that
``conjugation_env.envs.engine`` and ``.observation`` import without gymnasium;
the env classes need gymnasium (``StrainsParallelEnv`` pettingzoo too).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import gymnasium

__all__ = ["ACTION_MODES", "ConjugationEnv", "MixingEnv", "FlowEnv", "ENV_IDS", "register_envs",
           "decision_count", "make", "StrainsParallelEnv", "EpisodeEngine",
           "ObservationLayout"]

#: Name -> the submodule that defines it (imported on first access).
_HOMES = {"ACTION_MODES": "conjugation", "ConjugationEnv": "conjugation", "MixingEnv": "mixing",
          "FlowEnv": "flow", "ENV_IDS": "registration", "register_envs": "registration",
          "decision_count": "engine", "EpisodeEngine": "engine",
          "ObservationLayout": "observation", "StrainsParallelEnv": "strains"}


def __getattr__(name: str) -> Any:
    """The names of :data:`__all__`, each imported from its submodule on first access."""
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{home}", __name__), name)


def make(env_id: str = "conjugation_env/Conjugation-v0", *,
         max_episode_steps: int | None = None, **kwargs: Any) -> gymnasium.Env:
    """``gymnasium.make(env_id, **kwargs)`` with ``max_episode_steps`` set to the
    decision count of *these* kwargs (``gymnasium.make`` uses the default one).

    An explicit ``max_episode_steps`` wins.  ``kwargs`` are the env's, plus
    ``gymnasium.make``'s own ``disable_env_checker``.
    """
    import gymnasium

    from .registration import register_envs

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
