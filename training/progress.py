"""The training progress bar: the env steps SB3 really takes, not the ones asked for.

SB3 learns in whole rollouts: an on-policy algorithm (PPO, A2C) collects
``n_steps`` steps in each of its ``n_envs`` envs before it checks the step
count, an off-policy one (DQN, SAC) ``train_freq`` steps in each env.  So
``learn(total_timesteps=2000)`` with PPO, ``n_steps`` 264 and 2 envs takes
2112 steps (4 rollouts of 528), and SB3's own bar ends at ``2112/2000``.
:func:`planned_steps` is the count it will take, and :class:`StepsBar` shows
that count as the bar's total (the real total, not a cap).
"""

from __future__ import annotations

import sys
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.type_aliases import TrainFrequencyUnit

__all__ = ["planned_steps", "rollout_steps", "StepsBar"]


def rollout_steps(model: Any) -> int:
    """The env steps (over all envs) ``model`` takes between two checks of the step
    count: ``n_steps x n_envs`` (on-policy), ``train_freq x n_envs`` when
    ``train_freq`` counts steps (off-policy), else ``n_envs`` (a lower bound)."""
    n_envs = int(model.n_envs)
    if getattr(model, "n_steps", None):
        return int(model.n_steps) * n_envs
    freq = getattr(model, "train_freq", None)
    if freq is not None and freq.unit == TrainFrequencyUnit.STEP:
        return int(freq.frequency) * n_envs
    return n_envs


def planned_steps(model: Any, timesteps: int) -> int:
    """The env steps ``model.learn(total_timesteps=timesteps)`` takes: ``timesteps``
    rounded up to whole rollouts (:func:`rollout_steps`)."""
    chunk = rollout_steps(model)
    return -(-timesteps // chunk) * chunk


class StepsBar(BaseCallback):
    """A tqdm bar (stderr) of the env steps taken in this ``learn`` call, out of
    ``total`` (:func:`planned_steps`).  Where the total cannot be known ahead
    (``train_freq`` counted in episodes) the bar's total grows with the steps."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = int(total)
        self.bar: Any = None
        self.start = 0

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.start = self.model.num_timesteps
        self.bar = tqdm(total=self.total, unit="step", desc="train", file=sys.stderr)

    def _advance(self) -> None:
        n = self.model.num_timesteps - self.start
        if n > self.bar.total:
            self.bar.total = n
        self.bar.update(n - self.bar.n)

    def _on_step(self) -> bool:
        self._advance()
        return True

    def _on_training_end(self) -> None:
        self._advance()
        self.bar.close()
