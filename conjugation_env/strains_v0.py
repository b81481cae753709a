"""``strains_v0``: the PettingZoo environment with one agent per strain.

``from conjugation_env import strains_v0``, then ``strains_v0.parallel_env(...)``
(the native :class:`~pettingzoo.ParallelEnv`), ``strains_v0.env(...)`` (its AEC
version, order-enforced) or ``strains_v0.raw_env(...)``; ``strains_v0.black_death``
wraps the parallel env for SuperSuit's vector envs (parameter sharing).  The
spaces, rewards, plasmid burden, dead-strain handling and the SuperSuit + SB3
recipe are in :mod:`conjugation_env.envs.strains`.
"""

from __future__ import annotations

from .envs.strains import (
    AGENT_SCALAR_NAMES,
    GRID_CHANNELS,
    REWARD_MODES,
    StrainsParallelEnv,
    black_death,
    env,
    parallel_env,
    raw_env,
)

__all__ = ["StrainsParallelEnv", "REWARD_MODES", "AGENT_SCALAR_NAMES", "GRID_CHANNELS",
           "parallel_env", "raw_env", "env", "black_death"]
