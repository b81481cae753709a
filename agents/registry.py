"""``make_agent(name, env, **kw)``: a policy by name."""

from __future__ import annotations

from typing import Any

from .baselines import HeuristicPolicy, RandomPolicy, SchedulePolicy, UntouchedPolicy
from .sb3 import ALGOS, SB3Policy

__all__ = ["make_agent", "BASELINES"]

BASELINES = {"untouched": UntouchedPolicy, "schedule": SchedulePolicy,
             "random": RandomPolicy, "heuristic": HeuristicPolicy}


def make_agent(name: str, env: Any, **kw: Any):
    """A policy for ``env``: a baseline name, ``"ppo:PATH"`` / ``"dqn:PATH"`` /
    ``"sac:PATH"`` for a saved SB3 model, or ``"rllib:PATH"`` for an RLlib
    checkpoint (:class:`agents.rllib.RLlibPolicy`; both pickle: trusted files
    only).  ``kw`` go to the policy's constructor (e.g. ``seed=`` for random,
    ``mix_threshold=``)."""
    if name in BASELINES:
        return BASELINES[name](env, **kw)
    algo, sep, path = name.partition(":")
    if sep and algo.lower() == "rllib" and path:
        from .rllib import RLlibPolicy  # imports ray only for this policy

        return RLlibPolicy(path, env=env, **kw)
    if sep and algo.lower() in ALGOS and path:
        return SB3Policy(path, algo=algo, env=env, **kw)
    raise ValueError(f"unknown agent {name!r}: expected one of {', '.join(BASELINES)}, "
                     f"ALGO:PATH with ALGO in {', '.join(ALGOS)}, or rllib:PATH")
