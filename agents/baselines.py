"""Baseline policies: untouched, schedule, random, heuristic.

All of them read the env's configuration once (action mode, ``max_flow``, the
scene's nominal ``flow_strength``, the observation layout) from ``env.unwrapped``
(a :class:`~conjugation_env.envs.ConjugationEnv`) and then act from the
observation and info alone, taking observations apart by name with the env's
:class:`~conjugation_env.envs.observation.ObservationLayout`.  Actions are built
by :meth:`Policy.encode` from a flow ``u`` (lattice units per minute) and a mix
flag, so the same rule works in the ``"mix"``, ``"flow"`` and ``"flow+mix"``
action modes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from conjugation_env.checks import number
from conjugation_env.envs.observation import ObservationLayout
from conjugation_env.sim.params import MAX_MINUTES

__all__ = ["Policy", "UntouchedPolicy", "ConstantPolicy", "SchedulePolicy", "FlowSchedulePolicy",
           "RandomPolicy", "HeuristicPolicy", "isolation_index", "episode_rng",
           "PAPER_MIX_MINUTES"]

#: The paper's mixing time (Fig. 5): mix once at 420 min, read Y at 560 min.
PAPER_MIX_MINUTES = 420.0


class Policy:
    """The common interface: ``act(observation, info) -> action`` and ``reset()``.

    ``env`` is a conjugation_env Gymnasium env (wrapped or not).
    """

    name = "policy"

    def __init__(self, env: Any) -> None:
        base = env.unwrapped
        self.action_space = env.action_space
        self.action_mode: str = base.action_mode
        self.max_flow: float = float(base.max_flow)
        self.controls_flow: bool = self.action_mode in ("flow", "flow+mix")
        self.controls_mix: bool = self.action_mode in ("mix", "flow+mix")
        # the scene's flow, at which the colony was pre-grown ("nominal"); 0 without flow
        has_flow = "flow" in base.scene.effects
        self.nominal_flow: float = float(base.params.flow_strength) if has_flow else 0.0
        self.decision_minutes: float = float(base.decision_minutes)
        #: The named parts of the env's observations (grid, scalars by name).
        self.layout: ObservationLayout = ObservationLayout.of(env)

    def reset(self, seed: int | None = None) -> None:
        """Start of an episode (stateless policies ignore it)."""

    def act(self, observation: Any, info: Mapping[str, Any]) -> Any:  # pragma: no cover
        raise NotImplementedError

    # --- helpers ---
    def flow_to_action(self, u: float) -> float:
        """Flow u (lattice units/min) -> action component a, u = (a + 1) / 2 * max_flow."""
        return float(np.clip(2.0 * u / self.max_flow - 1.0, -1.0, 1.0))

    def encode(self, u: float | None = None, mix: bool = False) -> Any:
        """The env action for flow ``u`` (default: nominal) and a mix flag."""
        if self.action_mode == "mix":
            return int(bool(mix))
        a = self.flow_to_action(self.nominal_flow if u is None else u)
        if self.action_mode == "flow":
            return np.array([a], dtype=np.float32)
        return np.array([a, 1.0 if mix else -1.0], dtype=np.float32)

    def grid(self, observation: Any) -> np.ndarray:
        """The (3, H, W) occupancy grid of an observation (Dict or flat)."""
        return self.layout.split(observation)["grid"]


class UntouchedPolicy(Policy):
    """Never mix; hold the scene's nominal flow (its ``flow_strength``) throughout."""

    name = "untouched"

    def act(self, observation: Any, info: Mapping[str, Any]) -> Any:
        return self.encode(None, mix=False)


class ConstantPolicy(Policy):
    """Never mix; hold one flow ``flow`` (lattice units/min, 0 to ``max_flow``) throughout.

    ``make_agent("constant:40", env)`` holds u = 40.  Without a flow it is
    :class:`UntouchedPolicy` (the nominal flow).  The best constant flow is the
    baseline a flow-control policy must beat (pick it on training seeds).
    """

    name = "constant"

    def __init__(self, env: Any, flow: float | None = None) -> None:
        super().__init__(env)
        if flow is None:
            flow = self.nominal_flow
        u = float(flow)
        if not (np.isfinite(u) and 0.0 <= u <= self.max_flow):
            raise ValueError(f"flow={flow!r}: expected a flow from 0 to max_flow = "
                             f"{self.max_flow:g} lattice units/min")
        if u != self.nominal_flow and not self.controls_flow:
            raise ValueError(f"flow={flow!r}: action mode {self.action_mode!r} does not "
                             "control the flow (only the nominal flow can be held)")
        self.flow = u

    def act(self, observation: Any, info: Mapping[str, Any]) -> Any:
        return self.encode(self.flow if self.controls_flow else None, mix=False)


class SchedulePolicy(Policy):
    """The paper's protocol: mix once at ``mix_minutes`` (420); a fixed flow schedule.

    ``mix_minutes``: simulated minutes in [0, 1e6] (``MAX_MINUTES``), or None: never
    mix.  Mix rule: mix at the first decision whose ``info["minutes"]`` is at least
    ``mix_minutes - decision_minutes / 2`` (so exactly at 420 min on the default
    Mixing-v0 grid, and at the nearest decision otherwise), once per episode.
    Flow: ``flow_schedule`` is a sequence of ``(from_minutes, u)`` pairs (u in
    lattice units/min), piecewise constant; the default holds the nominal flow
    and switches to ``max_flow`` from ``strong_from`` (350) minutes on: a fixed,
    observation-blind protocol, not one taken from the paper.
    """

    name = "schedule"

    def __init__(self, env: Any, mix_minutes: float | None = PAPER_MIX_MINUTES,
                 flow_schedule: Sequence[tuple[float, float]] | None = None,
                 strong_from: float = 350.0) -> None:
        super().__init__(env)
        # None: never mix (the flow-only schedules)
        self.mix_minutes = math.inf if mix_minutes is None else number(
            "mix_minutes", mix_minutes, lo=0.0, hi=MAX_MINUTES, unit="simulated minutes")
        strong_from = number("strong_from", strong_from, lo=0.0, hi=MAX_MINUTES,
                             unit="simulated minutes")
        if flow_schedule is None:
            flow_schedule = [(0.0, self.nominal_flow), (strong_from, self.max_flow)]
        self.flow_schedule = sorted((float(t), float(u)) for t, u in flow_schedule)
        self._mixed = False

    def reset(self, seed: int | None = None) -> None:
        self._mixed = False

    def wants_mix(self, minutes: float) -> bool:
        """The decision rule (stateful: True at most once per episode)."""
        if self._mixed or minutes < self.mix_minutes - self.decision_minutes / 2:
            return False
        self._mixed = True
        return True

    def flow_at(self, minutes: float) -> float:
        u = self.flow_schedule[0][1]
        for t, v in self.flow_schedule:
            if minutes >= t:
                u = v
        return u

    def act(self, observation: Any, info: Mapping[str, Any]) -> Any:
        minutes = float(info["minutes"])
        mix = self.wants_mix(minutes) if self.controls_mix else False
        return self.encode(self.flow_at(minutes) if self.controls_flow else None, mix=mix)


class FlowSchedulePolicy(SchedulePolicy):
    """An open-loop, piecewise-constant flow: never mix; ``flows[0]`` from the start,
    then ``flows[i]`` from ``switch_minutes[i - 1]`` simulated minutes on.

    Flows in lattice units/min, each from 0 to ``max_flow``; switch times
    strictly increasing, > 0.  ``make_agent("flow-schedule:0,340,150", env)``
    holds u = 0 until 340 min, then 150.  Needs an action mode that controls the
    flow.  The tuned baseline ``tuned-flow-schedule`` picks one of these on
    training seeds (:mod:`agents.tuning`).
    """

    name = "flow-schedule"

    def __init__(self, env: Any, flows: Sequence[float] = (),
                 switch_minutes: Sequence[float] = ()) -> None:
        super().__init__(env, mix_minutes=None)
        if not self.controls_flow:
            raise ValueError(f"flow-schedule: action mode {self.action_mode!r} does not "
                             "control the flow (use Flow-v0, or action_mode 'flow')")
        flows = [number(f"flows[{i}]", u, lo=0.0, hi=self.max_flow,
                        unit="lattice units per minute, from 0 to max_flow",
                        context="flow-schedule")
                 for i, u in enumerate(flows)]
        times = [number(f"switch_minutes[{i}]", t, lo=0.0, lo_open=True,
                        unit="simulated minutes", context="flow-schedule")
                 for i, t in enumerate(switch_minutes)]
        if not flows or len(times) != len(flows) - 1:
            raise ValueError(f"flow-schedule: {len(flows)} flow(s) and {len(times)} switch "
                             "time(s): expected one flow more than switch times (U0,T1,U1,...)")
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ValueError(f"switch_minutes={times}: expected strictly increasing times")
        self.flow_schedule = list(zip([0.0, *times], flows, strict=True))
        self.flows, self.switch_minutes = flows, times

    def act(self, observation: Any, info: Mapping[str, Any]) -> Any:
        return self.encode(self.flow_at(float(info["minutes"])), mix=False)


def episode_rng(policy_seed: int | None, episode_seed: int) -> np.random.Generator:
    """A random policy's generator for one episode: from its own seed and the
    episode's (the episode's alone when the policy has none)."""
    return np.random.default_rng(episode_seed if policy_seed is None
                                 else [policy_seed, episode_seed])


class RandomPolicy(Policy):
    """Uniform random actions from its own generator: ``reset(seed)`` reseeds it
    (``reset()`` without a seed continues the stream), so a seed fixes the actions."""

    name = "random"

    def __init__(self, env: Any, seed: int | None = 0) -> None:
        super().__init__(env)
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = episode_rng(self.seed, seed)

    def act(self, observation: Any, info: Mapping[str, Any]) -> Any:
        space = self.action_space
        if hasattr(space, "n"):
            return int(self.rng.integers(space.n))
        return self.rng.uniform(space.low, space.high).astype(space.dtype)


def isolation_index(grid: np.ndarray, threshold: float = 1e-6) -> float:
    """Share of recipient-occupied bins with no donor in their 3 x 3 neighbourhood.

    ``grid`` is the (3, H, W) occupancy grid (donors, recipients,
    transconjugants).  0 when there are no recipient bins.  In the mixing scene
    transconjugants never donate, so only donors count as plasmid sources.
    """
    donors = np.asarray(grid[0]) > threshold
    recipients = np.asarray(grid[1]) > threshold
    n = int(recipients.sum())
    if n == 0:
        return 0.0
    pad = np.pad(donors, 1)
    near = np.zeros_like(donors)
    h, w = donors.shape
    for dy in range(3):
        for dx in range(3):
            near |= pad[dy:dy + h, dx:dx + w]
    return float((recipients & ~near).sum() / n)


class HeuristicPolicy(Policy):
    """Hand-written rule on the observation's grid.

    Mix: once the isolation index (:func:`isolation_index`: share of recipient
    bins with no donor next to them) reaches ``mix_threshold`` (default 0.6), and
    not before ``min_minutes``; a mix is asked for only while mixes are left
    (``info["mixes_left"]``).  Flow: nominal flow plus a rise towards ``max_flow``
    proportional to the same index (trap segregation) between ``flow_low`` and
    ``flow_high``, held down to nominal once more than ``max_washout`` of all cells
    have been washed out (the observation's ``washed_out`` scalar).
    """

    name = "heuristic"

    def __init__(self, env: Any, mix_threshold: float = 0.6, min_minutes: float = 0.0,
                 flow_low: float = 0.3, flow_high: float = 0.8,
                 max_washout: float = 0.5) -> None:
        super().__init__(env)
        self.mix_threshold = float(mix_threshold)
        self.min_minutes = float(min_minutes)
        self.flow_low, self.flow_high = float(flow_low), float(flow_high)
        self.max_washout = float(max_washout)

    def act(self, observation: Any, info: Mapping[str, Any]) -> Any:
        parts = self.layout.split(observation)
        iso = isolation_index(parts["grid"])
        mix = (self.controls_mix and iso >= self.mix_threshold
               and float(info.get("minutes", 0.0)) >= self.min_minutes
               and int(info.get("mixes_left", 1)) > 0)
        u = None
        if self.controls_flow:
            frac = np.clip((iso - self.flow_low) / max(self.flow_high - self.flow_low, 1e-9), 0, 1)
            u = self.nominal_flow + frac * (self.max_flow - self.nominal_flow)
            if parts["washed_out"] > self.max_washout:
                u = self.nominal_flow
        return self.encode(u, mix=bool(mix))
