"""A trained Stable-Baselines3 model behind the :class:`~agents.baselines.Policy` interface."""

from __future__ import annotations

import pickle
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SB3Policy", "ALGOS", "find_vecnormalize"]

#: Algorithm names accepted by ``algo=`` (and by ``make_agent("ppo:PATH")``).
ALGOS = ("ppo", "dqn", "sac", "a2c", "td3")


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
    """``act(obs, info)`` = ``model.predict(obs, deterministic=True)`` of a saved SB3 model.

    ``path``: a ``.zip`` saved by ``model.save`` (``training.train`` writes
    ``final_model.zip`` and ``best/best_model.zip``).  ``algo``: ppo, dqn, sac...
    ``vecnormalize``: a ``VecNormalize`` statistics file saved at training; by
    default the one saved with the model (:func:`find_vecnormalize`) is used if
    present, so observations are normalised as in training.

    **Security:** SB3 model files (and VecNormalize files) are loaded with
    pickle inside SB3, which can run arbitrary code: load only files from a
    trusted source.
    """

    name = "sb3"

    def __init__(self, path: str | Path, algo: str = "ppo", env: Any = None,
                 vecnormalize: str | Path | None = None, device: str = "cpu") -> None:
        self.path = Path(path)
        self.algo = algo.lower()
        self.name = f"{self.algo}:{self.path}"
        self.model = algo_class(self.algo).load(self.path, device=device)
        self.action_space = env.action_space if env is not None else self.model.action_space
        if vecnormalize is None:
            vecnormalize = find_vecnormalize(self.path)
        self.obs_norm = None
        if vecnormalize is not None:
            with open(vecnormalize, "rb") as f:  # trusted files only (see above)
                self.obs_norm = pickle.load(f)
            self.obs_norm.training = False

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset (the policies here are feed-forward)."""

    def act(self, observation: Any, info: Mapping[str, Any]) -> Any:
        obs = observation
        if self.obs_norm is not None and getattr(self.obs_norm, "norm_obs", False):
            obs = self.obs_norm.normalize_obs(observation)
        action, _ = self.model.predict(obs, deterministic=True)
        if hasattr(self.action_space, "n"):
            return int(np.asarray(action).item())
        space = self.action_space
        return np.clip(np.asarray(action, dtype=space.dtype).reshape(space.shape),
                       space.low, space.high)
