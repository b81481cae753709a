"""``make_agent(name, env, **kw)``: a policy by name."""

from __future__ import annotations

from typing import Any

from .baselines import (
    ConstantPolicy,
    FlowSchedulePolicy,
    HeuristicPolicy,
    RandomPolicy,
    SchedulePolicy,
    UntouchedPolicy,
)
from .sb3 import ALGOS, DECODINGS, SB3Policy
from .tuning import STRAIN_FAMILIES, TUNED_AGENTS, tuned_agent

__all__ = ["make_agent", "BASELINES"]

BASELINES = {"untouched": UntouchedPolicy, "constant": ConstantPolicy,
             "schedule": SchedulePolicy, "random": RandomPolicy, "heuristic": HeuristicPolicy}
#: ``NAME:NUMBER`` specs: the baseline and the constructor kwarg the number sets.
NUMBER_ARGS = {"constant": "flow", "schedule": "mix_minutes"}


def _flow_schedule(name: str, env: Any, spec: str, **kw: Any) -> FlowSchedulePolicy:
    """``flow-schedule:U0,T1,U1,...``: flow U0 from the start, U1 from T1 minutes on, ..."""
    try:
        values = [float(v) for v in spec.split(",")]
    except ValueError:
        values = []
    if len(values) % 2 != 1:
        raise ValueError(f"agent {name!r}: expected flow-schedule:U0,T1,U1,... (flows in "
                         "lattice units/min, switch times in simulated minutes)")
    return FlowSchedulePolicy(env, flows=values[0::2], switch_minutes=values[1::2], **kw)


def make_agent(name: str, env: Any, **kw: Any):
    """A policy for ``env``: a baseline name, ``"constant:U"`` (hold flow U,
    lattice units/min), ``"schedule:M"`` (mix once at M minutes),
    ``"flow-schedule:U0,T1,U1,..."`` (piecewise-constant flow), a tuned baseline
    (``"tuned-schedule"``, ``"tuned-constant"``, ``"tuned-flow-schedule"``: the
    protocol cached by :mod:`training.tune`, :func:`agents.tuning.tuned_agent`),
    ``"ppo:PATH"`` / ``"dqn:PATH"`` / ``"sac:PATH"`` for a saved SB3 model
    (``"ppo-median:PATH"``, ``"ppo-sample:PATH"``: another decoding of its policy,
    :data:`agents.sb3.DECODINGS`), or
    ``"rllib:PATH"`` for an RLlib checkpoint (:class:`agents.rllib.RLlibPolicy`;
    both pickle: trusted files only).  ``kw`` go to the policy's constructor
    (e.g. ``seed=`` for random, ``mix_threshold=``)."""
    if name in BASELINES:
        return BASELINES[name](env, **kw)
    if name in TUNED_AGENTS and TUNED_AGENTS[name] not in STRAIN_FAMILIES:
        return tuned_agent(name, env, **kw)
    algo, sep, path = name.partition(":")
    if sep and algo == "flow-schedule":
        return _flow_schedule(name, env, path, **kw)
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
    base, dash, decoding = algo.lower().partition("-")
    if sep and base in ALGOS and path and (not dash or decoding in DECODINGS):
        return SB3Policy(path, algo=base, env=env, decoding=decoding or "argmax", **kw)
    raise ValueError(f"unknown agent {name!r}: expected one of {', '.join(BASELINES)}, "
                     f"{', '.join(f'{k}:NUMBER' for k in NUMBER_ARGS)}, flow-schedule:U0,T1,U1, "
                     "tuned-schedule, tuned-constant, tuned-flow-schedule, "
                     f"ALGO:PATH with ALGO in {', '.join(ALGOS)} (ALGO-DECODING:PATH with DECODING "
                     f"in {', '.join(DECODINGS)}), or rllib:PATH")
