"""Train a Stable-Baselines3 policy on a conjugation_env env.

::

    python -m training.train conjugation_env/Mixing-v0 --algo ppo --timesteps 24000 \\
        --n-envs 2 --seed 0 --out runs/training
    conjugation-env train conjugation_env/Mixing-v0 --algo ppo ...   # the same
    conjugation-env train strains_v0 --timesteps 30000   # PettingZoo, shared policy
                                                         # (training/train_strains.py)

Hyperparameters: ``training/hyperparams/{algo}.yml`` keyed by env id (RL
Baselines3 Zoo layout); per env: ``n_envs``, ``n_timesteps``, ``policy``,
``normalize`` (VecNormalize), ``env_kwargs`` (passed to
:func:`conjugation_env.envs.make`), ``initial_action_probs`` (Discrete
actions: the untrained policy's action probabilities, see
:func:`set_initial_action_probs`) and the algorithm's own kwargs.  Command-line
values win over the YAML.

Outputs under ``OUT/<env>/<algo>_seed<S>/``: ``final_model.zip``,
``best/best_model.zip`` (EvalCallback), ``checkpoints/``, ``vecnormalize.pkl``
(with ``--normalize``), ``eval/evaluations.npz``, ``config.json``, and TensorBoard
logs in ``tb/`` when tensorboard is installed.

**Seed convention.**  Training uses env seeds below :data:`TRAIN_SEED_LIMIT`
(10 000): the training envs get ``seed + i`` (i < n_envs), the EvalCallback env
``seed + EVAL_CALLBACK_OFFSET`` (5000); ``--seed`` must keep all of them below
10 000.  Held-out evaluation (:mod:`training.evaluate`) uses env seeds
from ``seed_base`` >= 10 000.  An env seed seeds the env's generator, which
draws the simulator seed of each episode (later resets continue the stream),
so training and evaluation episodes come from disjoint seeded streams;
``evaluate`` records each episode's ``sim_seed``.
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from conjugation_env.loader import load_mapping

__all__ = ["train", "load_hyperparams", "set_initial_action_probs", "main", "TRAIN_SEED_LIMIT",
           "EVAL_CALLBACK_OFFSET", "HYPERPARAMS_DIR"]

TRAIN_SEED_LIMIT = 10_000
EVAL_CALLBACK_OFFSET = 5_000
HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
#: YAML keys that are not the algorithm's constructor kwargs.
_SCRIPT_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_kwargs",
                "initial_action_probs")


def set_torch_threads(n: int | None) -> None:
    """torch's intra-op threads in this process (None: leave torch's default)."""
    if n is not None:
        import torch

        torch.set_num_threads(int(n))


def learner_logging(run_dir: Path, progress_bar: bool, echo) -> tuple[str | None, bool]:
    """``(tensorboard_log, progress_bar)`` for SB3: ``run_dir/tb`` if tensorboard is
    installed, and the progress bar only if tqdm and rich are (each absence said)."""
    tb_dir = None
    if importlib.util.find_spec("tensorboard") is not None:
        tb_dir = str(run_dir / "tb")
    else:
        echo("tensorboard is not installed: no TensorBoard logs (pip install tensorboard)")
    if progress_bar and (importlib.util.find_spec("tqdm") is None
                         or importlib.util.find_spec("rich") is None):
        echo("the progress bar needs tqdm and rich: disabled (pip install tqdm rich)")
        progress_bar = False
    return tb_dir, progress_bar


def set_initial_action_probs(model: Any, probs: list[float]) -> None:
    """Start a Discrete-action policy at the given action probabilities.

    The last layer's bias is set to ``log(probs)`` (and its weights shrunk 100x),
    so that the untrained policy picks action i with probability ``probs[i]``
    whatever the observation.  Used for Mixing-v0, where a uniform start mixes
    at the first decision in most episodes (p = 1/2 per decision) and so never
    tries a later mix: ``[0.95, 0.05]`` spreads the first mix over the episode.
    """
    import torch

    net = getattr(model.policy, "action_net", None)
    n = getattr(model.action_space, "n", None)
    if net is None or n is None:
        raise ValueError("initial_action_probs: only for Discrete action spaces (PPO, A2C)")
    p = torch.as_tensor(probs, dtype=net.bias.dtype)
    if p.shape != (n,) or bool((p <= 0).any()) or abs(float(p.sum()) - 1.0) > 1e-6:
        raise ValueError(f"initial_action_probs={probs!r}: expected {n} positive "
                         "probabilities summing to 1")
    with torch.no_grad():
        net.bias.copy_(torch.log(p))
        net.weight.mul_(0.01)


def load_hyperparams(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """The entry for ``env_id`` in ``hyperparams/{algo}.yml`` (or the YAML/TOML file ``path``).

    Read by :func:`conjugation_env.loader.load_mapping`: a file that cannot be read,
    has an unknown suffix or is malformed raises :class:`ValueError` naming it; a file
    without an entry for ``env_id`` raises :class:`KeyError` listing the entries.
    """
    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    table = load_mapping(path, "hyperparameter file")
    if env_id not in table:
        raise KeyError(f"{path}: no entry for {env_id!r} (has: {', '.join(table) or 'none'})")
    return dict(table[env_id])


def _make_env(env_id: str, env_kwargs: dict[str, Any]):
    import conjugation_env  # noqa: F401  (registers the ids)
    from conjugation_env.envs import make

    return make(env_id, **env_kwargs)


def _vec_env(env_id: str, env_kwargs: dict[str, Any], n_envs: int, seed: int):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    fns = [functools.partial(_make_env, env_id, dict(env_kwargs)) for _ in range(n_envs)]
    vec = SubprocVecEnv(fns) if n_envs > 1 else DummyVecEnv(fns)
    vec.seed(seed)
    return VecMonitor(vec)


@dataclass(frozen=True)
class _Settings:
    """One training run's settings: the hyperparameter entry, the arguments over it."""

    env_id: str
    algo: str
    seed: int
    n_envs: int
    timesteps: int
    normalize: bool
    policy: str
    env_kwargs: dict[str, Any]
    algo_kwargs: dict[str, Any]
    initial_action_probs: list[float] | None

    @property
    def eval_seed(self) -> int:
        """The EvalCallback env's seed."""
        return self.seed + EVAL_CALLBACK_OFFSET

    def config(self, resume: str | Path | None) -> dict[str, Any]:
        """What ``config.json`` records."""
        return {"env_id": self.env_id, "algo": self.algo, "seed": self.seed,
                "n_envs": self.n_envs, "timesteps": self.timesteps,
                "normalize": self.normalize, "policy": self.policy,
                "env_kwargs": self.env_kwargs, "algo_kwargs": self.algo_kwargs,
                "eval_seed": self.eval_seed, "initial_action_probs": self.initial_action_probs,
                "resume": str(resume) if resume else None}


def _settings(env_id: str, algo: str, hp: dict[str, Any], seed: int, timesteps: int | None,
              n_envs: int | None, normalize: bool | None) -> _Settings:
    """The settings of a run (arguments win over ``hp``); refuses seeds that reach the
    evaluation seeds."""
    n_envs = int(n_envs if n_envs is not None else hp.get("n_envs", 1))
    eval_seed = seed + EVAL_CALLBACK_OFFSET
    if not (0 <= seed and seed + n_envs <= EVAL_CALLBACK_OFFSET and eval_seed < TRAIN_SEED_LIMIT):
        raise ValueError(f"seed={seed}: training seeds must satisfy 0 <= seed and seed + n_envs "
                         f"<= {EVAL_CALLBACK_OFFSET} (evaluation seeds start at "
                         f"{TRAIN_SEED_LIMIT})")
    return _Settings(
        env_id=env_id, algo=algo, seed=seed, n_envs=n_envs,
        timesteps=int(timesteps if timesteps is not None else hp.get("n_timesteps", 100_000)),
        normalize=bool(normalize if normalize is not None else hp.get("normalize", False)),
        policy=hp.get("policy", "MultiInputPolicy"),
        env_kwargs=dict(hp.get("env_kwargs") or {}),
        algo_kwargs={k: v for k, v in hp.items() if k not in _SCRIPT_KEYS},
        initial_action_probs=hp.get("initial_action_probs"))


def _envs(s: _Settings, resume: str | Path | None, echo: Callable[[str], Any]
          ) -> tuple[Any, Any]:
    """The training envs (seeds ``seed + i``) and the EvalCallback env; with
    ``normalize`` wrapped in VecNormalize (statistics from ``resume``'s when resuming)."""
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.sb3 import find_vecnormalize

    venv = _vec_env(s.env_id, s.env_kwargs, s.n_envs, s.seed)
    eval_env = _vec_env(s.env_id, s.env_kwargs, 1, s.eval_seed)
    if resume and not Path(resume).is_file():
        raise FileNotFoundError(f"resume={str(resume)!r}: no such model file")
    if s.normalize:
        if resume:
            old = find_vecnormalize(resume)
            if old is None:
                raise FileNotFoundError(
                    f"resume={str(resume)!r} with normalize: no VecNormalize statistics saved "
                    "with it (vecnormalize.pkl beside it, or PREFIX_vecnormalize_N_steps.pkl "
                    "beside a checkpoint); fresh statistics would not match the model")
            echo(f"observation statistics from {old}")
            venv = VecNormalize.load(str(old), venv)  # pickle: trusted files only
        else:
            venv = VecNormalize(venv, norm_obs=True, norm_reward=False)
        eval_env = VecNormalize(eval_env, norm_obs=True, norm_reward=False, training=False)
    return venv, eval_env


def _model(s: _Settings, venv: Any, resume: str | Path | None, tb_dir: str | None,
           verbose: int, echo: Callable[[str], Any]) -> Any:
    """A new model (started at ``initial_action_probs`` if set), or the one resumed."""
    from agents.sb3 import algo_class

    cls = algo_class(s.algo)
    if resume:
        model = cls.load(resume, env=venv, device="cpu", tensorboard_log=tb_dir)
        echo(f"resuming from {resume} at {model.num_timesteps} steps")
        return model
    model = cls(s.policy, venv, seed=s.seed, verbose=verbose, device="cpu",
                tensorboard_log=tb_dir, **s.algo_kwargs)
    if s.initial_action_probs is not None:
        set_initial_action_probs(model, list(s.initial_action_probs))
    return model


def _callbacks(s: _Settings, eval_env: Any, run_dir: Path, eval_freq: int,
               eval_episodes: int, save_freq: int, verbose: int) -> list[Any]:
    """EvalCallback (best model, evaluations) and CheckpointCallback; frequencies in
    total env steps."""
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback

    return [
        EvalCallback(eval_env, n_eval_episodes=eval_episodes,
                     eval_freq=max(1, eval_freq // s.n_envs), deterministic=True,
                     best_model_save_path=str(run_dir / "best"),
                     log_path=str(run_dir / "eval"), verbose=verbose),
        CheckpointCallback(save_freq=max(1, save_freq // s.n_envs),
                           save_path=str(run_dir / "checkpoints"), name_prefix=s.algo,
                           save_vecnormalize=s.normalize),
    ]


def train(env_id: str, algo: str = "ppo", *, timesteps: int | None = None,
          n_envs: int | None = None, seed: int = 0, out: str | Path = "runs/training",
          resume: str | Path | None = None, normalize: bool | None = None,
          hyperparams: dict[str, Any] | None = None, hyperparams_path: str | Path | None = None,
          eval_freq: int = 2000, eval_episodes: int = 5, save_freq: int = 10_000,
          progress_bar: bool = True, verbose: int = 1, torch_threads: int | None = 1,
          echo=print) -> Path:
    """Train and save; return the path of ``final_model.zip``.

    ``torch_threads``: torch's intra-op threads in this process (default 1: the
    networks are small, and more threads only spin against the env processes;
    None leaves torch's default).

    ``hyperparams`` replaces the YAML entry when given (tests use it).
    ``eval_freq`` / ``save_freq`` are in total env steps (over all envs).
    """
    from stable_baselines3.common.utils import set_random_seed

    set_torch_threads(torch_threads)
    algo = algo.lower()
    hp = dict(hyperparams) if hyperparams is not None else load_hyperparams(
        algo, env_id, hyperparams_path)
    s = _settings(env_id, algo, hp, seed, timesteps, n_envs, normalize)
    run_dir = Path(out) / env_id.replace("/", "_") / f"{algo}_seed{seed}"
    run_dir.mkdir(parents=True, exist_ok=True)
    set_random_seed(seed)
    venv, eval_env = _envs(s, resume, echo)
    tb_dir, progress_bar = learner_logging(run_dir, progress_bar, echo)
    model = _model(s, venv, resume, tb_dir, verbose, echo)
    (run_dir / "config.json").write_text(json.dumps(s.config(resume), indent=2,
                                                    default=str) + "\n")
    model.learn(total_timesteps=s.timesteps,
                callback=_callbacks(s, eval_env, run_dir, eval_freq, eval_episodes, save_freq,
                                    verbose),
                progress_bar=progress_bar, reset_num_timesteps=not resume, tb_log_name=algo)
    final = run_dir / "final_model.zip"
    model.save(final)
    if s.normalize:
        venv.save(str(run_dir / "vecnormalize.pkl"))
    venv.close()
    eval_env.close()
    echo(f"saved {final}")
    return final


def main(argv: list[str] | None = None) -> Path:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("strains_v0", "conjugation_env/strains_v0"):
        from .train_strains import main as strains_main  # the PettingZoo env: shared policy

        return strains_main(argv[1:])
    p = argparse.ArgumentParser(prog="python -m training.train", description=__doc__.split("\n")[0])
    p.add_argument("env_id")
    p.add_argument("--algo", default="ppo", choices=["ppo", "dqn", "sac"])
    p.add_argument("--timesteps", type=int, default=None, help="default: the YAML's n_timesteps")
    p.add_argument("--n-envs", type=int, default=None, help="default: the YAML's n_envs")
    p.add_argument("--seed", type=int, default=0, help="training seed (< 5000, see the docs)")
    p.add_argument("--out", default="runs/training")
    p.add_argument("--resume", default=None, help="a model .zip to continue from")
    p.add_argument("--normalize", action=argparse.BooleanOptionalAction, default=None,
                   help="VecNormalize observations (default: the YAML's normalize)")
    p.add_argument("--hyperparams", default=None, help="another YAML file")
    p.add_argument("--eval-freq", type=int, default=2000)
    p.add_argument("--eval-episodes", type=int, default=5)
    p.add_argument("--save-freq", type=int, default=10_000)
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--torch-threads", type=int, default=1,
                   help="torch threads in the learner process (0: torch's default)")
    a = p.parse_args(argv)
    return train(a.env_id, a.algo, timesteps=a.timesteps, n_envs=a.n_envs, seed=a.seed,
                 out=a.out, resume=a.resume, normalize=a.normalize,
                 hyperparams_path=a.hyperparams, eval_freq=a.eval_freq,
                 eval_episodes=a.eval_episodes, save_freq=a.save_freq,
                 progress_bar=not a.no_progress,
                 torch_threads=a.torch_threads if a.torch_threads > 0 else None)


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
