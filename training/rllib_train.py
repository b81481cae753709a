"""Train a PPO policy with RLlib (Ray), locally or on a Ray cluster.

::

    python -m training.rllib_train conjugation_env/Mixing-v0 --timesteps 20000 \\
        --env-runners 2 --seed 0 --out runs/training
    conjugation-env train conjugation_env/Mixing-v0 --algo ppo --backend rllib ...  # the same
    conjugation-env train strains_v0 --backend rllib ...   # PettingZoo, parameter sharing
    ... --address auto          # on a running Ray cluster (ray start --head)

Envs: the Gymnasium ids (``conjugation_env/Mixing-v0``, ``Flow-v0``,
``Conjugation-v0``), made by :func:`conjugation_env.envs.make`, and
``strains_v0`` (the PettingZoo parallel env) through RLlib's
``ParallelPettingZooEnv`` wrapper, every strain agent mapped to one shared
policy (module ``shared``; all agents have the same spaces).  Observations are
the envs' flat ``Box`` (``flat_obs=True`` unless ``env_kwargs`` says
otherwise): RLlib's default PPO model is an MLP over a flat vector.

Hyperparameters: ``training/hyperparams/rllib_ppo.yml`` keyed by env id
(``env_kwargs``, ``model`` (``fcnet_hiddens``), ``timesteps`` and PPO's
``training()`` arguments: ``lr``, ``gamma``, ``train_batch_size_per_learner``,
``minibatch_size``, ``num_epochs``, ...).  Command-line values win.

Outputs under ``OUT/<env>/rllib_ppo_seed<S>/``: ``checkpoint/`` (the final
RLlib checkpoint, ``Algorithm.save_to_path``; also written every
``--checkpoint-every`` iterations), ``progress.csv`` (per iteration: env
steps, episodes, mean episode return and length, seconds) and
``config.json`` (env id, env kwargs, module id, hyperparameters).  Evaluate
with ``conjugation-env evaluate ENV --policies untouched,rllib:OUT/.../checkpoint
--env-kwargs '{"flat_obs": true}'`` (the env kwargs used in training).

Seeds: ``--seed S`` seeds RLlib (``debugging(seed=S)``), which seeds each env
runner's envs from S and the runner's index: small numbers, below the
held-out evaluation seeds (10 000 and up) for any S below 5 000.

RLlib checkpoints contain pickles: load only checkpoints from a trusted source.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import time
from pathlib import Path
from typing import Any

from conjugation_env.loader import load_mapping

from .train import ArgumentParser, input_error, run_script

__all__ = ["train_rllib", "make_rllib_env", "main", "HYPERPARAMS_PATH", "STRAINS_ID",
           "SHARED_MODULE"]

HYPERPARAMS_PATH = Path(__file__).parent / "hyperparams" / "rllib_ppo.yml"
STRAINS_ID = "strains_v0"
#: The one module every strains_v0 agent maps to (parameter sharing).
SHARED_MODULE = "shared"
#: Keys of the YAML that are not PPOConfig.training() arguments.
_SCRIPT_KEYS = ("env_kwargs", "model", "timesteps", "env_runners")
_MAX_SEED = 5_000


def _import_rllib():
    try:
        import ray
        from ray.rllib.algorithms.ppo import PPOConfig
    except ImportError as e:
        raise SystemExit("RLlib training needs ray[rllib]: pip install 'conjugation_env[rllib]' "
                         f"({e})") from None
    return ray, PPOConfig


def _env_name(env_id: str) -> str:
    return "conjugation_env_rllib_" + env_id.replace("/", "_")


def make_rllib_env(env_id: str, env_kwargs: dict[str, Any]):
    """The env as RLlib gets it: a Gymnasium env, or ``strains_v0`` wrapped in
    ``ParallelPettingZooEnv``."""
    import conjugation_env  # noqa: F401  (registers the ids)

    if env_id == STRAINS_ID:
        from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

        from conjugation_env import strains_v0

        return ParallelPettingZooEnv(strains_v0.parallel_env(**env_kwargs))
    from conjugation_env.envs import make

    return make(env_id, **env_kwargs)


def _creator(env_id: str):
    def create(config: Any):
        return make_rllib_env(env_id, dict(config))

    return create


def _shared_policy(agent_id: Any, *args: Any, **kwargs: Any) -> str:
    return SHARED_MODULE


def load_rllib_hyperparams(env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """The YAML entry for ``env_id`` (``{}`` if the file has none)."""
    table = load_mapping(Path(path) if path else HYPERPARAMS_PATH, "hyperparameter file")
    return dict(table.get(env_id) or {})


def _metric(result: dict[str, Any], *names: str) -> Any:
    """The first of ``names`` in ``result`` or ``result["env_runners"]`` (None if absent)."""
    for where in (result.get("env_runners") or {}, result):
        for n in names:
            if n in where:
                v = where[n]
                return float(v) if isinstance(v, (int, float)) else v
    return None


def _init_ray(ray: Any, address: str | None, num_cpus: int | None, runners: int) -> bool:
    """Start Ray unless it is running: on the cluster at ``address``, else locally with
    ``num_cpus`` CPUs (default ``runners + 1``).  Whether this call started it."""
    if ray.is_initialized():
        return False
    init = {"include_dashboard": False, "logging_level": "WARNING"}
    if address:
        ray.init(address=address, **init)
    else:
        ray.init(num_cpus=num_cpus or runners + 1, **init)
    return True


def _ppo_config(ppo_config: Any, env_id: str, env_config: dict[str, Any], runners: int,
                train_kw: dict[str, Any], model: dict[str, Any], seed: int
                ) -> tuple[Any, str]:
    """The PPO config of ``env_id`` (registered with Ray under :func:`_env_name`) and the
    id of the module it trains (``strains_v0``: every agent mapped to one shared module)."""
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.tune.registry import register_env

    name = _env_name(env_id)
    register_env(name, _creator(env_id))
    config = (ppo_config()
              .environment(name, env_config=env_config)
              .env_runners(num_env_runners=runners, num_envs_per_env_runner=1)
              .training(**train_kw)
              .rl_module(model_config=DefaultModelConfig(**model))
              .debugging(seed=seed))
    if env_id != STRAINS_ID:
        return config, "default_policy"
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    config = (config.multi_agent(policies={SHARED_MODULE}, policy_mapping_fn=_shared_policy)
              .rl_module(rl_module_spec=MultiRLModuleSpec(
                  rl_module_specs={SHARED_MODULE: RLModuleSpec()})))
    return config, SHARED_MODULE


def _train_iterations(algo: Any, run_dir: Path, ckpt_dir: Path, *, timesteps: int,
                      iterations: int | None, checkpoint_every: int, echo) -> None:
    """Train until ``timesteps`` env steps (or ``iterations`` iterations), writing
    ``progress.csv`` after each iteration, a checkpoint every ``checkpoint_every``
    iterations and one at the end."""
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    it = 0
    steps = 0.0
    while (iterations is not None and it < iterations) or (
            iterations is None and steps < timesteps):
        result = algo.train()
        it += 1
        steps = _metric(result, "num_env_steps_sampled_lifetime") or steps
        row = {"iteration": it, "env_steps": steps,
               "episodes": _metric(result, "num_episodes_lifetime"),
               "episode_return_mean": _metric(result, "episode_return_mean"),
               "episode_len_mean": _metric(result, "episode_len_mean"),
               "seconds": round(time.perf_counter() - t0, 2)}
        rows.append(row)
        echo(f"iteration {it}: {steps:.0f} env steps, mean return "
             f"{row['episode_return_mean']}")
        _write_progress(run_dir / "progress.csv", rows)
        if checkpoint_every and it % checkpoint_every == 0:
            algo.save_to_path(str(ckpt_dir.resolve()))
    algo.save_to_path(str(ckpt_dir.resolve()))


def train_rllib(env_id: str, *, timesteps: int | None = None, iterations: int | None = None,
                env_runners: int | None = None, seed: int = 0,
                out: str | Path = "runs/training", env_kwargs: dict[str, Any] | None = None,
                hyperparams: dict[str, Any] | None = None,
                hyperparams_path: str | Path | None = None, address: str | None = None,
                num_cpus: int | None = None, checkpoint_every: int = 10,
                resume: str | Path | None = None, echo=print) -> Path:
    """Train PPO with RLlib until ``timesteps`` env steps (or ``iterations`` training
    iterations) and save a checkpoint; return the checkpoint folder.

    ``hyperparams`` replaces the YAML entry when given (tests use it);
    ``env_kwargs`` update its ``env_kwargs``.  ``address``: a Ray cluster
    (default: a local Ray instance with ``num_cpus`` CPUs, default env runners
    + 1).  ``env_runners``: remote sampling workers (0: sample in this process).
    """
    ray, PPOConfig = _import_rllib()
    from conjugation_env.sim.io import atomic_write_text

    _check_seed(seed)
    hp = dict(hyperparams) if hyperparams is not None else load_rllib_hyperparams(
        env_id, hyperparams_path)
    kw = {"flat_obs": True, **(hp.get("env_kwargs") or {}), **(env_kwargs or {})}
    runners = int(env_runners if env_runners is not None else hp.get("env_runners", 1))
    timesteps = int(timesteps if timesteps is not None else hp.get("timesteps", 20_000))
    model = dict(hp.get("model") or {})
    train_kw = {k: v for k, v in hp.items() if k not in _SCRIPT_KEYS}

    run_dir = Path(out) / env_id.replace("/", "_") / f"rllib_ppo_seed{seed}"
    run_dir.mkdir(parents=True, exist_ok=True)
    ckpt_dir = run_dir / "checkpoint"
    started = _init_ray(ray, address, num_cpus, runners)
    try:
        config, module_id = _ppo_config(PPOConfig, env_id, kw, runners, train_kw, model, seed)
        algo = config.build_algo()
        if resume:
            algo.restore_from_path(str(Path(resume).resolve()))
            echo(f"resumed from {resume}")
        cfg_out = {"env_id": env_id, "backend": "rllib", "algo": "ppo", "seed": seed,
                   "env_kwargs": kw, "module_id": module_id, "env_runners": runners,
                   "timesteps": timesteps, "iterations": iterations, "model": model,
                   "training": train_kw, "resume": str(resume) if resume else None,
                   "ray_version": ray.__version__}
        atomic_write_text(run_dir / "config.json", json.dumps(cfg_out, indent=2,
                                                               default=str) + "\n")
        _train_iterations(algo, run_dir, ckpt_dir, timesteps=timesteps, iterations=iterations,
                          checkpoint_every=checkpoint_every, echo=echo)
        algo.stop()
    finally:
        if started:
            ray.shutdown()
    echo(f"saved {ckpt_dir}")
    return ckpt_dir


def _check_seed(seed: int) -> None:
    """Refuse (ValueError) a seed whose env runners' seeds could reach the held-out ones."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < _MAX_SEED:
        raise ValueError(f"seed={seed!r}: expected an integer in [0, {_MAX_SEED - 1}] "
                         "(held-out evaluation seeds start at 10000)")


def _write_progress(path: Path, rows: list[dict[str, Any]]) -> None:
    from conjugation_env.sim.io import atomic_write_text

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
    atomic_write_text(path, buf.getvalue())


def main(argv: list[str] | None = None, prog: str = "python -m training.rllib_train") -> Path:
    """The command line (``prog`` names it in the help); a refused argument raises
    :class:`training.train.InputError` before Ray starts."""
    p = ArgumentParser(prog=prog, description=__doc__.split("\n")[0])
    p.add_argument("env_id", help="a Gymnasium id (conjugation_env/Mixing-v0...) or strains_v0")
    p.add_argument("--algo", default="ppo", choices=["ppo"])
    p.add_argument("--backend", default="rllib", choices=["rllib"],
                   help=argparse.SUPPRESS)
    p.add_argument("--timesteps", type=int, default=None, help="default: the YAML's timesteps")
    p.add_argument("--iterations", type=int, default=None,
                   help="stop after this many training iterations instead")
    p.add_argument("--env-runners", type=int, default=None,
                   help="remote sampling workers (default: the YAML's, else 1)")
    p.add_argument("--seed", type=int, default=0,
                   help=f"0 <= seed < {_MAX_SEED} (the env runners' seeds stay below the "
                   "held-out seeds, from 10000)")
    p.add_argument("--out", default="runs/training")
    p.add_argument("--env-kwargs", default="{}", help="JSON dict of env kwargs")
    p.add_argument("--hyperparams", default=None, help="another YAML file")
    p.add_argument("--address", default=None, help="Ray cluster address (default: local)")
    p.add_argument("--num-cpus", type=int, default=None,
                   help="CPUs of the local Ray instance (default: env runners + 1)")
    p.add_argument("--checkpoint-every", type=int, default=10, help="iterations")
    p.add_argument("--resume", default=None, help="a checkpoint folder to continue from")
    a = p.parse_args(argv)
    try:
        try:
            env_kwargs = json.loads(a.env_kwargs)
        except json.JSONDecodeError as e:
            raise ValueError(f"--env-kwargs {a.env_kwargs!r}: not JSON ({e})") from None
        if not isinstance(env_kwargs, dict):
            raise ValueError(f"--env-kwargs {a.env_kwargs!r}: expected a JSON object")
        _check_seed(a.seed)
        hp = load_rllib_hyperparams(a.env_id, a.hyperparams)
    except ValueError as e:
        raise input_error(e) from None
    return train_rllib(a.env_id, timesteps=a.timesteps, iterations=a.iterations,
                       env_runners=a.env_runners, seed=a.seed, out=a.out,
                       env_kwargs=env_kwargs, hyperparams=hp,
                       address=a.address, num_cpus=a.num_cpus,
                       checkpoint_every=a.checkpoint_every, resume=a.resume)


if __name__ == "__main__":  # pragma: no cover
    run_script(main, "python -m training.rllib_train")
