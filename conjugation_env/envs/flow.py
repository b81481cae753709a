"""``conjugation_env/Flow-v0``: drive the main-channel flow past two side traps.

## Description
The ``traps`` scene (paper Fig. 4D/E/F): a 60-high main channel along x with
two 120 x 120 square traps open on its upper side; each trap holds a donor
strain and two recipient strains near its floor.  Fluid enters at the left and
leaves at the right (steady Stokes flow); the main flow drives a
recirculation in each trap that mixes the strains, but a strong flow also
washes cells out of the channel ends.  The colony grows at the scene's flow
(``flow_strength`` = 40 lattice units/min) to ``start_minutes`` (default 100),
then every ``decision_minutes`` (default 20) the agent sets the flow for the
next interval, until 600 min: 25 decisions.

## Action space
``Box(-1, 1, (1,), float32)``: a -> flow u = (a + 1) / 2 * ``max_flow``
(lattice units per minute, mean inlet speed), so -1 stops the flow and +1 runs
it at ``max_flow`` (default 150, the paper's strong condition).  Held for the
whole interval.

## Observation space
``Dict(grid=Box(0, 1, (3, 36, 36)), scalars=Box(0, 1, (8,)))`` float32, or one
flat ``Box(0, 1, (3896,))`` with ``flat_obs=True``; layout in
:mod:`conjugation_env.envs.observation` (scalar 6 is the current flow /
max_flow, scalar 7 the fraction of all cells ever created that were washed
out; scalar 5, mixes left, is always 0).

## Rewards
The change in Y since the previous decision minus the flow-energy cost
``flow_cost * (u / max_flow)**2 * (interval / episode length)`` (default
``flow_cost`` 0).  Wash-out losses are in ``info["washed_out"]`` (since time 0,
by role at wash-out, and total) and ``info["washed_out_step"]``.

## Episode end
Terminated after 25 decisions, at 600 min (the task's end, see
:class:`~conjugation_env.envs.conjugation.ConjugationEnv`; ``TimeLimit`` marks
the same step truncated too), or earlier if every cell has been washed out.

## Arguments
All of :class:`~conjugation_env.envs.conjugation.ConjugationEnv` except
``action_mode`` (always ``"flow"``) and the mix settings; ``scene`` may be a
traps variant (``"traps:weak"`` pre-grows at flow 10).  Example::

    import gymnasium as gym, conjugation_env
    env = gym.make("conjugation_env/Flow-v0", max_flow=200.0, flow_cost=0.05)
"""

from __future__ import annotations

from collections.abc import Mapping
from os import PathLike
from typing import Any

from ..sim.scene import Scene
from .conjugation import ConjugationEnv
from .episodes import FLOW

__all__ = ["FlowEnv", "SCENE", "DECISION_MINUTES", "START_MINUTES", "END_MINUTES", "MAX_FLOW",
           "MAX_EPISODE_STEPS"]

SCENE = "traps"
#: Simulated minutes between decisions, the pre-growth before the first decision
#: and the end of the episode (the traps scene's duration).
DECISION_MINUTES, START_MINUTES, END_MINUTES = (
    FLOW.decision_minutes, FLOW.start_minutes, FLOW.end_minutes)
#: Flow at action +1 (lattice units per minute; traps:strong).
MAX_FLOW = 150.0
#: Decisions per episode with the defaults (the registered TimeLimit).
MAX_EPISODE_STEPS = FLOW.decisions


class FlowEnv(ConjugationEnv):
    """The traps scene; the agent sets the main-channel flow.

    Keyword arguments as :class:`ConjugationEnv` (``action_mode`` is ``"flow"``).
    """

    def __init__(self, scene: str | PathLike | Scene = SCENE, *,
                 decision_minutes: float = DECISION_MINUTES,
                 start_minutes: float = START_MINUTES, end_minutes: float = END_MINUTES,
                 max_flow: float = MAX_FLOW, flow_cost: float = 0.0,
                 parameters: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        for bad in ("action_mode", "mix_budget", "mix_cost"):
            if bad in kwargs:
                raise ValueError(f"{bad}={kwargs[bad]!r}: Flow-v0 controls the flow only; use "
                                 "Conjugation-v0 with action_mode='flow+mix' to mix as well")
        super().__init__(scene, "flow", decision_minutes=decision_minutes,
                         start_minutes=start_minutes, end_minutes=end_minutes,
                         max_flow=max_flow, flow_cost=flow_cost, parameters=parameters,
                         mix_budget=0, **kwargs)
