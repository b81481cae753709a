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
    env = strains_v0.black_death(env)                 # or ss.black_death_v3 once fixed
    vec = ss.pettingzoo_env_to_vec_env_v1(env)        # one env slot per agent
    vec = ss.concat_vec_envs_v1(vec, 4, num_cpus=0, base_class="stable_baselines3")
    model = PPO("MlpPolicy", vec).learn(100_000)      # one policy for every strain

Do not pass ``seed=`` to PPO: it calls the vector env's ``seed()``, which
SuperSuit's lacks; seed with ``stable_baselines3.common.utils.set_random_seed``
and one ``env.reset(seed=...)`` before wrapping (later resets continue that
generator).
"""

from __future__ import annotations

from typing import Any

from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from .envs.strains import AGENT_SCALAR_NAMES, GRID_CHANNELS, REWARD_MODES, StrainsParallelEnv

__all__ = ["StrainsParallelEnv", "REWARD_MODES", "AGENT_SCALAR_NAMES", "GRID_CHANNELS",
           "parallel_env", "raw_env", "env", "black_death"]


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
        terminated *and* truncated; a time-limit end (truncated only) or agents
        that all died in different steps never reach the vector env.  Here the
        episode ends when the wrapped env has no agent left.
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
