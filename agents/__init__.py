"""Policies for the conjugation_env Gymnasium envs, behind one interface.

Every policy has ``act(observation, info) -> action`` (an action of the env's
action space) and ``reset(seed=None)`` (call it at every episode start).
``make_agent(name, env, **kw)`` builds one by name:

============== ===========================================================
name           policy
============== ===========================================================
``untouched``  never mix; constant nominal flow (the scene's flow_strength)
``constant:U`` never mix; hold flow U (lattice units/min) throughout
``schedule``   the paper's protocol: mix once at 420 min; a fixed flow schedule
``schedule:M`` the same, mixing at M min
``random``     uniform random actions (seeded: ``seed=``)
``heuristic``  mix when recipient isolation crosses a threshold; flow rises
               with trap segregation
``ppo:PATH``   a trained Stable-Baselines3 model (also ``dqn:PATH``, ``sac:PATH``)
``rllib:PATH`` a trained RLlib checkpoint (:mod:`training.rllib_train`; needs
               ray[rllib]: :class:`agents.rllib.RLlibPolicy`, imported on use)
============== ===========================================================

SB3 model files and RLlib checkpoints are loaded with pickle inside those
libraries: load only trusted files.
"""

from __future__ import annotations

from .baselines import (
    ConstantPolicy,
    HeuristicPolicy,
    Policy,
    RandomPolicy,
    SchedulePolicy,
    UntouchedPolicy,
    isolation_index,
)
from .registry import BASELINES, make_agent
from .sb3 import SB3Policy

__all__ = ["Policy", "UntouchedPolicy", "ConstantPolicy", "SchedulePolicy", "RandomPolicy",
           "HeuristicPolicy", "SB3Policy", "isolation_index", "make_agent", "BASELINES"]
