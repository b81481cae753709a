"""``strains_v0``: the PettingZoo environment with one agent per strain.

``from conjugation_env import strains_v0``, then ``strains_v0.parallel_env(...)``
(the native :class:`~pettingzoo.ParallelEnv`), ``strains_v0.env(...)`` (its AEC
version, order-enforced) or ``strains_v0.raw_env(...)``; ``strains_v0.black_death``
wraps the parallel env for SuperSuit's vector envs (parameter sharing).  This is
the thin API module; the env itself, with its spaces, rewards, plasmid burden and
dead-strain handling, is :class:`conjugation_env.envs.strains.StrainsParallelEnv`.

## Parameter sharing (SuperSuit + Stable-Baselines3)
::

    import supersuit as ss
    from stable_baselines3 import PPO
    from conjugation_env import strains_v0

    env = strains_v0.parallel_env(flat_obs=True, reward_mode="competitive")
    vec = strains_v0.sb3_vec_env(env, 4)              # black_death, one slot per agent, 4 copies
    model = PPO("MlpPolicy", vec, n_steps=64).learn(100_000)  # one policy for every strain

(24 slots: PPO's default ``n_steps`` 2048 would make one update 49 152 agent
steps, about 17 minutes on a 2-core machine; ``n_steps=64`` updates every 1 536.)

:func:`sb3_vec_env` is SuperSuit's ``concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(
black_death(env)), n, base_class="stable_baselines3")`` with one repair: SuperSuit's
concatenated vector env has no ``get_attr`` (gymnasium 1 dropped it from
``VectorEnv``), so every SB3 wrapper put around it (``VecMonitor``,
``VecNormalize``) warned "The `render_mode` attribute is not defined" and set the
render mode to None.

Do not pass ``seed=`` to PPO: it calls the vector env's ``seed()``, which
SuperSuit's lacks; seed with ``stable_baselines3.common.utils.set_random_seed``
and one ``env.reset(seed=...)`` before wrapping (later resets continue that
generator).
"""

from __future__ import annotations

import functools
from typing import Any

from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from .envs.strains import AGENT_SCALAR_NAMES, GRID_CHANNELS, REWARD_MODES, StrainsParallelEnv

__all__ = ["StrainsParallelEnv", "REWARD_MODES", "AGENT_SCALAR_NAMES", "GRID_CHANNELS",
           "parallel_env", "raw_env", "env", "black_death", "sb3_vec_env"]


# ==========================================================================
# Constructors (PettingZoo's module convention)
# ==========================================================================
def parallel_env(**kwargs: Any) -> StrainsParallelEnv:
    """The parallel env (keyword arguments of :class:`StrainsParallelEnv`)."""
    return StrainsParallelEnv(**kwargs)


def raw_env(**kwargs: Any) -> parallel_to_aec_wrapper:
    """The AEC version of :func:`parallel_env`, unwrapped (agents act in turn)."""
    return parallel_to_aec_wrapper(parallel_env(**kwargs))


def env(**kwargs: Any) -> OrderEnforcingWrapper:
    """The AEC version of :func:`parallel_env`, with PettingZoo's order enforcing."""
    return OrderEnforcingWrapper(raw_env(**kwargs))


try:  # SuperSuit is optional: only the black_death helper needs it
    from supersuit.multiagent_wrappers import black_death as _supersuit_black_death
except ImportError:  # pragma: no cover - exercised only without supersuit
    _supersuit_black_death = None


if _supersuit_black_death is not None:
    class _BlackDeath(_supersuit_black_death.black_death_par):
        """SuperSuit's black_death parallel wrapper, with the episode end it misses.

        SuperSuit <= 3.11 ends the wrapped episode only when every agent is
        terminated *and* truncated; this env's end (every agent terminated, none
        truncated) or agents that all died in different steps never reach the
        vector env.  Here the episode ends when the wrapped env has no agent left.
        The vector env then reports the end as done with no ``TimeLimit.truncated``
        in the infos, so SB3 bootstraps nothing beyond it.
        """

        def step(self, actions):
            obs, rewards, terminations, truncations, infos = super().step(actions)
            if self.agents and not self.env.agents:
                done = dict.fromkeys(self.agents, True)
                self.agents.clear()
                return obs, rewards, done, dict(done), infos
            return obs, rewards, terminations, truncations, infos


def black_death(par_env: ParallelEnv) -> ParallelEnv:
    """``supersuit.black_death_v3(par_env)`` with the episode end fixed (see
    :class:`_BlackDeath`): dead agents get zero observations and rewards until
    every agent is done.  Needs SuperSuit and Box observations (``flat_obs=True``).
    """
    if _supersuit_black_death is None:
        raise ImportError("black_death needs SuperSuit: pip install supersuit")
    return _BlackDeath(par_env)


def sb3_vec_env(par_env: ParallelEnv, n_envs: int = 1):
    """The Stable-Baselines3 vector env of parameter sharing over ``par_env``'s agents:
    :func:`black_death`, one slot per agent (SuperSuit's
    ``pettingzoo_env_to_vec_env_v1``), ``n_envs`` copies concatenated in this process.

    Its ``get_attr(name)`` reads the attribute of SuperSuit's concatenated env, one
    value per slot (SuperSuit 3.11 forwards to a ``get_attr`` that env does not
    have, so SB3's wrappers saw no ``render_mode``).  Needs SuperSuit and SB3.
    """
    import supersuit as ss

    vec = ss.pettingzoo_env_to_vec_env_v1(black_death(par_env))
    return _sb3_wrapper()(ss.concat_vec_envs_v1(vec, n_envs, num_cpus=0,
                                                base_class="gymnasium"))


@functools.cache
def _sb3_wrapper() -> type:
    """SuperSuit's SB3 wrapper with a working ``get_attr`` (imported on first use)."""
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    class SB3VecEnv(SB3VecEnvWrapper):
        """SuperSuit's SB3 vector env, ``get_attr`` read from the concatenated env."""

        def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
            return [getattr(self.venv, attr_name)] * len(self._get_indices(indices))

    return SB3VecEnv
