"""Policies for the conjugation_env Gymnasium envs, behind one interface.

Every policy has ``act(observation, info) -> action`` (an action of the env's
action space) and ``reset(seed=None)`` (call it at every episode start).
``make_agent(name, env, **kw)`` builds one by name:

========================= ================================================
name                      policy
========================= ================================================
``untouched``             never mix; constant nominal flow (the scene's
                          flow_strength)
``constant:U``            never mix; hold flow U (lattice units/min)
``schedule``              the paper's protocol: mix once at 420 min; a fixed
                          flow schedule
``schedule:M``            the same, mixing at M min
``flow-schedule:U0,T,U1`` never mix; flow U0, then U1 from T min on (more
                          pieces: ``U0,T1,U1,T2,U2``)
``tuned-schedule``        the best ``schedule:M`` (or never) on training
                          seeds; ``tuned-constant``, ``tuned-flow-schedule``
                          the same for flows (:mod:`agents.tuning`, cached by
                          :mod:`training.tune`)
``random``                uniform random actions (seeded: ``seed=``)
``heuristic``             mix when recipient isolation crosses a threshold;
                          flow rises with trap segregation
``ppo:PATH``              a trained Stable-Baselines3 model (also
                          ``dqn:PATH``, ``sac:PATH``)
``ppo-median:PATH``       the same PPO model, mixing at the median of its
                          sampled policy's time to mix (``ppo-sample:PATH``:
                          a seeded draw; :class:`agents.sb3.SB3Policy`)
``rllib:PATH``            a trained RLlib checkpoint
                          (:mod:`training.rllib_train`; needs ray[rllib]:
                          :class:`agents.rllib.RLlibPolicy`, imported on use)
========================= ================================================

SB3 model files and RLlib checkpoints are loaded with pickle inside those
libraries: load only trusted files.
"""

from __future__ import annotations

from .baselines import (
    ConstantPolicy,
    FlowSchedulePolicy,
    HeuristicPolicy,
    Policy,
    RandomPolicy,
    SchedulePolicy,
    UntouchedPolicy,
    isolation_index,
)
from .registry import BASELINES, make_agent
from .sb3 import SB3Policy

__all__ = ["Policy", "UntouchedPolicy", "ConstantPolicy", "SchedulePolicy", "FlowSchedulePolicy",
           "RandomPolicy", "HeuristicPolicy", "SB3Policy", "isolation_index", "make_agent",
           "BASELINES"]
