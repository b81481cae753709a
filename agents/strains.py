"""Policies for the PettingZoo ``strains_v0`` env: one action per strain agent.

Every policy has ``act(agent, observation, info) -> action`` (an action of
``env.action_space(agent)``) and ``reset(seed=None)``.
``make_strain_agent(name, par_env)`` builds one by name:

====================== ===================================================
name                   policy
====================== ===================================================
``untouched``          the model itself: every strain at effort 1, growth 1
``constant-effort:E``  every strain at effort E (0 to ``max_effort``), growth 1
``constant-effort:D,R`` donor strains at effort D, recipient strains at R,
                       growth 1 (the two sides of the competitive game)
``constant-action:E,G`` every strain at effort E and growth modulation G
                       (0 to 1)
``tuned-action``       the ``constant-action:E,G`` with the best mean return on
                       training seeds
``tuned-effort``       the ``constant-effort:E`` with the best mean return on
                       training seeds (:mod:`agents.tuning`, :mod:`training.tune`)
``random``             uniform random actions per agent (seeded: ``seed=``)
``ppo:PATH``           one SB3 model shared by every agent
                       (``training/train_strains.py``; also ``a2c:PATH``, ...):
                       needs ``flat_obs=True``
``rllib:PATH``         an RLlib checkpoint (``training/rllib_train.py``, module
                       ``shared``)
====================== ===================================================

Model files are loaded with pickle inside SB3 / RLlib: trusted files only.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import SimpleNamespace
from typing import Any

import numpy as np

from conjugation_env.checks import number
from conjugation_env.envs.observation import ObservationLayout

from .baselines import episode_rng

__all__ = ["StrainPolicy", "ModelStrainPolicy", "ConstantEffortPolicy", "RandomStrainPolicy",
           "SharedSB3StrainPolicy", "RLlibStrainPolicy", "make_strain_agent", "STRAIN_BASELINES",
           "constant_efforts"]


class StrainPolicy:
    """The interface: ``act(agent, observation, info)`` and ``reset(seed)``."""

    name = "strain_policy"

    def __init__(self, par_env: Any) -> None:
        self.env = par_env

    def reset(self, seed: int | None = None) -> None:
        """Start of an episode (stateless policies ignore it)."""

    def act(self, agent: str, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        raise NotImplementedError  # pragma: no cover


class ModelStrainPolicy(StrainPolicy):
    """Effort 1 and growth 1 for every strain: the DiSCUS model itself, untouched."""

    name = "untouched"

    def act(self, agent: str, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        max_effort = float(self.env.max_effort)
        return np.array([2.0 / max_effort - 1.0, 1.0], dtype=np.float32)


class ConstantEffortPolicy(StrainPolicy):
    """Every strain at conjugation effort ``effort`` (0 to the env's ``max_effort``) and
    growth 1, all episode: ``constant-effort:1`` is the model itself.  The best
    constant effort on training seeds (``tuned-effort``) is the baseline a strain
    policy must beat under the burden-charged cooperative reward.

    ``recipient_effort``: if given, the recipient strains (those that start
    without the plasmid; their transconjugants are the carriers it drives) use it
    and the donor strains ``effort`` (``constant-effort:D,R``): the constant
    strategies of the competitive game's two sides.
    """

    name = "constant-effort"

    def __init__(self, par_env: Any, effort: float = 1.0,
                 recipient_effort: float | None = None, growth: float = 1.0) -> None:
        super().__init__(par_env)
        max_effort = float(par_env.max_effort)
        unit = "conjugation effort, from 0 to max_effort"
        self.effort = number("effort", effort, lo=0.0, hi=max_effort, unit=unit)
        self.recipient_effort = (self.effort if recipient_effort is None else
                                 number("recipient_effort", recipient_effort, lo=0.0,
                                        hi=max_effort, unit=unit))
        self.growth = number("growth", growth, lo=0.0, hi=1.0,
                             unit="growth modulation, the chance an unpressured cell grows")
        donor = [bool(d) for d in par_env.donor_strain]
        self._actions = {
            agent: np.array([2.0 * (self.effort if d else self.recipient_effort) / max_effort
                             - 1.0, 2.0 * self.growth - 1.0], dtype=np.float32)
            for agent, d in zip(par_env.possible_agents, donor, strict=True)}

    def act(self, agent: str, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        return self._actions[agent].copy()


class RandomStrainPolicy(StrainPolicy):
    """Uniform random actions from its own generator; ``reset(seed)`` reseeds it."""

    name = "random"

    def __init__(self, par_env: Any, seed: int | None = 0) -> None:
        super().__init__(par_env)
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = episode_rng(self.seed, seed)

    def act(self, agent: str, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        space = self.env.action_space(agent)
        return self.rng.uniform(space.low, space.high).astype(space.dtype)


class SharedSB3StrainPolicy(StrainPolicy):
    """One SB3 model for every agent: ``model.predict(obs, deterministic=True)``."""

    def __init__(self, par_env: Any, path: str, algo: str = "ppo") -> None:
        from .sb3 import algo_class

        super().__init__(par_env)
        if not ObservationLayout.of(par_env).flat:
            raise ValueError(f"{algo}:{path}: shared SB3 strain policies are trained on "
                             "flat_obs=True (SuperSuit needs Box observations): evaluate "
                             "with --env-kwargs '{\"flat_obs\": true}'")
        self.name = f"{algo}:{path}"
        self.model = algo_class(algo).load(path, device="cpu")

    def act(self, agent: str, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        space = self.env.action_space(agent)
        action, _ = self.model.predict(observation, deterministic=True)
        return np.clip(np.asarray(action, dtype=space.dtype).reshape(space.shape),
                       space.low, space.high)


class RLlibStrainPolicy(StrainPolicy):
    """An RLlib checkpoint's module (default ``shared``) acting for every agent."""

    def __init__(self, par_env: Any, path: str, module_id: str | None = None) -> None:
        from .rllib import RLlibPolicy

        super().__init__(par_env)
        agent = par_env.possible_agents[0]
        self.inner = RLlibPolicy(path, env=SimpleNamespace(
            action_space=par_env.action_space(agent)), module_id=module_id)
        self.name = self.inner.name

    def act(self, agent: str, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        return self.inner.act(observation, info)


STRAIN_BASELINES = {"untouched": ModelStrainPolicy, "random": RandomStrainPolicy}


def constant_efforts(name: str) -> tuple[float, float] | None:
    """(donor strains' effort, recipient strains' effort) of a ``constant-effort:E``
    (E for both) or ``constant-effort:D,R`` name; None for any other name (the
    range is checked by :class:`ConstantEffortPolicy`)."""
    algo, sep, path = name.partition(":")
    if not sep or algo != "constant-effort":
        return None
    try:
        efforts = [float(x) for x in path.split(",")]
    except ValueError:
        return None
    if len(efforts) == 1:
        return efforts[0], efforts[0]
    return (efforts[0], efforts[1]) if len(efforts) == 2 else None


def make_strain_agent(name: str, par_env: Any, **kw: Any) -> StrainPolicy:
    """A strain policy by name (see the module docstring)."""
    from .sb3 import ALGOS
    from .tuning import STRAIN_FAMILIES, TUNED_AGENTS, tuned_agent

    if name in STRAIN_BASELINES:
        return STRAIN_BASELINES[name](par_env, **kw)
    if TUNED_AGENTS.get(name) in STRAIN_FAMILIES:
        return tuned_agent(name, par_env, **kw)
    algo, sep, path = name.partition(":")
    if sep and algo == "constant-effort":
        efforts = constant_efforts(name)
        if efforts is None:
            raise ValueError(f"strain agent {name!r}: expected constant-effort:E (every "
                             "strain's conjugation effort) or constant-effort:D,R (donor "
                             "strains', recipient strains')")
        return ConstantEffortPolicy(par_env, *efforts, **kw)
    if sep and algo == "constant-action":
        try:
            effort, growth = (float(x) for x in path.split(","))
        except ValueError:
            raise ValueError(f"strain agent {name!r}: expected constant-action:E,G (every "
                             "strain's conjugation effort E and growth modulation G)") from None
        policy = ConstantEffortPolicy(par_env, effort, growth=growth, **kw)
        policy.name = "constant-action"
        return policy
    if sep and path and algo.lower() == "rllib":
        return RLlibStrainPolicy(par_env, path, **kw)
    if sep and path and algo.lower() in ALGOS:
        return SharedSB3StrainPolicy(par_env, path, algo=algo.lower(), **kw)
    raise ValueError(f"unknown strain agent {name!r}: expected one of "
                     f"{', '.join(STRAIN_BASELINES)}, constant-effort:E, constant-effort:D,R, "
                     "constant-action:E,G, tuned-effort, tuned-action, "
                     "ALGO:PATH with ALGO in "
                     f"{', '.join(ALGOS)}, or rllib:PATH")
