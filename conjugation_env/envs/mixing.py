"""``conjugation_env/Mixing-v0``: when to mix the colony (the paper's Fig. 5 as control).

## Description
The ``mixing`` scene: a closed 50 x 50 um chamber (500 x 500 lattice units),
10 donors and 20 recipients (D/R = 50 %), cells 1x3 um, and transconjugants
that never donate, so recipients trapped behind transconjugant clusters stay
unconverted unless the culture is mixed (pipetted and re-plated:
:meth:`~conjugation_env.sim.Simulator.mix` gives every cell the pose of
another).  The paper mixes once at 420 min and reads Y = T/(R+T) at 560 min.
Here the colony grows untouched to ``start_minutes`` (default 120 min, when it
has formed its first clusters), then every ``decision_minutes`` (default 20)
the agent decides whether to mix now; the episode ends at 560 min, after
``(560 - 120) / 20 = 22`` decisions (420 min is decision 15).

## Action space
``Discrete(2)``: 0 wait, 1 mix now.  The mix budget (default 1, as in the
paper) is enforced: a mix asked for once it is spent does nothing and costs
nothing, and ``info["mix_refused"]`` is True.

## Observation space
``Dict(grid=Box(0, 1, (3, 36, 36)), scalars=Box(0, 1, (8,)))`` float32, or one
flat ``Box(0, 1, (3896,))`` with ``flat_obs=True``; layout in
:mod:`conjugation_env.envs.observation` (scalars: progress, donors,
recipients, transconjugants, Y, mixes left, flow (always 0 here), washed out
(always 0: the chamber is closed)).

## Rewards
The change in Y since the previous decision, minus ``mix_cost`` (default 0)
per mix performed: the return is Y(560 min) - Y(start) - costs.

## Episode end
Terminated after 22 decisions, at 560 min, where Y is read (the task's end,
see :class:`~conjugation_env.envs.conjugation.ConjugationEnv`); ``TimeLimit``
marks the same step truncated too.

## Arguments
All of :class:`~conjugation_env.envs.conjugation.ConjugationEnv` except
``action_mode`` (always ``"mix"``); ``scene`` may be a mixing variant, e.g.
``"mixing:1x2"`` (smaller cells).  Example::

    import gymnasium as gym, conjugation_env
    env = gym.make("conjugation_env/Mixing-v0", mix_budget=1, mix_cost=0.01)
"""

from __future__ import annotations

from collections.abc import Mapping
from os import PathLike
from typing import Any

from ..sim.scene import Scene
from .conjugation import ConjugationEnv
from .episodes import MIXING

__all__ = ["MixingEnv", "SCENE", "DECISION_MINUTES", "START_MINUTES", "END_MINUTES",
           "MIX_BUDGET", "MAX_EPISODE_STEPS"]

SCENE = "mixing"
#: Simulated minutes between decisions, the pre-growth before the first decision
#: and the end of the episode (Y is read at 560 min, as in the paper).
DECISION_MINUTES, START_MINUTES, END_MINUTES = (
    MIXING.decision_minutes, MIXING.start_minutes, MIXING.end_minutes)
#: Mixes per episode (the paper mixes once).
MIX_BUDGET = 1
#: Decisions per episode with the defaults (the registered TimeLimit).
MAX_EPISODE_STEPS = MIXING.decisions


class MixingEnv(ConjugationEnv):
    """The mixing chamber; the agent chooses when (and whether) to mix.

    Keyword arguments as :class:`ConjugationEnv` (``action_mode`` is ``"mix"``).
    """

    def __init__(self, scene: str | PathLike | Scene = SCENE, *,
                 decision_minutes: float = DECISION_MINUTES,
                 start_minutes: float = START_MINUTES, end_minutes: float = END_MINUTES,
                 mix_budget: int = MIX_BUDGET, mix_cost: float = 0.0,
                 parameters: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        if "action_mode" in kwargs:
            raise ValueError(f"action_mode={kwargs['action_mode']!r}: Mixing-v0 is always "
                             "'mix'; use Conjugation-v0 for other modes")
        super().__init__(scene, "mix", decision_minutes=decision_minutes,
                         start_minutes=start_minutes, end_minutes=end_minutes,
                         mix_budget=mix_budget, mix_cost=mix_cost, parameters=parameters,
                         **kwargs)
