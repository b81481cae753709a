"""A trained RLlib policy (an RLModule checkpoint) behind the :class:`~agents.baselines.Policy`
interface: ``make_agent("rllib:PATH", env)``."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["RLlibPolicy", "module_dir"]

_MODULES = Path("learner_group") / "learner" / "rl_module"


def module_dir(path: str | Path, module_id: str | None = None) -> Path:
    """The RLModule folder of an RLlib checkpoint.

    ``path``: an algorithm checkpoint (``Algorithm.save_to_path``, as
    :mod:`training.rllib_train` writes ``.../checkpoint``) or an RLModule
    folder itself.  ``module_id``: which module (default: ``default_policy``,
    ``shared``, or the only one).
    """
    path = Path(path)
    if (path / "module_state.pkl").exists() or (path / "module_state").exists():
        return path
    root = path / _MODULES
    if not root.is_dir():
        raise FileNotFoundError(f"{path}: not an RLlib checkpoint (no {_MODULES}/) nor an "
                                "RLModule folder")
    found = sorted(p.name for p in root.iterdir() if p.is_dir())
    if module_id is None:
        for cand in ("default_policy", "shared"):
            if cand in found:
                module_id = cand
                break
        else:
            if len(found) != 1:
                raise ValueError(f"{path}: several modules ({', '.join(found)}); "
                                 "pass module_id=")
            module_id = found[0]
    if module_id not in found:
        raise ValueError(f"{path}: no module {module_id!r} (has: {', '.join(found)})")
    return root / module_id


class RLlibPolicy:
    """``act(obs, info)``: the deterministic action of a trained RLlib RLModule.

    The observation must be what the module was trained on (the envs'
    ``flat_obs=True`` Box, as :mod:`training.rllib_train` uses: pass the same
    env kwargs to ``evaluate``).  Continuous actions are mapped from the
    module's [-1, 1] output to the action space's bounds as RLlib does
    (``normalize_actions``) and clipped; discrete ones are returned as int.

    **Security:** RLlib checkpoints hold pickles (loaded by RLlib): load only
    checkpoints from a trusted source.
    """

    name = "rllib"

    def __init__(self, path: str | Path, env: Any = None, module_id: str | None = None) -> None:
        try:
            from ray.rllib.core.rl_module.rl_module import RLModule
        except ImportError as e:
            raise ImportError("rllib:PATH policies need ray[rllib]: pip install "
                              f"'conjugation_env[rllib]' ({e})") from None
        self.path = Path(path)
        self.name = f"rllib:{self.path}"
        self.module = RLModule.from_checkpoint(str(module_dir(self.path, module_id).resolve()))
        self.module.eval()
        self.action_space = env.action_space if env is not None else self.module.action_space
        self._obs_space = getattr(self.module, "observation_space", None)
        self._dist = self.module.get_inference_action_dist_cls()

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset (feed-forward modules)."""

    def act(self, observation: Any, info: Mapping[str, Any]) -> Any:
        import torch
        from ray.rllib.core.columns import Columns
        from ray.rllib.utils.spaces.space_utils import clip_action, unsquash_action

        if isinstance(observation, Mapping):
            raise ValueError(f"{self.name}: got a Dict observation; RLlib policies here are "
                             "trained on flat_obs=True envs: evaluate with --env-kwargs "
                             "'{\"flat_obs\": true}'")
        obs = np.asarray(observation, dtype=np.float32)
        shape = getattr(self._obs_space, "shape", None)
        if shape is not None and obs.shape != tuple(shape):
            raise ValueError(f"{self.name}: observation shape {obs.shape} differs from the "
                             f"module's {tuple(shape)}: evaluate with the env kwargs used "
                             "in training (config.json beside the checkpoint)")
        with torch.no_grad():
            out = self.module.forward_inference({Columns.OBS: torch.from_numpy(obs[None])})
        dist = self._dist.from_logits(out[Columns.ACTION_DIST_INPUTS]).to_deterministic()
        action = dist.sample()[0].cpu().numpy()
        space = self.action_space
        if hasattr(space, "n"):
            return int(np.asarray(action).item())
        action = np.asarray(unsquash_action(action, space), dtype=space.dtype)
        return np.asarray(clip_action(action.reshape(space.shape), space), dtype=space.dtype)
