"""Tuned open-loop baselines: candidate protocols, their scores on training seeds, the cache.

A learned policy should beat the best *simple* protocol, not only the paper's.
For an env (id and kwargs) a **family** is a small set of open-loop protocols,
each an :func:`agents.make_agent` (or :func:`agents.strains.make_strain_agent`)
name; the **tuned** baseline of a family is its candidate with the highest
mean return on the *training* seeds (default 0-14, all below evaluation's
held-out seeds >= 10 000).  Without costs (``mix_cost``, ``flow_cost`` 0) the
return is Y(end) - Y(start), and Y(start) is the same for every candidate on a
seed, so this is also the best mean final Y; with costs it is the env's own
objective.  Ties go to the earlier candidate.

=================== =============== ====================================================
family              tuned agent     candidates
=================== =============== ====================================================
``schedule``        tuned-schedule  ``schedule:M`` for every decision time M (one mix,
                                    at decision k), and ``untouched`` (never mix);
                                    action mode ``"mix"`` (Mixing-v0: 23)
``constant``        tuned-constant  ``constant:U`` for U on 9 even steps 0..max_flow,
                                    and the nominal flow (Flow-v0: 10)
``flow-schedule``   tuned-flow-     the ``constant`` candidates, and every
                    schedule        ``flow-schedule:U0,T,U1`` (two pieces) with U0 != U1
                                    from 4 even levels 0..max_flow and T at 1/4, 1/2,
                                    3/4 of the decisions (Flow-v0: 10 + 36 = 46)
``effort``          tuned-effort    ``constant-effort:E`` (strains_v0: every strain at
                                    effort E, growth 1) for E on 5 even steps
                                    0..max_effort
``action``          tuned-action    the ``effort`` candidates, and ``constant-action:E,G``
                                    (every strain at effort E, growth modulation G) for
                                    the same E and G in 0.25, 0.5, 0.75 (strains_v0: 20):
                                    the growth modulation is the agents' other lever
=================== =============== ====================================================

The **oracle** of a family (:mod:`training.evaluate`) is, per held-out seed, the
best of the same candidates on that seed: an upper bound on what any choice
among them could reach, not a policy.

**Cache.**  The scores (per candidate, per seed: final Y and return) live in
one JSON file per (env id, env kwargs, seeds, package version),
``<dir>/<env>-<hash>.json`` (:func:`cache_file`), written atomically; a family's
choice is read from the scores, so families that share candidates share runs
(``flow-schedule`` reuses ``constant``).  Env kwargs that only change the
observation or the bookkeeping (:data:`OUTCOME_FREE_KWARGS`: ``flat_obs``,
``grid_shape``, ``image_obs``, ``grid_obs``, rendering, timing, the reset cache's
size) are left out of the key: an open-loop protocol never reads the observation.
Lookups search ``cache_dirs`` (default :data:`CACHE_DIRS`: ``runs/tuned``
under the working directory, then the committed ``docs/training/tuned``).  The
files are plain JSON, checked field by field on reading (never pickled).
:mod:`training.tune` fills them (``python -m training.tune ENV_ID``); this
module only enumerates and reads, so that ``agents`` runs no episodes.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from conjugation_env.sim.io import atomic_write_text

__all__ = ["FAMILIES", "TUNED_AGENTS", "STRAIN_FAMILIES", "TRAIN_SEEDS", "CACHE_DIRS",
           "OUTCOME_FREE_KWARGS", "Choice", "candidates", "default_family", "cache_key",
           "env_defaults",
           "cache_file", "load_scores", "save_scores", "best_of", "cached_choice", "tuned_agent"]

#: Family -> what its candidates are (one line).
FAMILIES = {
    "schedule": "one mix at a decision time, or never (action mode 'mix')",
    "constant": "one constant flow, 0..max_flow (a flow-controlling env)",
    "flow-schedule": "constant flows and two-piece flow schedules (a flow-controlling env)",
    "effort": "every strain at one constant effort, growth 1 (strains_v0)",
    "action": "every strain at one constant effort and growth modulation (strains_v0)",
}
#: Tuned agent name -> its family.
TUNED_AGENTS = {"tuned-schedule": "schedule", "tuned-constant": "constant",
                "tuned-flow-schedule": "flow-schedule", "tuned-effort": "effort",
                "tuned-action": "action"}
#: The families of strains_v0 (their policies are strain agents).
STRAIN_FAMILIES = frozenset({"effort", "action"})
#: The default training seeds of the tuning (disjoint from the held-out seeds >= 10 000).
TRAIN_SEEDS = tuple(range(15))
#: Where cached scores are looked up, in order (the first is where training.tune writes).
CACHE_DIRS = (Path("runs/tuned"), Path(__file__).resolve().parents[1] / "docs/training/tuned")
#: Env kwargs that change no outcome of an open-loop protocol (left out of the cache key).
OUTCOME_FREE_KWARGS = frozenset({"flat_obs", "grid_shape", "image_obs", "grid_obs",
                                 "render_mode", "render_width", "timing_info", "cache_size",
                                 "disable_env_checker", "max_episode_steps"})
#: Grid sizes of the families (see the module docstring).
CONSTANT_STEPS, SCHEDULE_LEVELS, SWITCH_FRACTIONS, EFFORT_STEPS = 9, 4, (0.25, 0.5, 0.75), 5
#: Growth modulations of the ``action`` family besides the model's 1.
GROWTH_LEVELS = (0.25, 0.5, 0.75)
FORMAT, FORMAT_VERSION = "conjugation_env.tuning", 1


@dataclass(frozen=True)
class Choice:
    """A family's tuned protocol: its agent name, and its means on the seeds it was
    chosen on (return and final Y, units of Y), out of ``n_candidates``."""

    family: str
    protocol: str
    mean_return: float
    mean_final_Y: float
    seeds: tuple[int, ...]
    n_candidates: int
    file: str = ""

    def describe(self) -> str:
        """One line, e.g. ``schedule:220 (best of 23 on training seeds 0..14)``."""
        s = self.seeds
        return (f"{self.protocol} (best mean return of {self.n_candidates} {self.family} "
                f"protocols on training seeds {s[0]}..{s[-1]})")


def _g(x: float) -> str:
    return f"{float(x):g}"


def _decision_minutes(base: Any) -> list[float]:
    """The simulated minutes of every decision of an env's episode."""
    return [base.start_minutes + k * base.decision_minutes for k in range(base.n_decisions)]


def _constant_flows(base: Any) -> list[float]:
    has_flow = "flow" in base.scene.effects
    nominal = float(base.params.flow_strength) if has_flow else 0.0
    grid = np.linspace(0.0, float(base.max_flow), CONSTANT_STEPS).tolist()
    return sorted(set(grid) | ({nominal} if nominal <= base.max_flow else set()))


def candidates(env: Any, family: str) -> list[str]:
    """The agent names of ``family`` for ``env`` (a conjugation_env Gymnasium env, or
    the strains_v0 parallel env for ``effort``), in a fixed order."""
    if family not in FAMILIES:
        raise ValueError(f"family={family!r}: expected one of {', '.join(FAMILIES)}")
    base = getattr(env, "unwrapped", env)
    if family in STRAIN_FAMILIES:
        if not hasattr(base, "max_effort"):
            raise ValueError(f"family={family!r} needs the strains_v0 env (one agent per "
                             "strain)")
        efforts = np.linspace(0.0, float(base.max_effort), EFFORT_STEPS)
        out = [f"constant-effort:{_g(e)}" for e in efforts]
        if family == "action":
            out += [f"constant-action:{_g(e)},{_g(g)}" for g in GROWTH_LEVELS for e in efforts]
        return out
    mode = getattr(base, "action_mode", None)
    if family == "schedule":
        if mode != "mix":
            raise ValueError(f"family='schedule' needs action mode 'mix' (Mixing-v0); this "
                             f"env's is {mode!r}")
        return [f"schedule:{_g(m)}" for m in _decision_minutes(base)] + ["untouched"]
    if mode not in ("flow", "flow+mix"):
        raise ValueError(f"family={family!r} needs an env that controls the flow (Flow-v0); "
                         f"this env's action mode is {mode!r}")
    out = [f"constant:{_g(u)}" for u in _constant_flows(base)]
    if family == "flow-schedule":
        levels = np.linspace(0.0, float(base.max_flow), SCHEDULE_LEVELS).tolist()
        times = _decision_minutes(base)
        switches = sorted({times[min(len(times) - 1, max(1, round(q * len(times))))]
                           for q in SWITCH_FRACTIONS})
        out += [f"flow-schedule:{_g(u0)},{_g(t)},{_g(u1)}"
                for t in switches for u0 in levels for u1 in levels if u0 != u1]
    return out


def default_family(env_id: str, env: Any) -> str | None:
    """The family whose tuned protocol is an env's default reference (and oracle):
    ``schedule`` for a mix-only env, ``flow-schedule`` for a flow env, ``effort`` for
    strains_v0; None if none fits."""
    base = getattr(env, "unwrapped", env)
    if hasattr(base, "max_effort"):
        return "effort"
    mode = getattr(base, "action_mode", None)
    return {"mix": "schedule", "flow": "flow-schedule"}.get(mode)


# --------------------------------------------------------------------------
# the cache
# --------------------------------------------------------------------------
def cache_key(env_id: str, env_kwargs: Mapping[str, Any] | None, seeds: Sequence[int]
              ) -> dict[str, Any]:
    """What a cached score depends on: env id, the outcome-changing env kwargs (as
    JSON), the seeds and the package version."""
    from conjugation_env import __version__

    kwargs = {k: v for k, v in dict(env_kwargs or {}).items() if k not in OUTCOME_FREE_KWARGS}
    try:
        kwargs = json.loads(json.dumps(kwargs, sort_keys=True))
    except (TypeError, ValueError) as e:
        raise ValueError(f"env_kwargs={env_kwargs!r}: tuning needs JSON-compatible env "
                         f"kwargs ({e})") from None
    # an explicit default is the same env as an omitted one: the same key
    defaults = env_defaults(env_id)
    kwargs = {k: v for k, v in kwargs.items() if k not in defaults or v != defaults[k]}
    return {"env_id": str(env_id), "env_kwargs": kwargs, "seeds": [int(s) for s in seeds],
            "package_version": __version__}


def env_defaults(env_id: str) -> dict[str, Any]:
    """The keyword defaults of ``env_id``'s constructor, JSON-normalised: its class's and
    those of the base classes its ``**kwargs`` reach (``{}`` for an unknown id)."""
    import gymnasium  # noqa: F401  (first: its import registers the envs)

    from conjugation_env.envs.registration import ENV_IDS

    if env_id.split("/")[-1] == "strains_v0":
        from conjugation_env.envs.strains import StrainsParallelEnv

        cls: type = StrainsParallelEnv
    elif env_id in ENV_IDS:
        module, name = ENV_IDS[env_id][0].split(":")
        cls = getattr(importlib.import_module(module), name)
    else:
        return {}
    defaults: dict[str, Any] = {}
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        for p in inspect.signature(init).parameters.values():
            if p.default is not p.empty and p.name not in defaults:
                try:
                    defaults[p.name] = json.loads(json.dumps(p.default))
                except (TypeError, ValueError):
                    continue  # not JSON: no JSON kwarg can equal it
    return defaults


def cache_file(cache_dir: str | Path, key: Mapping[str, Any]) -> Path:
    """``<cache_dir>/<env>-<12 hex digits of the key's SHA-256>.json``."""
    text = json.dumps(dict(key), sort_keys=True)
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    return Path(cache_dir) / f"{key['env_id'].split('/')[-1]}-{digest}.json"


def _read(path: Path, key: Mapping[str, Any]) -> dict[str, dict[str, list[float]]]:
    """The scores of one cache file, checked field by field (ValueError naming the field)."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: not a readable tuning cache ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ValueError(f"{path}: format: expected {FORMAT!r}")
    if doc.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{path}: format_version={doc.get('format_version')!r}: expected "
                         f"{FORMAT_VERSION}")
    for field, want in key.items():
        if doc.get(field) != want:
            raise ValueError(f"{path}: {field}={doc.get(field)!r}: expected {want!r} "
                             "(the file's name does not match its content)")
    scores = doc.get("scores")
    if not isinstance(scores, dict):
        raise ValueError(f"{path}: scores: expected an object candidate -> scores")
    n = len(key["seeds"])
    for name, rec in scores.items():
        for metric in ("final_Y", "return"):
            v = rec.get(metric) if isinstance(rec, dict) else None
            if (not isinstance(v, list) or len(v) != n or not all(
                    isinstance(x, (int, float)) and math.isfinite(x) for x in v)):
                raise ValueError(f"{path}: scores[{name!r}][{metric!r}]: expected {n} "
                                 "finite numbers, one per seed")
    return scores


def load_scores(key: Mapping[str, Any], cache_dirs: Sequence[str | Path] | None = None
                ) -> tuple[dict[str, dict[str, list[float]]], Path | None]:
    """The cached scores of ``key`` merged over ``cache_dirs`` (earlier dirs win) and
    the first file found (None if none)."""
    merged: dict[str, dict[str, list[float]]] = {}
    first = None
    for d in reversed(list(CACHE_DIRS if cache_dirs is None else cache_dirs)):
        path = cache_file(d, key)
        if path.is_file():
            merged.update(_read(path, key))
            first = path
    return merged, first


def best_of(scores: Mapping[str, Mapping[str, Sequence[float]]], names: Sequence[str]
            ) -> tuple[str, float, float]:
    """``(name, mean return, mean final Y)`` of the candidate with the highest mean
    return (ties: the first); every name must be scored."""
    means = [(float(np.mean(scores[n]["return"])), -i, n) for i, n in enumerate(names)]
    _, _, name = max(means)
    return name, float(np.mean(scores[name]["return"])), float(np.mean(scores[name]["final_Y"]))


def save_scores(cache_dir: str | Path, key: Mapping[str, Any],
                scores: Mapping[str, Mapping[str, Sequence[float]]],
                choices: Mapping[str, Choice] | None = None) -> Path:
    """Write ``scores`` (and, for reading, the ``choices`` made from them) to the
    cache file of ``key`` in ``cache_dir``, atomically; return its path."""
    path = cache_file(cache_dir, key)
    kept = {}  # the choices written before, for reading (the scores decide)
    if path.is_file():
        try:
            kept = json.loads(path.read_text(encoding="utf-8")).get("choices") or {}
        except (OSError, ValueError, AttributeError):
            kept = {}
    kept = kept if isinstance(kept, dict) else {}
    kept.update({c.family: {"protocol": c.protocol, "mean_return": c.mean_return,
                            "mean_final_Y": c.mean_final_Y, "n_candidates": c.n_candidates}
                 for c in (choices or {}).values()})
    doc = {"format": FORMAT, "format_version": FORMAT_VERSION, **key, "choices": kept,
           "scores": {n: {"final_Y": [float(x) for x in s["final_Y"]],
                          "return": [float(x) for x in s["return"]]}
                      for n, s in sorted(scores.items())}}
    atomic_write_text(path, json.dumps(doc, indent=1) + "\n")
    return path


def cached_choice(env_id: str, env_kwargs: Mapping[str, Any] | None, env: Any, family: str,
                  seeds: Sequence[int] = TRAIN_SEEDS,
                  cache_dirs: Sequence[str | Path] | None = None) -> Choice | None:
    """The tuned protocol of ``family`` from the cache, or None if some candidate of
    it has no cached score for this env id, kwargs, seeds and package version."""
    names = candidates(env, family)
    key = cache_key(env_id, env_kwargs, seeds)
    scores, path = load_scores(key, cache_dirs)
    if any(n not in scores for n in names):
        return None
    name, ret, y = best_of(scores, names)
    return Choice(family, name, ret, y, tuple(key["seeds"]), len(names), str(path or ""))


def _env_identity(env: Any) -> tuple[str, dict[str, Any]]:
    spec = getattr(env, "spec", None)
    if spec is None:
        raise ValueError("a tuned agent needs the env id and kwargs to find its cached "
                         "choice: make the env with conjugation_env.envs.make / gymnasium.make, "
                         "or pass env_id= and env_kwargs=")
    return spec.id, dict(spec.kwargs or {})


def tuned_agent(name: str, env: Any, *, env_id: str | None = None,
                env_kwargs: Mapping[str, Any] | None = None, seeds: Sequence[int] = TRAIN_SEEDS,
                cache_dirs: Sequence[str | Path] | None = None, **kw: Any) -> Any:
    """The policy of a tuned agent (``tuned-schedule``, ...) from the cache: the chosen
    protocol's policy, with ``name`` set to ``name`` and ``choice`` to its
    :class:`Choice`.  No cached choice: ValueError saying how to tune."""
    family = TUNED_AGENTS[name]
    if env_id is None:
        env_id, spec_kwargs = _env_identity(env)
        env_kwargs = spec_kwargs if env_kwargs is None else env_kwargs
    choice = cached_choice(env_id, env_kwargs, env, family, seeds, cache_dirs)
    if choice is None:
        kwargs = json.dumps(cache_key(env_id, env_kwargs, seeds)["env_kwargs"])
        raise ValueError(
            f"{name}: no cached choice for {env_id} with env kwargs {kwargs} on training seeds "
            f"{seeds[0]}..{seeds[-1]}: run python -m training.tune {env_id} --family {family} "
            f"--seeds {len(seeds)} --env-kwargs '{kwargs}' (conjugation-env evaluate tunes "
            "on the fly)")
    if family in STRAIN_FAMILIES:
        from .strains import make_strain_agent

        policy = make_strain_agent(choice.protocol, env, **kw)
    else:
        from .registry import make_agent

        policy = make_agent(choice.protocol, env, **kw)
    policy.name, policy.choice = name, choice
    return policy
