"""The ``conjugation-env train`` and ``conjugation-env evaluate`` sub-commands.

:mod:`conjugation_env.cli` does not import them: ``pyproject.toml`` declares
them as entry points of the group ``conjugation_env.commands``, and the
command line imports this module only when one of them is invoked.  The
training and evaluation code (and with it torch, SB3, gymnasium) is imported
inside the commands, so loading this module is cheap.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import click

from conjugation_env.cli import backend_options, check_output_folder

__all__ = ["train", "evaluate", "tune"]

#: Optional dependencies whose absence is reported in one line.
_OPTIONAL = ("gymnasium", "pettingzoo", "supersuit", "stable_baselines3", "torch")


@contextlib.contextmanager
def _needs_extras(command: str) -> Iterator[None]:
    """A missing optional dependency as a one-line error naming the extra that has it."""
    try:
        yield
    except ModuleNotFoundError as e:
        if (e.name or "").split(".")[0] not in _OPTIONAL:
            raise
        raise click.ClickException(f"{command} needs {e.name}, which is not installed: "
                                   "pip install 'conjugation_env[train]'") from None


@click.command(context_settings={"ignore_unknown_options": True, "allow_extra_args": True,
                                 "help_option_names": []})
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def train(args: tuple[str, ...]) -> None:
    """Train a policy: ENV_ID --algo ppo|dqn|sac [...] with SB3 (conjugation-env train -h),
    or ENV_ID --algo ppo --backend rllib [...] with RLlib (... --backend rllib -h)."""
    argv, backend = list(args), "sb3"
    for i, a in enumerate(argv):
        if a == "--backend" and i + 1 < len(argv):
            backend = argv[i + 1]
            del argv[i:i + 2]
            break
        if a.startswith("--backend="):
            backend = a.split("=", 1)[1]
            del argv[i]
            break
    from .train import InputError

    if backend not in ("sb3", "rllib"):
        raise click.ClickException(f"--backend {backend!r}: expected sb3 (default) or rllib")
    try:
        if backend == "rllib":
            from .rllib_train import main as rllib_main

            rllib_main(argv, prog="conjugation-env train --backend rllib")
        else:
            from .train import main as train_main

            with _needs_extras("train"):
                train_main(argv, prog="conjugation-env train")
    except InputError as e:
        raise click.ClickException(str(e)) from None


def split_names(text: str) -> list[str]:
    """Comma-separated agent names; a number after a comma continues the name before it,
    so that names with number lists stay whole (``flow-schedule:0,340,150``,
    ``constant-effort:2,0``): ``"untouched,constant-effort:2,0"`` -> ``["untouched",
    "constant-effort:2,0"]``."""
    names: list[str] = []
    for token in (t.strip() for t in text.split(",")):
        if not token:
            continue
        try:
            float(token)
        except ValueError:
            names.append(token)
            continue
        if names and ":" in names[-1]:
            names[-1] += "," + token
        else:
            names.append(token)  # a bare number: the agent registry refuses it by name
    return names


@click.command()
@click.argument("env_id")
@click.option("--policies", default="untouched,schedule,heuristic,random", show_default=True,
              help="Comma-separated agent names (ppo:PATH for a trained model, ppo-median:PATH "
                   "to mix at the median of its sampled mixing time; trusted files; "
                   "a name's own number list stays whole: flow-schedule:0,340,150).")
@click.option("--episodes", type=click.IntRange(min=1), default=15, show_default=True)
@click.option("--seed-base", type=click.IntRange(min=0), default=10_000, show_default=True,
              help="First held-out env seed (training uses seeds < 10000).")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path),
              default=Path("runs/evaluation"), show_default=True)
@click.option("--env-kwargs", default="{}", show_default=True, help="JSON dict of env kwargs.")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Episode batches at a time (results do not depend on it).")
@click.option("--references", default="default", show_default=True,
              help="Comma-separated baselines every policy is compared with, paired by seed "
                   "(e.g. untouched,schedule or untouched,constant:0); 'default': untouched, "
                   "the paper's protocol and the env's tuned baselines.")
@backend_options
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="Show a progress bar (episodes done, per policy).")
def evaluate(env_id: str, policies: str, episodes: int, seed_base: int, out: Path,
             env_kwargs: str, workers: int, references: str, backend: str,
             address: str | None, progress: bool) -> None:
    """Run policies on the same held-out seeds; write episodes, summary and paired tables, chart."""
    from conjugation_env.parallel import BackendError

    from .evaluate import OUTPUT_FILES
    from .evaluate import evaluate as run_evaluation

    names, refs = split_names(policies), split_names(references)
    kwargs = _env_kwargs(env_kwargs)
    try:
        with _needs_extras("evaluate"):
            _check_policies(env_id, kwargs, names, refs)
            check_output_folder(out, OUTPUT_FILES)
            run_evaluation(env_id, names, episodes=episodes, seed_base=seed_base, out=out,
                           env_kwargs=kwargs, workers=workers, references=refs,
                           backend=backend, address=address, echo=click.echo,
                           progress=progress)
    except BackendError as e:
        raise click.ClickException(str(e)) from None


def _env_kwargs(text: str) -> dict[str, Any]:
    """The ``--env-kwargs`` JSON object (a usage error if it is not one)."""
    try:
        kwargs = json.loads(text)
    except json.JSONDecodeError as e:
        raise click.BadParameter(f"{text!r} is not JSON ({e})", param_hint="--env-kwargs"
                                 ) from None
    if not isinstance(kwargs, dict):
        raise click.BadParameter(f"{text!r}: expected a JSON object, e.g. "
                                 '\'{"flat_obs": true}\'', param_hint="--env-kwargs")
    return kwargs


def _check_policies(env_id: str, env_kwargs: dict[str, Any], names: list[str],
                    refs: list[str]) -> None:
    """Make the env and every policy once, before any episode, so that an unknown env
    id, a refused env kwarg, an unknown policy name or a missing model file is a
    one-line error (the episodes themselves run in workers, which report tracebacks)."""
    import gymnasium

    import conjugation_env  # noqa: F401  (registers the ids)
    from conjugation_env.envs.registration import ENV_IDS

    from .evaluate import REFERENCE, STRAINS_IDS, check_policy, episodes_for

    if env_id not in STRAINS_IDS and env_id not in gymnasium.registry:
        raise click.ClickException(f"ENV_ID {env_id!r}: no such env (known: "
                                   f"{', '.join([*ENV_IDS, STRAINS_IDS[0]])})")
    try:
        episodes_for(env_id, REFERENCE, env_kwargs).close()
    except (ValueError, TypeError, gymnasium.error.Error) as e:
        raise click.ClickException(f"{env_id} with --env-kwargs {json.dumps(env_kwargs)}: "
                                   f"{e}") from None
    for name in dict.fromkeys([*refs, *names]):
        option = "--policies" if name in names else "--references"
        try:
            check_policy(env_id, name, env_kwargs)
        except FileNotFoundError:
            path = name.partition(":")[2]
            also = "" if path.endswith(".zip") else f" (nor {path}.zip)"
            raise click.ClickException(f"{option} {name}: no model file {path}{also}"
                                       ) from None
        except (ValueError, TypeError, gymnasium.error.Error) as e:
            raise click.ClickException(f"{option} {name}: {e}") from None


@click.command(context_settings={"ignore_unknown_options": True, "allow_extra_args": True,
                                 "help_option_names": []})
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def tune(args: tuple[str, ...]) -> None:
    """Choose the tuned open-loop baselines on training seeds: ENV_ID [--family F]
    [--seeds N] [...] (conjugation-env tune -h)."""
    from .tune import main as tune_main

    with _needs_extras("tune"):
        code = tune_main(list(args), prog="conjugation-env tune")
    if code:
        raise SystemExit(code)
