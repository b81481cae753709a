"""Train one shared PPO policy for every strain of the PettingZoo ``strains_v0`` env.

::

    python -m training.train_strains --timesteps 30000 --seed 0 --out runs/training
    conjugation-env train strains_v0 --timesteps 30000 ...      # the same

**Parameter sharing.**  Every strain's agent acts with the same network: the
parallel env is wrapped by :func:`conjugation_env.strains_v0.black_death` (dead
strains get zero observations until the episode ends), turned into a vector
env with one slot per agent by SuperSuit (``pettingzoo_env_to_vec_env_v1``),
and ``n_envs`` copies of it are concatenated (``concat_vec_envs_v1``) for SB3.
The agent's own scalars (its index, donor or recipient strain, its plasmid
fraction) tell the shared network whose cells it drives.  One env step is
therefore ``n_agents`` SB3 timesteps (traps: 6).

Hyperparameters: the ``conjugation_env/strains_v0`` entry of
``training/hyperparams/ppo.yml`` (``env_kwargs`` go to
``strains_v0.parallel_env``; ``flat_obs`` is forced on, SuperSuit's vector
envs need Box observations).  Outputs under ``OUT/strains_v0/ppo_seed<S>/``:
``final_model.zip``, ``checkpoints/``, ``config.json``, TensorBoard logs in
``tb/`` (when tensorboard is installed), and ``evaluation.json`` /
``evaluation.md``: the final colony Y of the shared policy against the model's
own behaviour (``return_trained``: the policy's return per episode, mean over
the strains) (every strain at effort 1, growth 1) on held-out seeds
(>= 10 000, paired by seed).  Training seeds the env with ``seed`` (< 10 000).

SB3 model files are pickles: load only trusted files.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from conjugation_env.checks import integer, range_text

from .train import (
    TRAIN_SEED_LIMIT,
    ArgumentParser,
    input_error,
    load_hyperparams,
    progress_callbacks,
    run_script,
    set_torch_threads,
    tensorboard_log,
)

__all__ = ["train_strains", "evaluate_strains", "main", "ENV_ID"]

ENV_ID = "conjugation_env/strains_v0"
#: YAML keys that are not PPO's constructor kwargs.
_SCRIPT_KEYS = ("n_envs", "n_timesteps", "policy", "env_kwargs", "normalize")


def _parallel_env(env_kwargs: dict[str, Any]):
    from conjugation_env import strains_v0

    return strains_v0.parallel_env(**{**env_kwargs, "flat_obs": True})


def _vec_env(env_kwargs: dict[str, Any], n_envs: int, seed: int):
    from stable_baselines3.common.vec_env import VecMonitor

    from conjugation_env import strains_v0

    par = _parallel_env(env_kwargs)
    par.reset(seed=seed)  # SuperSuit's vector env has no seed(): seed the env's generator here
    return VecMonitor(strains_v0.sb3_vec_env(par, n_envs))


def evaluate_strains(model_path: str | Path, *, episodes: int = 15, seed_base: int = 10_000,
                     env_kwargs: dict[str, Any] | None = None) -> dict[str, Any]:
    """Final Y of the shared policy and of the model's own behaviour, paired by seed
    (the episodes of :mod:`training.evaluate`, the statistics of :mod:`training.comparison`)."""
    from .comparison import pairwise
    from .evaluate import STRAINS_IDS, run_episodes

    kw = {**(env_kwargs or {}), "flat_obs": True}
    seeds = [seed_base + i for i in range(episodes)]
    trained_name = f"ppo:{model_path}"
    untouched = run_episodes(STRAINS_IDS[0], "untouched", seeds, kw)
    trained = run_episodes(STRAINS_IDS[0], trained_name, seeds, kw)
    pair = pairwise(untouched + trained, [trained_name], ["untouched"])[0]
    yt = [e["final_Y"] for e in trained]
    yu = [e["final_Y"] for e in untouched]
    return {"seeds": seeds, "final_Y_trained": yt, "final_Y_untouched": yu,
            "mean_trained": float(np.mean(yt)), "mean_untouched": float(np.mean(yu)),
            "mean_diff": pair["mean_diff"], "ci95": [pair["ci95_low"], pair["ci95_high"]],
            "wins": pair["wins"], "losses": pair["losses"], "wilcoxon_p": pair["wilcoxon_p"],
            "return_trained": [e["return"] for e in trained]}


def _markdown(ev: dict[str, Any]) -> str:
    p = ev["wilcoxon_p"]
    return ("| policy | n | final Y mean | paired ΔY vs model | 95 % CI | wins/losses "
            "| Wilcoxon p (>) |\n|---|---|---|---|---|---|---|\n"
            f"| model (effort 1, growth 1) | {len(ev['seeds'])} | {ev['mean_untouched']:.4f} "
            "| - | - | - | - |\n"
            f"| shared PPO | {len(ev['seeds'])} | {ev['mean_trained']:.4f} "
            f"| {ev['mean_diff']:+.4f} | [{ev['ci95'][0]:+.4f}, {ev['ci95'][1]:+.4f}] "
            f"| {ev['wins']}/{ev['losses']} | {'-' if p is None else f'{p:.3g}'} |\n")


def train_strains(*, timesteps: int | None = None, n_envs: int | None = None, seed: int = 0,
                  out: str | Path = "runs/training", hyperparams: dict[str, Any] | None = None,
                  hyperparams_path: str | Path | None = None, save_freq: int = 10_000,
                  eval_episodes: int = 15, eval_seed_base: int = 10_000,
                  progress_bar: bool = True, verbose: int = 1, torch_threads: int | None = 1,
                  echo: Callable[[str], Any] = print) -> Path:
    """Train the shared policy, save it, evaluate it; return ``final_model.zip``'s path.

    ``timesteps`` are SB3 timesteps (agent steps: env steps x agents);
    ``save_freq`` likewise.  ``eval_episodes=0`` skips the evaluation.
    """
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.utils import set_random_seed

    from conjugation_env.sim.io import atomic_write_text

    set_torch_threads(torch_threads)
    hp = dict(hyperparams) if hyperparams is not None else load_hyperparams(
        "ppo", ENV_ID, hyperparams_path)
    n_envs = integer("n_envs", n_envs if n_envs is not None else hp.get("n_envs", 1), lo=1,
                     integral_floats=True)
    timesteps = integer("timesteps", timesteps if timesteps is not None
                        else hp.get("n_timesteps", 30_000), lo=1, integral_floats=True)
    run_dir = _check(seed, eval_episodes, eval_seed_base, out)
    env_kwargs = dict(hp.get("env_kwargs") or {})
    algo_kwargs = {k: v for k, v in hp.items() if k not in _SCRIPT_KEYS}
    set_random_seed(seed)
    vec = _vec_env(env_kwargs, n_envs, seed)
    tb_dir = tensorboard_log(run_dir, echo)
    model = PPO(hp.get("policy", "MlpPolicy"), vec, verbose=verbose, device="cpu",
                tensorboard_log=tb_dir, **algo_kwargs)
    config = {"env_id": ENV_ID, "algo": "ppo", "seed": seed, "n_envs": n_envs,
              "n_agents": vec.num_envs // n_envs, "timesteps": timesteps,
              "env_kwargs": env_kwargs, "algo_kwargs": algo_kwargs}
    atomic_write_text(run_dir / "config.json", json.dumps(config, indent=2, default=str) + "\n")
    ckpt = CheckpointCallback(save_freq=max(1, save_freq // vec.num_envs),
                              save_path=str(run_dir / "checkpoints"), name_prefix="ppo")
    model.learn(total_timesteps=timesteps,
                callback=[ckpt, *progress_callbacks(model, timesteps, progress_bar, echo)],
                tb_log_name="ppo")
    final = run_dir / "final_model.zip"
    model.save(final)
    vec.close()
    echo(f"saved {final}")
    if eval_episodes:
        ev = evaluate_strains(final, episodes=eval_episodes, seed_base=eval_seed_base,
                              env_kwargs=env_kwargs)
        atomic_write_text(run_dir / "evaluation.json", json.dumps(ev, indent=2) + "\n")
        table = _markdown(ev)
        atomic_write_text(run_dir / "evaluation.md", table)
        echo(table.rstrip())
    return final


def _check(seed: int, eval_episodes: int, eval_seed_base: int, out: str | Path) -> Path:
    """Refuse (ValueError) a training seed that reaches the held-out seeds, held-out
    seeds below them, or an output folder that cannot take the run's files; return
    the run's folder (made)."""
    from conjugation_env.cli import check_output_folder

    why = f" (held-out evaluation seeds start at {TRAIN_SEED_LIMIT})"
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < TRAIN_SEED_LIMIT:
        raise ValueError(f"seed={seed!r}: expected "
                         f"{range_text('an integer', 0, TRAIN_SEED_LIMIT - 1)}{why}")
    integer("eval_episodes", eval_episodes, lo=0)
    if eval_episodes and not (isinstance(eval_seed_base, int)
                              and eval_seed_base >= TRAIN_SEED_LIMIT):
        raise ValueError(f"eval_seed_base={eval_seed_base!r}: expected "
                         f"{range_text('an integer', TRAIN_SEED_LIMIT)}{why}")
    run_dir = Path(out) / "strains_v0" / f"ppo_seed{seed}"
    return check_output_folder(run_dir, ("final_model.zip", "config.json", "evaluation.json",
                                         "evaluation.md"), error=ValueError)


def main(argv: Sequence[str] | None = None, prog: str = "python -m training.train_strains"
         ) -> Path:
    """The command line (``prog`` names it in the help); a refused argument raises
    :class:`training.train.InputError` before anything is built."""
    p = ArgumentParser(prog=prog, description=__doc__.split("\n")[0])
    p.add_argument("--timesteps", type=int, default=None,
                   help="SB3 timesteps (env steps x agents); default: the YAML's n_timesteps")
    p.add_argument("--n-envs", type=int, default=None, help="default: the YAML's n_envs")
    p.add_argument("--seed", type=int, default=0,
                   help=f"training seed, 0 <= seed < {TRAIN_SEED_LIMIT} (the held-out seeds)")
    p.add_argument("--out", default="runs/training")
    p.add_argument("--hyperparams", default=None, help="another YAML file")
    p.add_argument("--save-freq", type=int, default=10_000)
    p.add_argument("--eval-episodes", type=int, default=15, help="0: no evaluation")
    p.add_argument("--eval-seed-base", type=int, default=10_000)
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    try:
        hp = load_hyperparams("ppo", ENV_ID, a.hyperparams)
        for name, value in (("--n-envs", a.n_envs), ("--timesteps", a.timesteps)):
            if value is not None:
                integer(name, value, lo=1)
        integer("--save-freq", a.save_freq, lo=1)
        _check(a.seed, a.eval_episodes, a.eval_seed_base, a.out)
    except (ValueError, KeyError, OSError) as e:
        raise input_error(e) from None
    return train_strains(timesteps=a.timesteps, n_envs=a.n_envs, seed=a.seed, out=a.out,
                         hyperparams=hp, save_freq=a.save_freq,
                         eval_episodes=a.eval_episodes, eval_seed_base=a.eval_seed_base,
                         progress_bar=not a.no_progress)


if __name__ == "__main__":  # pragma: no cover
    run_script(main, "python -m training.train_strains")
