"""``make_agent(name, env, **kw)``: a policy by name."""

from __future__ import annotations

from typing import Any

from .baselines import (
    ConstantPolicy,
    HeuristicPolicy,
    RandomPolicy,
    SchedulePolicy,
    UntouchedPolicy,
)
from .sb3 import ALGOS, SB3Policy

__all__ = ["make_agent", "BASELINES"]

BASELINES = {"untouched": UntouchedPolicy, "constant": ConstantPolicy,
             "schedule": SchedulePolicy, "random": RandomPolicy, "heuristic": HeuristicPolicy}
#: ``NAME:NUMBER`` specs: the baseline and the constructor kwarg the number sets.
NUMBER_ARGS = {"constant": "flow", "schedule": "mix_minutes"}


def make_agent(name: str, env: Any, **kw: Any):
    """A policy for ``env``: a baseline name, ``"constant:U"`` (hold flow U,
    lattice units/min), ``"schedule:M"`` (mix once at M minutes),
    ``"ppo:PATH"`` / ``"dqn:PATH"`` / ``"sac:PATH"`` for a saved SB3 model, or
    ``"rllib:PATH"`` for an RLlib checkpoint (:class:`agents.rllib.RLlibPolicy`;
    both pickle: trusted files only).  ``kw`` go to the policy's constructor
    (e.g. ``seed=`` for random, ``mix_threshold=``)."""
    if name in BASELINES:
        return BASELINES[name](env, **kw)
    algo, sep, path = name.partition(":")
    if sep and algo in NUMBER_ARGS:
        try:
            value = float(path)
        except ValueError:
            raise ValueError(f"agent {name!r}: expected {algo}:NUMBER ({NUMBER_ARGS[algo]})"
                             ) from None
        return BASELINES[algo](env, **{NUMBER_ARGS[algo]: value}, **kw)
    if sep and algo.lower() == "rllib" and path:
        from .rllib import RLlibPolicy  # imports ray only for this policy

        return RLlibPolicy(path, env=env, **kw)
    if sep and algo.lower() in ALGOS and path:
        return SB3Policy(path, algo=algo, env=env, **kw)
    raise ValueError(f"unknown agent {name!r}: expected one of {', '.join(BASELINES)}, "
                     f"{', '.join(f'{k}:NUMBER' for k in NUMBER_ARGS)}, "
                     f"ALGO:PATH with ALGO in {', '.join(ALGOS)}, or rllib:PATH")
