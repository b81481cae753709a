"""Tune the open-loop baselines on training seeds; cache every candidate's scores.

::

    python -m training.tune conjugation_env/Mixing-v0 --seeds 15 --workers 1
    python -m training.tune conjugation_env/Flow-v0 --family constant
    python -m training.tune conjugation_env/Flow-v0 --family flow-schedule --out docs/training/tuned
    python -m training.tune strains_v0 --family effort --env-kwargs '{"reward_mode": "cooperative"}'

For one env id and env kwargs, every candidate protocol of the family
(:mod:`agents.tuning`: Mixing-v0 ``schedule``, the 22 decision times and
never; Flow-v0 ``constant`` or ``flow-schedule``; strains_v0 ``effort``) runs
one episode on each training seed ``seed_base + i``, i < ``seeds`` (default
0..14; every seed must stay below the held-out seeds, 10 000), through the
same episode loop as evaluation (:func:`training.evaluate.run_episodes`).  The
candidate with the highest mean return is the tuned protocol (without costs:
the highest mean final Y).  Scores go to ``<out>/<env>-<hash>.json`` (default
``out`` ``runs/tuned``; :func:`agents.tuning.cache_file`), written atomically
after every finished batch, so an interrupted run keeps what it measured and a
second run only runs what is missing; cached scores found in
:data:`agents.tuning.CACHE_DIRS` (``runs/tuned``, the committed
``docs/training/tuned``) are reused.  Cost: candidates x seeds episodes
(Mixing-v0: 23 x 15 = 345 episodes of about 1.3 s here; Flow-v0
``flow-schedule``: 46 x 15 = 690 of about 1.5 s).

``conjugation-env evaluate`` resolves ``tuned-schedule``, ``tuned-constant``,
``tuned-flow-schedule``, ``tuned-effort`` and ``tuned-action`` through :func:`ensure_choice`:
the cached choice, or a tuning run on the spot (it says so first).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from agents.tuning import (
    CACHE_DIRS,
    FAMILIES,
    TRAIN_SEEDS,
    Choice,
    best_of,
    cache_key,
    candidates,
    default_family,
    load_scores,
    save_scores,
)
from conjugation_env.parallel import run_tasks

__all__ = ["score", "tune", "ensure_choice", "probe_env", "main"]

Scores = dict[str, dict[str, list[float]]]


def probe_env(env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> Any:
    """An env of ``env_id`` (a Gymnasium id, or ``strains_v0``) built with ``env_kwargs``,
    to read its settings from (no episode is run; close it after)."""
    import gymnasium

    from conjugation_env.envs import ENV_IDS, make

    from .evaluate import STRAINS_IDS

    try:
        if env_id in STRAINS_IDS:
            from conjugation_env import strains_v0

            return strains_v0.parallel_env(**dict(env_kwargs or {}))
        return make(env_id, **dict(env_kwargs or {}))
    except gymnasium.error.Error as e:
        raise ValueError(f"env id {env_id!r}: {e}; expected one of {', '.join(ENV_IDS)}, "
                         "strains_v0") from None
    except TypeError as e:  # an unknown keyword argument
        raise ValueError(f"env_kwargs {dict(env_kwargs or {})}: {e}") from None


def _lookup_dirs(cache_dir: str | Path) -> list[Path]:
    return list(dict.fromkeys([Path(cache_dir), *CACHE_DIRS]))


def _progress(total: int, enabled: bool, desc: str) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, disable=not enabled, desc=desc, unit="episode", leave=False)


def score(env_id: str, names: Sequence[str], seeds: Sequence[int], *,
          env_kwargs: Mapping[str, Any] | None = None, workers: int = 1,
          cache_dir: str | Path = CACHE_DIRS[0], backend: str = "process",
          address: str | None = None, progress: bool = True, desc: str = "") -> Scores:
    """The scores (``final_Y`` and ``return`` per seed, in ``seeds`` order) of every
    agent name in ``names``: cached ones read, the others run (one task per name
    and batch of seeds, a progress bar labelled ``desc``) and cached in ``cache_dir``."""
    from .evaluate import episode_batches, run_episodes

    key = cache_key(env_id, env_kwargs, seeds)
    scores, _ = load_scores(key, _lookup_dirs(cache_dir))
    missing = [n for n in names if n not in scores]
    if not missing:
        return scores
    tasks = episode_batches(env_id, missing, seeds, dict(env_kwargs or {}), workers)
    parts: dict[str, dict[int, dict[str, Any]]] = {n: {} for n in missing}
    bar = _progress(len(missing) * len(seeds), progress, desc or f"tune {env_id}")
    try:
        for oc in run_tasks(run_episodes, tasks, backend=backend, workers=workers,
                            address=address):
            t = tasks[oc.index]
            if not oc.ok:
                raise RuntimeError(f"tune: {t['policy']!r} on seeds {t['seeds'][0]}.."
                                   f"{t['seeds'][-1]} failed: {oc.error}\n{oc.traceback}")
            parts[t["policy"]].update({r["seed"]: r for r in oc.value})
            bar.update(len(oc.value))
            complete = [n for n, rows in parts.items() if len(rows) == len(seeds)
                        and n not in scores]
            if complete:
                scores.update({n: _scores_of(parts[n], seeds) for n in complete})
                save_scores(cache_dir, key, scores)
    finally:
        bar.close()
    return scores


def _scores_of(rows: Mapping[int, Mapping[str, Any]], seeds: Sequence[int]
               ) -> dict[str, list[float]]:
    return {"final_Y": [float(rows[int(s)]["final_Y"]) for s in seeds],
            "return": [float(rows[int(s)]["return"]) for s in seeds]}


def _training_seeds(seeds: Sequence[int]) -> list[int]:
    """``seeds`` as a list, or ValueError unless they are distinct training seeds."""
    from .evaluate import EVAL_SEED_BASE

    seeds = [int(s) for s in seeds]
    if (not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0
            or max(seeds) >= EVAL_SEED_BASE):
        shown = f"{seeds[0]}..{seeds[-1]}" if seeds else "none"
        raise ValueError(f"tuning seeds {shown}: expected distinct training seeds in "
                         f"[0, {EVAL_SEED_BASE - 1}] (held-out seeds start at {EVAL_SEED_BASE})")
    return seeds


def tune(env_id: str, family: str | None = None, *, env_kwargs: Mapping[str, Any] | None = None,
         seeds: Sequence[int] = TRAIN_SEEDS, workers: int = 1,
         cache_dir: str | Path = CACHE_DIRS[0], backend: str = "process",
         address: str | None = None, progress: bool = True) -> Choice:
    """The tuned protocol of ``family`` (default: the env's, :func:`agents.tuning.default_family`)
    on the training ``seeds``: every candidate scored (:func:`score`), the best
    mean return chosen, and the choice written into the cache file too."""
    seeds = _training_seeds(seeds)
    env = probe_env(env_id, env_kwargs)
    try:
        family = family or default_family(env_id, env)
        if family is None:
            raise ValueError(f"{env_id}: no tuning family fits this env's action mode; pass "
                             f"one of {', '.join(FAMILIES)}")
        names = candidates(env, family)
    finally:
        env.close()
    scores = score(env_id, names, seeds, env_kwargs=env_kwargs, workers=workers,
                   cache_dir=cache_dir, backend=backend, address=address, progress=progress)
    name, ret, y = best_of(scores, names)
    key = cache_key(env_id, env_kwargs, seeds)
    path = save_scores(cache_dir, key, scores, {family: Choice(family, name, ret, y,
                                                               tuple(seeds), len(names))})
    return Choice(family, name, ret, y, tuple(seeds), len(names), str(path))


def ensure_choice(env_id: str, family: str, *, env_kwargs: Mapping[str, Any] | None = None,
                  seeds: Sequence[int] = TRAIN_SEEDS, workers: int = 1,
                  cache_dir: str | Path = CACHE_DIRS[0], backend: str = "process",
                  address: str | None = None,
                  echo: Callable[[str], Any] | None = print) -> Choice:
    """The cached choice of ``family``, or (saying so through ``echo``) a tuning run."""
    from agents.tuning import cached_choice

    seeds = _training_seeds(seeds)
    env = probe_env(env_id, env_kwargs)
    try:
        choice = cached_choice(env_id, env_kwargs, env, family, seeds, _lookup_dirs(cache_dir))
        n = len(candidates(env, family))
    finally:
        env.close()
    if choice is not None:
        return choice
    if echo is not None:
        echo(f"tuning {family} for {env_id} on training seeds {seeds[0]}..{seeds[-1]}: no cached "
             f"choice in {', '.join(map(str, _lookup_dirs(cache_dir)))}; up to {n} candidates "
             f"x {len(seeds)} episodes (python -m training.tune caches it ahead)")
    return tune(env_id, family, env_kwargs=env_kwargs, seeds=seeds, workers=workers,
                cache_dir=cache_dir, backend=backend, address=address, progress=echo is not None)


def main(argv: Sequence[str] | None = None, prog: str = "python -m training.tune") -> int:
    """The command line (see the module docstring)."""
    ap = argparse.ArgumentParser(prog=prog,
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("env_id", help="a Gymnasium id (conjugation_env/Mixing-v0) or strains_v0")
    ap.add_argument("--family", choices=list(FAMILIES), default=None,
                    help="candidate set (default: schedule for Mixing-v0, flow-schedule for "
                         "Flow-v0, effort for strains_v0)")
    ap.add_argument("--seeds", type=int, default=len(TRAIN_SEEDS),
                    help="training seeds per candidate (default %(default)s)")
    ap.add_argument("--seed-base", type=int, default=0, help="first seed (default 0)")
    ap.add_argument("--env-kwargs", default="{}", help="JSON dict of env kwargs")
    ap.add_argument("--workers", type=int, default=1, help="batches at a time (default 1)")
    ap.add_argument("--out", type=Path, default=CACHE_DIRS[0],
                    help="cache directory (default %(default)s)")
    args = ap.parse_args(argv)
    try:
        env_kwargs = json.loads(args.env_kwargs)
        if not isinstance(env_kwargs, dict):
            raise ValueError(f"--env-kwargs {args.env_kwargs!r}: expected a JSON object")
        if args.seeds < 1 or args.workers < 1:
            raise ValueError(f"--seeds {args.seeds} --workers {args.workers}: expected "
                             "integers >= 1")
        seeds = range(args.seed_base, args.seed_base + args.seeds)
        choice = tune(args.env_id, args.family, env_kwargs=env_kwargs, seeds=seeds,
                      workers=args.workers, cache_dir=args.out)
    except ValueError as e:  # json.JSONDecodeError is one
        ap.exit(2, f"error: {e}\n")
    print(f"{args.env_id}: {choice.describe()}: mean return {choice.mean_return:.4f}, "
          f"mean final Y {choice.mean_final_Y:.4f} -> {choice.file}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
