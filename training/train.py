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

The progress bar counts the env steps SB3 really takes: it learns in whole
rollouts, so ``--timesteps`` is rounded up to a multiple of ``n_steps x n_envs``
(PPO) and the bar's total is that count (:mod:`training.progress`).

**Seed convention.**  Training uses env seeds below :data:`TRAIN_SEED_LIMIT`
(10 000): the training envs get ``seed + i`` (i < n_envs), all below
:data:`EVAL_CALLBACK_OFFSET` (5000), and the EvalCallback env ``seed + 5000``;
so ``--seed`` must satisfy ``0 <= seed <= 5000 - n_envs`` (4998 with the 2 envs
of the shipped YAML), which keeps every training seed below 10 000.  Held-out
evaluation (:mod:`training.evaluate`) uses env seeds from ``seed_base`` >=
10 000.  An env seed seeds the env's generator, which draws the simulator seed
of each episode (later resets continue the stream), so training and evaluation
episodes come from disjoint seeded streams; ``evaluate`` records each episode's ``sim_seed``.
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
from typing import Any, NoReturn

from conjugation_env.checks import integer, range_text
from conjugation_env.loader import load_mapping

__all__ = ["train", "load_hyperparams", "set_initial_action_probs", "main", "InputError",
           "TRAIN_SEED_LIMIT", "EVAL_CALLBACK_OFFSET", "HYPERPARAMS_DIR"]

TRAIN_SEED_LIMIT = 10_000
EVAL_CALLBACK_OFFSET = 5_000
HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
#: YAML keys that are not the algorithm's constructor kwargs.
_SCRIPT_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_kwargs",
                "initial_action_probs")


class InputError(ValueError):
    """A refused command-line argument, found before any training (a one-line message)."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse, with a refused argument raised as :class:`InputError` instead of
    printed under the usage text (the command lines print it in one line)."""

    def error(self, message: str) -> NoReturn:
        raise InputError(message)


def input_error(e: Exception) -> InputError:
    """``e`` (a ValueError, KeyError or OSError about an input) as an :class:`InputError`."""
    return InputError(e.args[0] if isinstance(e, KeyError) and e.args else str(e))


def run_script(main_fn: Callable[[list[str]], Any], prog: str) -> None:
    """``main_fn(sys.argv[1:])``, a refused argument printed as ``prog: error: ...``
    (exit status 2)."""
    try:
        main_fn(sys.argv[1:])
    except InputError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        sys.exit(2)


def check_env_id(env_id: str) -> None:
    """Refuse (ValueError) an env id that no Gymnasium registration knows."""
    import gymnasium

    import conjugation_env  # noqa: F401  (registers the ids)
    from conjugation_env.envs.registration import ENV_IDS, register_envs

    register_envs()
    if env_id not in gymnasium.registry:
        raise ValueError(f"env_id={env_id!r}: no such env (known: {', '.join(ENV_IDS)}; "
                         "strains_v0 for the PettingZoo env)")


def set_torch_threads(n: int | None) -> None:
    """torch's intra-op threads in this process (None: leave torch's default)."""
    if n is not None:
        import torch

        torch.set_num_threads(int(n))


def tensorboard_log(run_dir: Path, echo) -> str | None:
    """SB3's ``tensorboard_log``: ``run_dir/tb`` if tensorboard is installed, else
    None (and that said)."""
    if importlib.util.find_spec("tensorboard") is not None:
        return str(run_dir / "tb")
    echo("tensorboard is not installed: no TensorBoard logs (pip install tensorboard)")
    return None


def progress_callbacks(model: Any, timesteps: int, progress_bar: bool, echo) -> list[Any]:
    """``[StepsBar]`` with ``progress_bar`` (else ``[]``); says so when SB3's whole
    rollouts take more steps than ``timesteps``."""
    from .progress import StepsBar, planned_steps, rollout_steps

    steps = planned_steps(model, timesteps)
    if steps != timesteps:
        echo(f"timesteps {timesteps}: SB3 learns in whole rollouts of {rollout_steps(model)} "
             f"steps, so it takes {steps}")
    return [StepsBar(steps)] if progress_bar else []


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
    run_dir: Path
    resume: Path | None = None
    resume_stats: Path | None = None

    @property
    def eval_seed(self) -> int:
        """The EvalCallback env's seed."""
        return self.seed + EVAL_CALLBACK_OFFSET

    def config(self) -> dict[str, Any]:
        """What ``config.json`` records."""
        resume = self.resume
        return {"env_id": self.env_id, "algo": self.algo, "seed": self.seed,
                "n_envs": self.n_envs, "timesteps": self.timesteps,
                "normalize": self.normalize, "policy": self.policy,
                "env_kwargs": self.env_kwargs, "algo_kwargs": self.algo_kwargs,
                "eval_seed": self.eval_seed, "initial_action_probs": self.initial_action_probs,
                "resume": str(resume) if resume else None}


def _settings(env_id: str, algo: str, hp: dict[str, Any], seed: int, timesteps: int | None,
              n_envs: int | None, normalize: bool | None, out: str | Path,
              resume: str | Path | None) -> _Settings:
    """The settings of a run (arguments win over ``hp``); refuses (ValueError,
    FileNotFoundError) bad counts, seeds that reach the evaluation seeds, a missing
    ``resume`` file (or its VecNormalize statistics) and an output folder that
    cannot take the run's files."""
    from conjugation_env.cli import check_output_folder

    n_envs = integer("n_envs", n_envs if n_envs is not None else hp.get("n_envs", 1), lo=1,
                     integral_floats=True)
    timesteps = integer("timesteps", timesteps if timesteps is not None
                        else hp.get("n_timesteps", 100_000), lo=1, integral_floats=True)
    hi = EVAL_CALLBACK_OFFSET - n_envs
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= hi:
        raise ValueError(
            f"seed={seed!r}: expected {range_text('an integer', 0, hi)} with n_envs={n_envs} "
            f"(the training envs take seed + i for i < n_envs, below {EVAL_CALLBACK_OFFSET}; "
            f"the EvalCallback env seed + {EVAL_CALLBACK_OFFSET}; held-out evaluation seeds "
            f"start at {TRAIN_SEED_LIMIT})")
    normalize = bool(normalize if normalize is not None else hp.get("normalize", False))
    resume, stats = _resume_files(resume, normalize)
    run_dir = Path(out) / env_id.replace("/", "_") / f"{algo}_seed{seed}"
    check_output_folder(run_dir, ("final_model.zip", "config.json", "vecnormalize.pkl"),
                        error=ValueError)
    return _Settings(
        env_id=env_id, algo=algo, seed=seed, n_envs=n_envs, timesteps=timesteps,
        normalize=normalize, policy=hp.get("policy", "MultiInputPolicy"),
        env_kwargs=dict(hp.get("env_kwargs") or {}),
        algo_kwargs={k: v for k, v in hp.items() if k not in _SCRIPT_KEYS},
        initial_action_probs=hp.get("initial_action_probs"), run_dir=run_dir,
        resume=resume, resume_stats=stats)


def _resume_files(resume: str | Path | None, normalize: bool) -> tuple[Path | None,
                                                                      Path | None]:
    """``(model file, its VecNormalize statistics)`` to resume from (``(None, None)``
    without ``resume``; the statistics only with ``normalize``)."""
    from agents.sb3 import find_vecnormalize

    if not resume:
        return None, None
    resume = Path(resume)
    if not resume.is_file():
        raise FileNotFoundError(f"resume={str(resume)!r}: no such model file")
    if not normalize:
        return resume, None
    stats = find_vecnormalize(resume)
    if stats is None:
        raise FileNotFoundError(
            f"resume={str(resume)!r} with normalize: no VecNormalize statistics saved "
            "with it (vecnormalize.pkl beside it, or PREFIX_vecnormalize_N_steps.pkl "
            "beside a checkpoint); fresh statistics would not match the model")
    return resume, stats


def _envs(s: _Settings, echo: Callable[[str], Any]) -> tuple[Any, Any]:
    """The training envs (seeds ``seed + i``) and the EvalCallback env; with
    ``normalize`` wrapped in VecNormalize (statistics from ``resume``'s when resuming)."""
    from stable_baselines3.common.vec_env import VecNormalize

    venv = _vec_env(s.env_id, s.env_kwargs, s.n_envs, s.seed)
    eval_env = _vec_env(s.env_id, s.env_kwargs, 1, s.eval_seed)
    if s.normalize:
        if s.resume_stats is not None:
            echo(f"observation statistics from {s.resume_stats}")
            venv = VecNormalize.load(str(s.resume_stats), venv)  # pickle: trusted files only
        else:
            venv = VecNormalize(venv, norm_obs=True, norm_reward=False)
        eval_env = VecNormalize(eval_env, norm_obs=True, norm_reward=False, training=False)
    return venv, eval_env


def _model(s: _Settings, venv: Any, tb_dir: str | None, verbose: int,
           echo: Callable[[str], Any]) -> Any:
    """A new model (started at ``initial_action_probs`` if set), or the one resumed."""
    from agents.sb3 import algo_class

    cls = algo_class(s.algo)
    if s.resume:
        model = cls.load(s.resume, env=venv, device="cpu", tensorboard_log=tb_dir)
        echo(f"resuming from {s.resume} at {model.num_timesteps} steps")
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


def _prepare(env_id: str, algo: str = "ppo", *, timesteps: int | None = None,
            n_envs: int | None = None, seed: int = 0, out: str | Path = "runs/training",
            resume: str | Path | None = None, normalize: bool | None = None,
            hyperparams: dict[str, Any] | None = None,
            hyperparams_path: str | Path | None = None) -> _Settings:
    """The checked settings of a :func:`train` run, before anything is built: a bad
    argument raises ValueError, KeyError (no hyperparameters for ``env_id``) or
    FileNotFoundError, and the output folder is made."""
    from agents.sb3 import algo_class

    algo = algo.lower()
    algo_class(algo)
    check_env_id(env_id)
    hp = dict(hyperparams) if hyperparams is not None else load_hyperparams(
        algo, env_id, hyperparams_path)
    return _settings(env_id, algo, hp, seed, timesteps, n_envs, normalize, out, resume)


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
    ``timesteps`` is rounded up to whole rollouts (:mod:`training.progress`).
    Bad arguments are refused before anything is built (:func:`_prepare`).
    """
    s = _prepare(env_id, algo, timesteps=timesteps, n_envs=n_envs, seed=seed, out=out,
                resume=resume, normalize=normalize, hyperparams=hyperparams,
                hyperparams_path=hyperparams_path)
    return _learn(s, eval_freq=eval_freq, eval_episodes=eval_episodes, save_freq=save_freq,
                  progress_bar=progress_bar, verbose=verbose, torch_threads=torch_threads,
                  echo=echo)


def _learn(s: _Settings, *, eval_freq: int, eval_episodes: int, save_freq: int,
           progress_bar: bool, verbose: int, torch_threads: int | None, echo) -> Path:
    """Build, train and save the run ``s`` (:func:`train`)."""
    from stable_baselines3.common.utils import set_random_seed

    from conjugation_env.sim.io import atomic_write_text

    set_torch_threads(torch_threads)
    set_random_seed(s.seed)
    venv, eval_env = _envs(s, echo)
    tb_dir = tensorboard_log(s.run_dir, echo)
    model = _model(s, venv, tb_dir, verbose, echo)
    atomic_write_text(s.run_dir / "config.json",
                      json.dumps(s.config(), indent=2, default=str) + "\n")
    callbacks = _callbacks(s, eval_env, s.run_dir, eval_freq, eval_episodes, save_freq, verbose)
    model.learn(total_timesteps=s.timesteps,
                callback=callbacks + progress_callbacks(model, s.timesteps, progress_bar, echo),
                reset_num_timesteps=not s.resume, tb_log_name=s.algo)
    final = s.run_dir / "final_model.zip"
    model.save(final)
    if s.normalize:
        venv.save(str(s.run_dir / "vecnormalize.pkl"))
    venv.close()
    eval_env.close()
    echo(f"saved {final}")
    return final


def _parser(prog: str) -> ArgumentParser:
    p = ArgumentParser(prog=prog, description=__doc__.split("\n")[0])
    p.add_argument("env_id")
    p.add_argument("--algo", default="ppo", choices=["ppo", "dqn", "sac"])
    p.add_argument("--timesteps", type=int, default=None,
                   help="default: the YAML's n_timesteps; rounded up to whole rollouts")
    p.add_argument("--n-envs", type=int, default=None, help="default: the YAML's n_envs")
    p.add_argument("--seed", type=int, default=0,
                   help=f"training seed, 0 <= seed <= {EVAL_CALLBACK_OFFSET} - n_envs: the "
                   f"training envs take seed + i, the EvalCallback env seed + "
                   f"{EVAL_CALLBACK_OFFSET}, all below the held-out seeds (from "
                   f"{TRAIN_SEED_LIMIT})")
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
    return p


def main(argv: list[str] | None = None, prog: str = "python -m training.train") -> Path:
    """The command line (``prog`` names it in the help); a refused argument raises
    :class:`InputError` before anything is built."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("strains_v0", "conjugation_env/strains_v0"):
        from .train_strains import main as strains_main  # the PettingZoo env: shared policy

        return strains_main(argv[1:], prog=f"{prog} strains_v0")
    a = _parser(prog).parse_args(argv)
    try:
        for name in ("eval_freq", "eval_episodes", "save_freq"):
            integer(f"--{name.replace('_', '-')}", getattr(a, name), lo=1)
        s = _prepare(a.env_id, a.algo, timesteps=a.timesteps, n_envs=a.n_envs, seed=a.seed,
                    out=a.out, resume=a.resume, normalize=a.normalize,
                    hyperparams_path=a.hyperparams)
    except (ValueError, KeyError, OSError) as e:
        raise input_error(e) from None
    return _learn(s, eval_freq=a.eval_freq, eval_episodes=a.eval_episodes,
                  save_freq=a.save_freq, progress_bar=not a.no_progress, verbose=1,
                  torch_threads=a.torch_threads if a.torch_threads > 0 else None, echo=print)


if __name__ == "__main__":  # pragma: no cover
    run_script(main, "python -m training.train")
