"""A trained Stable-Baselines3 model behind the :class:`~agents.baselines.Policy` interface."""

from __future__ import annotations

import pickle
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SB3Policy", "ALGOS", "DECODINGS", "find_vecnormalize"]

#: Algorithm names accepted by ``algo=`` (and by ``make_agent("ppo:PATH")``).
ALGOS = ("ppo", "dqn", "sac", "a2c", "td3")
#: How :class:`SB3Policy` turns a model into one action (``decoding=``; the name
#: ``ppo-median:PATH`` picks one): the model's most likely action; the median of
#: a stochastic policy's own time to its next mix; a draw from the policy.
DECODINGS = ("argmax", "median", "sample")
#: Algorithms whose policy is a distribution over actions (needed by "median"/"sample").
STOCHASTIC_ALGOS = ("ppo", "a2c")


def algo_class(algo: str):
    """The Stable-Baselines3 class of ``algo`` (one of :data:`ALGOS`, any case)."""
    import stable_baselines3 as sb3

    name = algo.lower()
    if name not in ALGOS:
        raise ValueError(f"algo={algo!r}: expected one of {', '.join(ALGOS)}")
    return getattr(sb3, name.upper())


def find_vecnormalize(model: str | Path) -> Path | None:
    """The VecNormalize statistics saved with a model file, or None.

    ``training.train`` saves ``vecnormalize.pkl`` beside ``final_model.zip``
    (one folder up from ``best/best_model.zip``); SB3's CheckpointCallback saves
    ``PREFIX_vecnormalize_N_steps.pkl`` beside ``PREFIX_N_steps.zip``.
    """
    model = Path(model)
    cands = []
    stem = model.stem
    if stem.endswith("_steps"):
        prefix, _, rest = stem[: -len("_steps")].rpartition("_")
        if prefix and rest.isdigit():
            cands.append(model.parent / f"{prefix}_vecnormalize_{rest}_steps.pkl")
    cands += [model.parent / "vecnormalize.pkl", model.parent.parent / "vecnormalize.pkl"]
    return next((c for c in cands if c.is_file()), None)


class SB3Policy:
    """The action of a saved SB3 model, by default ``model.predict(obs, deterministic=True)``.

    ``path``: a ``.zip`` saved by ``model.save`` (``training.train`` writes
    ``final_model.zip`` and ``best/best_model.zip``).  ``algo``: ppo, dqn, sac...
    ``vecnormalize``: a ``VecNormalize`` statistics file saved at training; by
    default the one saved with the model (:func:`find_vecnormalize`) is used if
    present, so observations are normalised as in training.

    ``decoding`` (one of :data:`DECODINGS`) says how the model picks an action:

    * ``"argmax"``: SB3's deterministic action (the most likely one).
    * ``"median"``: for a stochastic policy (PPO, A2C) over ``Discrete(2)``
      "wait (0) / mix (1)" actions.  It mixes at the median of the policy's own
      time to its next mix.  Along the episode it keeps the chance that the
      sampled policy would have mixed since its last mix, ``1 - prod(1 - p_k)``
      over the decisions' mix probabilities ``p_k``, and mixes when that chance
      reaches 1/2.  A policy trained with a small per-decision mix probability
      that rises over time mixes late under ``argmax`` (only once ``p_k`` itself
      passes 1/2); this decoding mixes when the sampled policy would.  While
      ``info["mixes_left"]`` is 0 it waits.
    * ``"sample"``: a draw from the policy's action distribution (Discrete
      action spaces), from a generator that ``reset(seed)`` reseeds.

    **Security:** SB3 model files (and VecNormalize files) are loaded with
    pickle inside SB3, which can run arbitrary code: load only files from a
    trusted source.
    """

    name = "sb3"

    def __init__(self, path: str | Path, algo: str = "ppo", env: Any = None,
                 vecnormalize: str | Path | None = None, device: str = "cpu",
                 decoding: str = "argmax", seed: int | None = None) -> None:
        self.path = Path(path)
        self.algo = algo.lower()
        if decoding not in DECODINGS:
            raise ValueError(f"decoding={decoding!r}: expected one of {', '.join(DECODINGS)}")
        self.decoding = decoding
        prefix = self.algo if decoding == "argmax" else f"{self.algo}-{decoding}"
        self.name = f"{prefix}:{self.path}"
        if decoding != "argmax" and self.algo not in STOCHASTIC_ALGOS:
            raise ValueError(f"decoding={decoding!r} needs a stochastic policy "
                             f"({', '.join(STOCHASTIC_ALGOS)}); algo={self.algo!r} has none")
        self.model = algo_class(self.algo).load(self.path, device=device)
        self.action_space = env.action_space if env is not None else self.model.action_space
        if decoding != "argmax":
            n = getattr(self.action_space, "n", None)
            if n is None or (decoding == "median" and n != 2):
                raise ValueError(f"decoding={decoding!r} needs a Discrete"
                                 f"{'(2) wait/mix' if decoding == 'median' else ''} action "
                                 f"space; this env has {self.action_space}")
        self._rng = np.random.default_rng(seed)
        self._no_mix_chance = 1.0  # "median": P(the sampled policy has not mixed yet)
        if vecnormalize is None:
            vecnormalize = find_vecnormalize(self.path)
        self.obs_norm = None
        if vecnormalize is not None:
            with open(vecnormalize, "rb") as f:  # trusted files only (see above)
                self.obs_norm = pickle.load(f)
            self.obs_norm.training = False

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: "median" forgets the last one; ``seed`` reseeds "sample"
        (without one its stream continues)."""
        self._no_mix_chance = 1.0
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    def action_probs(self, observation: Any) -> np.ndarray:
        """The policy's probability of each action of a Discrete space at ``observation``."""
        import torch

        obs_tensor, _ = self.model.policy.obs_to_tensor(self._normalized(observation))
        with torch.no_grad():
            dist = self.model.policy.get_distribution(obs_tensor)
        return dist.distribution.probs[0].cpu().numpy().astype(np.float64)

    def _normalized(self, observation: Any) -> Any:
        if self.obs_norm is not None and getattr(self.obs_norm, "norm_obs", False):
            return self.obs_norm.normalize_obs(observation)
        return observation

    def act(self, observation: Any, info: Mapping[str, Any]) -> Any:
        if self.decoding == "median":
            return self._median_act(observation, info)
        if self.decoding == "sample":
            probs = self.action_probs(observation)
            return int(self._rng.choice(len(probs), p=probs / probs.sum()))
        action, _ = self.model.predict(self._normalized(observation), deterministic=True)
        if hasattr(self.action_space, "n"):
            return int(np.asarray(action).item())
        space = self.action_space
        return np.clip(np.asarray(action, dtype=space.dtype).reshape(space.shape),
                       space.low, space.high)

    def _median_act(self, observation: Any, info: Mapping[str, Any]) -> int:
        """Mix (1) once the sampled policy would have mixed, since its last mix, with chance
        1/2 or more; wait (0) while the env's mix budget is spent."""
        if info.get("mixes_left", 1) <= 0:
            return 0
        p_mix = float(self.action_probs(observation)[1])
        self._no_mix_chance *= 1.0 - p_mix
        if self._no_mix_chance <= 0.5:
            self._no_mix_chance = 1.0
            return 1
        return 0
