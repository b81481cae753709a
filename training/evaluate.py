"""Evaluate policies on held-out seeds: per-episode final Y, summary table, Fig. 5C-style chart.

::

    conjugation-env evaluate conjugation_env/Mixing-v0 \\
        --policies untouched,schedule,heuristic,random,ppo:runs/.../best_model.zip \\
        --episodes 15 --seed-base 10000 --out runs/evaluation

``ENV_ID`` ``strains_v0`` (or ``conjugation_env/strains_v0``) evaluates
policies of the PettingZoo env, one action per strain (:mod:`agents.strains`:
``untouched`` = the model itself, ``random``, a shared ``ppo:PATH`` from
``training/train_strains.py`` with ``--env-kwargs '{"flat_obs": true}'``,
``rllib:PATH``); its ``return`` is the mean over the strains of their returns.

Every policy runs the same episodes: env seeds ``seed_base + i``, i < episodes
(default ``seed_base`` 10 000: training, :mod:`training.train`, uses seeds
below 10 000).  Under ``out``: ``episodes.csv`` and ``results.json`` (per
episode: policy, episode, env seed, simulator seed, final ``Y`` =
``info["Y"]`` at the end, return, steps, mixes; strains_v0: the donor and
recipient strains' returns), ``summary.md`` / ``summary.csv``
(per policy: n, mean and sd of the final Y, t-based 95 % CI, gain over
``untouched`` (absolute and %), one-sided Welch t-test p and Mann-Whitney U p
for "greater than untouched"; mean and sd of the return), ``pairwise.md`` /
``pairwise.csv`` (each policy against each of ``references``, paired by seed:
every policy runs the same seeds, and the same seed gives the same trajectory
until the policies' actions differ, so paired differences are far less noisy
than the unpaired comparison: mean difference with its t-based 95 % CI, wins /
ties / losses, one-sided paired t-test p and Wilcoxon signed-rank p for
"greater than the reference"), ``pairwise_return.md`` / ``.csv`` (the same for
the episode's return, the env's own objective: the change of Y less the costs it
charges, e.g. strains_v0's burden or a mix cost), and ``final_Y.png`` (bars: mean final Y, error
bars: 95 % CI, dots: episodes).  ``untouched`` is added as the reference if it
is not listed; the other ``references`` are added to the policies too.  All
files are written atomically.  ``workers=N`` runs batches of episodes in a
process pool, ``backend="ray"`` on Ray (``--backend ray [--address ADDR]``);
results do not depend on either.

Policies are :func:`agents.make_agent` names (SB3 model files are pickles:
trusted files only).

**Tuned baselines and the oracle.**  ``tuned-schedule``, ``tuned-constant``,
``tuned-flow-schedule`` (and ``tuned-effort``, ``tuned-action`` on strains_v0) run the
open-loop protocol of their family with the best mean return on the *training* seeds
(``tune_seeds``, default 0..14; :mod:`agents.tuning`), read from the tuning
cache or tuned on the spot (:func:`training.tune.ensure_choice`, which says
so); their table rows read ``tuned-schedule = schedule:220``, and
``results.json`` records the choice.  ``oracle`` (``oracle:FAMILY``) is, per
evaluation seed, the best of the family's candidates on that very seed: an
upper bound, labelled ``oracle (upper bound)`` and explained under the tables
(per-seed choices in ``oracle.csv``).  ``references=None`` (or ``"default"``
among them) are :func:`default_references`: untouched, the paper's protocol
and the tuned baselines of the env's action mode.

One episode loop, :func:`run_episode`, serves both kinds of env through an
:class:`Episodes` adapter (:class:`GymEpisodes` for the Gymnasium envs,
:class:`StrainEpisodes` for ``strains_v0``); the statistics and tables are
:mod:`training.comparison`'s.  This module sits on the consumer side, beside
the training scripts, because it drives the ``agents`` policies:
:mod:`conjugation_env` never imports it (``conjugation-env evaluate`` reaches
it through the ``conjugation_env.commands`` entry point, :mod:`training.commands`).
"""

from __future__ import annotations

import csv
import io
import json
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from agents.tuning import TRAIN_SEEDS, TUNED_AGENTS
from conjugation_env.parallel import run_tasks
from conjugation_env.sim.io import atomic_path, atomic_write_text

from .comparison import (
    GROUP_COLUMNS,
    PAIRWISE_COLUMNS,
    REFERENCE,
    SUMMARY_COLUMNS,
    markdown_table,
    pairwise,
    pairwise_table,
    summarise,
)

__all__ = ["evaluate", "default_references", "check_policy", "run_episodes", "run_episode",
           "episodes_for", "Episodes", "ORACLE",
           "GymEpisodes", "StrainEpisodes", "summarise", "pairwise", "EVAL_SEED_BASE",
           "REFERENCE", "STRAINS_IDS", "SUMMARY_COLUMNS", "PAIRWISE_COLUMNS", "EPISODE_COLUMNS",
           "GROUP_COLUMNS"]

#: The first held-out env seed (training uses seeds below it, :mod:`training.train`).
EVAL_SEED_BASE = 10_000
EPISODE_COLUMNS = ("policy", "episode", "seed", "sim_seed", "final_Y", "return", "steps",
                   "mixes", "mix_minutes", "return_donors", "return_recipients")
#: The ids under which ``evaluate`` takes the PettingZoo strains env.
STRAINS_IDS = ("strains_v0", "conjugation_env/strains_v0")
#: The policy name of the per-seed upper bound (``oracle`` or ``oracle:FAMILY``).
ORACLE = "oracle"
ORACLE_COLUMNS = ("oracle", "seed", "protocol", "final_Y", "return")
#: Action mode -> the tuned baselines among the default references.
DEFAULT_TUNED = {"mix": ("tuned-schedule",), "flow": ("tuned-constant", "tuned-flow-schedule")}


class Episodes(Protocol):
    """One env and one policy, episode after episode: what :func:`run_episode` drives.

    ``agents``: the names whose rewards make the return (one for a Gymnasium
    env, every strain for ``strains_v0``); ``reset(seed)`` starts an episode
    (env and policy seeded) and returns the simulator seed it drew;
    ``step()`` acts once for every agent still in the episode and returns
    their rewards; ``done()``: the episode is over; ``outcome()``: the
    episode's ``final_Y``, ``mixes`` and ``mix_minutes``.  ``groups``: group
    name (a key of :data:`GROUP_COLUMNS`) -> its agents, for the per-group
    returns (empty for a single-agent env).
    """

    agents: tuple[str, ...]
    groups: Mapping[str, tuple[str, ...]]

    def reset(self, seed: int) -> int | None: ...

    def step(self) -> Mapping[str, float]: ...

    def done(self) -> bool: ...

    def outcome(self) -> dict[str, Any]: ...

    def close(self) -> None: ...


class GymEpisodes:
    """A Gymnasium env (:func:`conjugation_env.envs.make`) under an
    :func:`agents.make_agent` policy; ``final_Y`` is ``info["Y"]`` at the end,
    ``mix_minutes`` the simulated minutes of the decisions that mixed."""

    agents = ("agent",)
    groups: Mapping[str, tuple[str, ...]] = {}

    def __init__(self, env_id: str, policy: str, env_kwargs: Mapping[str, Any]) -> None:
        import conjugation_env  # noqa: F401  (registers the ids)
        from agents import make_agent
        from conjugation_env.envs import make

        self.env = make(env_id, **env_kwargs)
        self.policy = make_agent(policy, self.env)

    def reset(self, seed: int) -> int | None:
        self._obs, self._info = self.env.reset(seed=seed)
        self.policy.reset(seed=seed)
        self._over = False
        self._mix_minutes: list[float] = []
        return self._info.get("sim_seed")

    def step(self) -> dict[str, float]:
        action = self.policy.act(self._obs, self._info)
        minutes = float(self._info["minutes"])
        self._obs, reward, terminated, truncated, self._info = self.env.step(action)
        if self._info.get("mixed"):
            self._mix_minutes.append(minutes)
        self._over = bool(terminated or truncated)
        return {"agent": reward}

    def done(self) -> bool:
        return self._over

    def outcome(self) -> dict[str, Any]:
        return {"final_Y": float(self._info["Y"]), "mixes": int(self._info.get("mixes_used", 0)),
                "mix_minutes": ";".join(f"{m:g}" for m in self._mix_minutes)}

    def close(self) -> None:
        self.env.close()


class StrainEpisodes:
    """The PettingZoo ``strains_v0`` parallel env under an
    :func:`agents.strains.make_strain_agent` policy (one action per strain);
    ``final_Y`` is the colony's Y at the end (no mixing actions); ``groups``: the
    donor strains and the recipient strains (a competitive game's two sides)."""

    def __init__(self, policy: str, env_kwargs: Mapping[str, Any]) -> None:
        from agents.strains import make_strain_agent
        from conjugation_env import strains_v0

        self.env = strains_v0.parallel_env(**env_kwargs)
        self.policy = make_strain_agent(policy, self.env)
        self.agents = tuple(self.env.possible_agents)
        donor = dict(zip(self.agents, self.env.donor_strain.tolist(), strict=True))
        self.groups = {"donors": tuple(a for a in self.agents if donor[a]),
                       "recipients": tuple(a for a in self.agents if not donor[a])}

    def reset(self, seed: int) -> int | None:
        self._obs, self._infos = self.env.reset(seed=seed)
        self.policy.reset(seed=seed)
        return next(iter(self._infos.values()))["sim_seed"]

    def step(self) -> dict[str, float]:
        actions = {a: self.policy.act(a, self._obs[a], self._infos[a]) for a in self.env.agents}
        self._obs, rewards, _, _, self._infos = self.env.step(actions)
        return rewards

    def done(self) -> bool:
        return not self.env.agents

    def outcome(self) -> dict[str, Any]:
        return {"final_Y": float(self.env.sim.Y), "mixes": 0, "mix_minutes": ""}

    def close(self) -> None:
        self.env.close()


def episodes_for(env_id: str, policy: str, env_kwargs: Mapping[str, Any] | None = None
                 ) -> Episodes:
    """The :class:`Episodes` of ``env_id`` (a Gymnasium id, or one of
    :data:`STRAINS_IDS`) under the policy named ``policy``."""
    if env_id in STRAINS_IDS:
        return StrainEpisodes(policy, dict(env_kwargs or {}))
    return GymEpisodes(env_id, policy, dict(env_kwargs or {}))


def run_episode(episodes: Episodes, seed: int) -> dict[str, Any]:
    """One episode from env seed ``seed``: the record's ``seed``, ``sim_seed``,
    ``return`` (the mean over the agents of each agent's summed rewards),
    ``steps`` (decisions), :meth:`Episodes.outcome` and the group returns of
    :data:`GROUP_COLUMNS` (the same mean over a group's agents; "" where the env
    has no such group)."""
    sim_seed = episodes.reset(seed)
    returns = dict.fromkeys(episodes.agents, 0.0)
    steps = 0
    while not episodes.done():
        for agent, reward in episodes.step().items():
            returns[agent] += float(reward)
        steps += 1
    groups = getattr(episodes, "groups", {})
    by_group = {column: (float(np.mean([returns[a] for a in groups[g]])) if groups.get(g)
                         else "") for g, column in GROUP_COLUMNS.items()}
    return {"seed": seed, "sim_seed": sim_seed,
            "return": float(np.mean(list(returns.values()))), "steps": steps,
            **episodes.outcome(), **by_group}


def run_episodes(env_id: str, policy: str, seeds: Sequence[int],
                 env_kwargs: dict[str, Any] | None = None, first_episode: int = 0,
                 label: str | None = None,
                 on_episode: Callable[[str, int], Any] | None = None
                 ) -> list[dict[str, Any]]:
    """Run ``policy`` for one episode per env seed; one record per episode (columns
    :data:`EPISODE_COLUMNS`, numbered from ``first_episode``; ``policy`` is
    ``label`` if given, e.g. ``tuned-schedule`` running ``schedule:220``).  An
    episode depends only on its seed (``reset(seed=)`` of env and policy), so
    batches of seeds can run anywhere.  ``on_episode(name, 1)`` is called after
    each episode (``name``: the record's ``policy``).

    torch, when imported, runs on one intra-op thread here: the policy networks are
    small, and a worker forked from a process whose torch had started its OpenMP
    thread pool (e.g. the CLI, which loads every model once to check it) would
    otherwise hang at its first parallel operation."""
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)
    episodes = episodes_for(env_id, policy, env_kwargs)
    rows = []
    try:
        for i, seed in enumerate(seeds):
            record = {"policy": label or policy, "episode": first_episode + i,
                      **run_episode(episodes, int(seed))}
            rows.append({k: record[k] for k in EPISODE_COLUMNS})
            if on_episode is not None:
                on_episode(record["policy"], 1)
    finally:
        episodes.close()
    return rows


def episode_batches(env_id: str, policies: Sequence[str], seeds: Sequence[int],
                    env_kwargs: dict[str, Any] | None, workers: int,
                    specs: Mapping[str, str] | None = None) -> list[dict[str, Any]]:
    """:func:`run_episodes` kwargs for every policy on every seed: each policy's seeds
    cut into batches so that about ``workers`` batches can run at once; ``label`` is
    the policy's name, ``policy`` the agent it runs (``specs``, default itself)."""
    specs = specs or {}
    per_policy = max(1, min(len(seeds), math.ceil(workers / len(policies))))
    size = math.ceil(len(seeds) / per_policy)
    return [{"env_id": env_id, "policy": specs.get(p, p),
             "seeds": [int(s) for s in seeds[k:k + size]], "env_kwargs": env_kwargs,
             "first_episode": k, "label": p}
            for p in policies for k in range(0, len(seeds), size)]


def _run_batches(env_id: str, policies: Sequence[str], seeds: Sequence[int],
                 env_kwargs: dict[str, Any] | None, workers: int, backend: str,
                 address: str | None, progress: Callable[[str, int], Any] | None = None,
                 specs: Mapping[str, str] | None = None) -> list[dict[str, Any]]:
    """Every policy on every seed, in (policy, episode) order; ``specs`` maps a
    policy's name to the agent it runs (a tuned baseline to its protocol).
    ``progress(policy, n)``: ``n`` more episodes of ``policy`` done (after each
    episode where the batches run in this process, ``workers=1``; else after each
    batch)."""
    if not policies:
        return []
    here = progress is not None and backend == "process" and workers == 1
    tasks = [{**t, **({"on_episode": progress} if here else {})}
             for t in episode_batches(env_id, policies, seeds, env_kwargs, workers, specs)]
    parts: list[list[dict[str, Any]] | None] = [None] * len(tasks)
    for oc in run_tasks(run_episodes, tasks, backend=backend, workers=workers,
                        address=address):
        if not oc.ok:
            t = tasks[oc.index]
            raise RuntimeError(f"evaluate: policy {t['label']!r} on seeds {t['seeds'][0]}.."
                               f"{t['seeds'][-1]} failed: {oc.error}\n{oc.traceback}")
        parts[oc.index] = oc.value
        if progress is not None and not here:
            progress(tasks[oc.index]["label"], len(tasks[oc.index]["seeds"]))
    return [r for part in parts for r in part or ()]


def _csv_text(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in columns})
    return buf.getvalue()


def _plot(path: Path, summary, rows, env_id: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [s["policy"] for s in summary]
    x = np.arange(len(names))
    means = np.array([s["mean_Y"] for s in summary])
    err = np.array([[s["mean_Y"] - s["ci95_low"] for s in summary],
                    [s["ci95_high"] - s["mean_Y"] for s in summary]])
    fig, ax = plt.subplots(figsize=(1.2 * len(names) + 2, 3.5))
    ax.bar(x, means, yerr=err, capsize=4, color="0.75", edgecolor="k")
    rng = np.random.default_rng(0)
    for i, p in enumerate(names):
        y = [r["final_Y"] for r in rows if r["policy"] == p]
        ax.scatter(i + rng.uniform(-0.15, 0.15, len(y)), y, s=10, color="k", zorder=3)
    labels = [n if len(n) <= 14 else n.split(":")[0] for n in names]
    ax.set_xticks(x, labels, rotation=20)
    ax.set_ylabel("final Y = T/(R+T)")
    ax.set_title(f"{env_id}: final Y (mean, 95 % CI; n = {summary[0]['n']})", fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)


def default_references(env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> list[str]:
    """The baselines every policy is compared with unless told otherwise: untouched,
    the paper's protocol and the tuned open-loop baselines of the env's action mode
    (mix: ``schedule``, ``tuned-schedule``; flow: ``schedule``, ``tuned-constant``,
    ``tuned-flow-schedule``; flow+mix: ``schedule``; strains_v0: ``tuned-effort`` and
    ``tuned-action``)."""
    from .tune import probe_env

    env = probe_env(env_id, env_kwargs)
    try:
        mode = getattr(env.unwrapped if hasattr(env, "unwrapped") else env, "action_mode",
                       None)
    finally:
        env.close()
    if env_id in STRAINS_IDS:
        return [REFERENCE, "tuned-effort", "tuned-action"]
    return [REFERENCE, "schedule", *DEFAULT_TUNED.get(mode, ())]


def _references(env_id: str, env_kwargs: Mapping[str, Any] | None,
                references: Sequence[str] | None) -> list[str]:
    """``references`` with ``untouched`` first and each ``"default"`` (or None)
    replaced by :func:`default_references`."""
    out = [REFERENCE]
    for r in ["default"] if references is None else references:
        out += default_references(env_id, env_kwargs) if r == "default" else [r]
    out = list(dict.fromkeys(out))
    if any(r == ORACLE or r.startswith(f"{ORACLE}:") for r in out):
        raise ValueError(f"references={list(references or [])}: the oracle is an upper bound, "
                         "not a reference (list it under policies)")
    return out


def check_policy(env_id: str, name: str, env_kwargs: Mapping[str, Any] | None = None
                 ) -> None:
    """Refuse, before any episode, a name :func:`evaluate` cannot run on ``env_id``
    (ValueError, TypeError, gymnasium's or FileNotFoundError, one line): an agent is
    built once; a tuned baseline or ``oracle[:FAMILY]`` needs a family that fits the
    env (no cached choice needed: evaluate tunes); ``"default"`` checks
    :func:`default_references`."""
    from agents.tuning import candidates, default_family

    from .tune import probe_env

    if name == "default":
        for ref in default_references(env_id, env_kwargs):
            check_policy(env_id, ref, env_kwargs)
        return
    if name in TUNED_AGENTS or name == ORACLE or name.startswith(f"{ORACLE}:"):
        env = probe_env(env_id, env_kwargs)
        try:
            family = TUNED_AGENTS.get(name) or name.partition(":")[2] or default_family(
                env_id, env)
            if family is None:
                raise ValueError(f"{name}: no candidate family fits {env_id}; use "
                                 "oracle:FAMILY")
            candidates(env, family)
        finally:
            env.close()
        return
    episodes_for(env_id, name, env_kwargs).close()


def _tuned_choices(env_id: str, policies: Sequence[str], env_kwargs: dict[str, Any] | None,
                   tuning: Mapping[str, Any], echo: Callable[[str], Any] | None
                   ) -> dict[str, Any]:
    """The :class:`agents.tuning.Choice` of every tuned baseline among ``policies``
    (cached, or tuned now on the training seeds, :func:`training.tune.ensure_choice`)."""
    from .tune import ensure_choice

    return {p: ensure_choice(env_id, TUNED_AGENTS[p], env_kwargs=env_kwargs, echo=echo,
                             **tuning) for p in policies if p in TUNED_AGENTS}


def _oracle_rows(env_id: str, name: str, seeds: Sequence[int],
                 env_kwargs: dict[str, Any] | None, rows: Sequence[dict[str, Any]],
                 tuning: Mapping[str, Any], progress: bool
                 ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The rows of ``oracle`` (or ``oracle:FAMILY``): per seed, the candidate of the
    family with the highest return on that seed (every candidate run on ``seeds``,
    scores cached as the tuning's), and what it chose."""
    from agents.tuning import candidates, default_family

    from .tune import probe_env, score

    env = probe_env(env_id, env_kwargs)
    try:
        family = name.partition(":")[2] or default_family(env_id, env)
        if family is None:
            raise ValueError(f"{name}: no candidate family fits {env_id}; use oracle:FAMILY")
        names = candidates(env, family)
    finally:
        env.close()
    sc = score(env_id, names, seeds, env_kwargs=env_kwargs, desc=f"{name} {env_id}",
               progress=progress,
               **{k: v for k, v in tuning.items() if k != "seeds"})
    sim_seed = {r["seed"]: r["sim_seed"] for r in rows}
    out, chosen = [], []
    for i, seed in enumerate(seeds):
        best = max(range(len(names)), key=lambda j: (sc[names[j]]["return"][i], -j))
        pick = sc[names[best]]
        chosen.append(names[best])
        out.append({"policy": name, "episode": i, "seed": seed, "sim_seed": sim_seed.get(seed),
                    "final_Y": pick["final_Y"][i], "return": pick["return"][i], "steps": None,
                    "mixes": None, "mix_minutes": ""})
    return out, {"family": family, "candidates": names, "per_seed": chosen}


def evaluate(env_id: str, policies: Sequence[str], *, episodes: int = 15,
             seed_base: int = EVAL_SEED_BASE, out: str | Path = "runs/evaluation",
             env_kwargs: dict[str, Any] | None = None, workers: int = 1,
             references: Sequence[str] | None = (REFERENCE,),
             backend: str = "process", address: str | None = None,
             tune_seeds: Sequence[int] = TRAIN_SEEDS,
             tuned_cache: str | Path = "runs/tuned",
             echo: Callable[[str], Any] | None = print, progress: bool = False
             ) -> dict[str, Any]:
    """Run, summarise and write; return ``{"episodes": rows, "summary": rows,
    "pairwise": rows, ...}``.  ``references``: the baselines every policy is
    compared with, paired by seed (``untouched`` always among them; None or
    ``"default"`` in the list: :func:`default_references`).

    Tuned baselines (``tuned-schedule``, ``tuned-constant``,
    ``tuned-flow-schedule``, ``tuned-effort``, ``tuned-action``) run the protocol chosen on
    the training seeds ``tune_seeds`` (cached in ``tuned_cache`` or the committed
    ``docs/training/tuned``; tuned now, with a message, if missing); ``oracle``
    (``oracle:FAMILY``) is the per-seed best of the family's candidates on the
    evaluation seeds, an upper bound (its candidates' scores cached too).

    ``workers`` > 1 or ``backend="ray"``: the episodes run as batches (each
    policy's seeds split into enough batches to keep ``workers`` busy) through
    :func:`conjugation_env.parallel.run_tasks`; the rows are the same as in
    one process.  A failed batch raises ``RuntimeError`` with its error.
    ``progress``: show the episodes done, per policy, as a progress bar (stderr).
    """
    references = _references(env_id, env_kwargs, references)
    policies = list(dict.fromkeys([*references, *policies]))
    seeds = [seed_base + i for i in range(episodes)]
    if any(p in TUNED_AGENTS for p in policies) and set(tune_seeds) & set(seeds):
        raise ValueError(f"tune_seeds overlap the evaluation seeds {seeds[0]}..{seeds[-1]}: "
                         "a tuned baseline must be chosen on other (training) seeds")
    tuning = {"seeds": list(tune_seeds), "workers": workers, "cache_dir": tuned_cache,
              "backend": backend, "address": address}
    oracles = [p for p in policies if p == ORACLE or p.startswith(f"{ORACLE}:")]
    tuned = _tuned_choices(env_id, policies, env_kwargs, tuning, echo)
    run = [p for p in policies if p not in oracles]
    with _EpisodeBar(run, episodes, enabled=progress) as bar:
        ran = _run_batches(env_id, run, seeds, env_kwargs, workers, backend, address,
                           progress=bar.advance,
                           specs={p: c.protocol for p, c in tuned.items()})
    oracle_info = {}
    for p in oracles:
        extra, oracle_info[p] = _oracle_rows(env_id, p, seeds, env_kwargs, ran, tuning,
                                             progress=progress)
        ran += extra
    rows = [r for p in policies for r in ran if r["policy"] == p]
    result = {"env_id": env_id, "env_kwargs": env_kwargs or {}, "seeds": seeds,
              "policies": policies, "references": references, "episodes": rows,
              "tuned": {p: {**asdict(c), "seeds": list(c.seeds)} for p, c in tuned.items()},
              "oracle": oracle_info,
              "summary": summarise(rows, policies),
              "pairwise": pairwise(rows, policies, references),
              "pairwise_return": pairwise(rows, policies, references, column="return")}
    out = Path(out)
    _, ptable = _write_results(out, result)
    if echo is not None:
        echo(markdown_table(result["summary"], _labels(result)).rstrip())
        echo("")
        echo(ptable.rstrip())
        echo(f"-> {out}/")
    return result


class _EpisodeBar:
    """A tqdm bar (stderr) of the episodes done, its postfix the count of the policy
    that last moved it (``policy 3/15``); ``enabled=False``: nothing is shown."""

    def __init__(self, policies: Sequence[str], episodes: int, enabled: bool) -> None:
        from tqdm import tqdm

        self.episodes = episodes
        self.done = dict.fromkeys(policies, 0)
        self.bar = tqdm(total=len(policies) * episodes, unit="episode", desc="evaluate",
                        disable=not enabled, file=sys.stderr, mininterval=0)  # every one

    def advance(self, policy: str, n: int) -> None:
        """``n`` more episodes of ``policy`` done."""
        self.done[policy] += n
        self.bar.set_postfix_str(f"{policy} {self.done[policy]}/{self.episodes}",
                                 refresh=False)
        self.bar.update(n)

    def __enter__(self) -> _EpisodeBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.bar.close()


#: The files :func:`evaluate` writes under ``out``.
OUTPUT_FILES = ("episodes.csv", "summary.csv", "summary.md", "pairwise.csv", "pairwise.md",
                "pairwise_return.csv", "pairwise_return.md", "results.json", "final_Y.png",
                "oracle.csv")


def _labels(result: Mapping[str, Any]) -> dict[str, str]:
    """Table labels: a tuned baseline with its protocol, the oracle marked as a bound."""
    labels = {p: f"{p} = {c['protocol']}" for p, c in result["tuned"].items()}
    labels.update({p: f"{p} (upper bound)" for p in result["oracle"]})
    return labels


def _notes(result: Mapping[str, Any]) -> str:
    """What the tuned and oracle rows are, in words (below the tables)."""
    lines = []
    for p, c in result["tuned"].items():
        s = c["seeds"]
        lines.append(f"- `{p}` runs `{c['protocol']}`: the best mean return of "
                     f"{c['n_candidates']} {c['family']} protocols on the training seeds "
                     f"{s[0]}..{s[-1]} (mean return {c['mean_return']:.4f}, mean final Y "
                     f"{c['mean_final_Y']:.4f} there), never on these seeds.")
    for p, o in result["oracle"].items():
        lines.append(f"- `{p}` is **not a policy but an upper bound**: on each seed, the best "
                     f"of the {len(o['candidates'])} {o['family']} protocols on that very "
                     "seed (chosen by return; per-seed choices in oracle.csv).")
    return ("\n" + "\n".join(lines) + "\n") if lines else ""


def _write_results(out: Path, result: dict[str, Any]) -> tuple[str, str]:
    """Write every output file of :func:`evaluate`; return the two Markdown tables."""
    env_id, seeds, rows = result["env_id"], result["seeds"], result["episodes"]
    summary, pairs = result["summary"], result["pairwise"]
    labels = _labels(result)
    table = markdown_table(summary, labels) + _notes(result)
    ptable = pairwise_table(pairs, labels) + _notes(result)
    atomic_write_text(out / "episodes.csv", _csv_text(rows, EPISODE_COLUMNS))
    atomic_write_text(out / "summary.csv", _csv_text(summary, SUMMARY_COLUMNS))
    atomic_write_text(out / "summary.md", f"# {env_id}: final Y on seeds {seeds[0]}.."
                      f"{seeds[-1]}\n\n" + table)
    atomic_write_text(out / "pairwise.csv", _csv_text(pairs, PAIRWISE_COLUMNS))
    atomic_write_text(out / "pairwise.md", f"# {env_id}: paired final-Y differences on seeds "
                      f"{seeds[0]}..{seeds[-1]}\n\n" + ptable)
    rtable = pairwise_table(result["pairwise_return"], labels, "Δreturn") + _notes(result)
    atomic_write_text(out / "pairwise_return.csv",
                      _csv_text(result["pairwise_return"], PAIRWISE_COLUMNS))
    atomic_write_text(out / "pairwise_return.md", f"# {env_id}: paired return differences on "
                      f"seeds {seeds[0]}..{seeds[-1]} (the return: the change of Y, less the "
                      "env's costs where it charges any)\n\n" + rtable)
    if result["oracle"]:
        oracle_rows = [{"oracle": p, "seed": r["seed"], "protocol": o["per_seed"][r["episode"]],
                        "final_Y": r["final_Y"], "return": r["return"]}
                       for p, o in result["oracle"].items() for r in rows if r["policy"] == p]
        atomic_write_text(out / "oracle.csv", _csv_text(oracle_rows, ORACLE_COLUMNS))
    atomic_write_text(out / "results.json", json.dumps(result, indent=2) + "\n")
    _plot(out / "final_Y.png", summary, rows, env_id)
    return table, ptable
