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
``info["Y"]`` at the end, return, steps, mixes), ``summary.md`` / ``summary.csv``
(per policy: n, mean and sd of the final Y, t-based 95 % CI, gain over
``untouched`` (absolute and %), one-sided Welch t-test p and Mann-Whitney U p
for "greater than untouched"; mean and sd of the return), ``pairwise.md`` /
``pairwise.csv`` (each policy against each of ``references``, paired by seed:
every policy runs the same seeds, and the same seed gives the same trajectory
until the policies' actions differ, so paired differences are far less noisy
than the unpaired comparison: mean difference with its t-based 95 % CI, wins /
ties / losses, one-sided paired t-test p and Wilcoxon signed-rank p for
"greater than the reference"), and ``final_Y.png`` (bars: mean final Y, error
bars: 95 % CI, dots: episodes).  ``untouched`` is added as the reference if it
is not listed; the other ``references`` are added to the policies too.  All
files are written atomically.  ``workers=N`` runs batches of episodes in a
process pool, ``backend="ray"`` on Ray (``--backend ray [--address ADDR]``);
results do not depend on either.

Policies are :func:`agents.make_agent` names (SB3 model files are pickles:
trusted files only).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .sim.io import atomic_path, atomic_write_text

__all__ = ["evaluate", "run_episodes", "summarise", "pairwise", "EVAL_SEED_BASE", "REFERENCE",
           "SUMMARY_COLUMNS", "PAIRWISE_COLUMNS"]

EVAL_SEED_BASE = 10_000
REFERENCE = "untouched"
SUMMARY_COLUMNS = ("policy", "n", "mean_Y", "sd_Y", "ci95_low", "ci95_high", "gain_Y",
                   "gain_pct", "welch_p", "mannwhitney_p", "mean_return", "sd_return")
PAIRWISE_COLUMNS = ("policy", "reference", "n", "mean_diff", "ci95_low", "ci95_high", "wins",
                    "ties", "losses", "paired_t_p", "wilcoxon_p")
EPISODE_COLUMNS = ("policy", "episode", "seed", "sim_seed", "final_Y", "return", "steps",
                   "mixes", "mix_minutes")


#: The ids under which ``evaluate`` takes the PettingZoo strains env.
STRAINS_IDS = ("strains_v0", "conjugation_env/strains_v0")


def _run_strain_episodes(policy: str, seeds: Sequence[int], env_kwargs: dict[str, Any],
                         first_episode: int) -> list[dict[str, Any]]:
    from agents.strains import make_strain_agent
    from conjugation_env import strains_v0

    par = strains_v0.parallel_env(**env_kwargs)
    agent = make_strain_agent(policy, par)
    rows = []
    for i, seed in enumerate(seeds):
        obs, infos = par.reset(seed=int(seed))
        agent.reset(seed=int(seed))
        sim_seed = next(iter(infos.values()))["sim_seed"]
        returns = dict.fromkeys(par.possible_agents, 0.0)
        steps = 0
        while par.agents:
            actions = {a: agent.act(a, obs[a], infos[a]) for a in par.agents}
            obs, rewards, _, _, infos = par.step(actions)
            for a, r in rewards.items():
                returns[a] += float(r)
            steps += 1
        rows.append({"policy": policy, "episode": first_episode + i, "seed": int(seed),
                     "sim_seed": sim_seed, "final_Y": float(par.sim.Y),
                     "return": float(np.mean(list(returns.values()))), "steps": steps,
                     "mixes": 0, "mix_minutes": ""})
    par.close()
    return rows


def run_episodes(env_id: str, policy: str, seeds: Sequence[int],
                 env_kwargs: dict[str, Any] | None = None, first_episode: int = 0
                 ) -> list[dict[str, Any]]:
    """Run ``policy`` for one episode per env seed; one record per episode (numbered
    from ``first_episode``).  An episode depends only on its seed (``reset(seed=)``
    and ``agent.reset(seed=)``), so batches of seeds can run anywhere."""
    if env_id in STRAINS_IDS:
        return _run_strain_episodes(policy, seeds, dict(env_kwargs or {}), first_episode)
    import conjugation_env  # noqa: F401
    from agents import make_agent
    from conjugation_env.envs import make

    env = make(env_id, **(env_kwargs or {}))
    agent = make_agent(policy, env)
    rows = []
    for i, seed in enumerate(seeds):
        obs, info = env.reset(seed=int(seed))
        agent.reset(seed=int(seed))
        sim_seed = info.get("sim_seed")
        ret, steps, mix_minutes = 0.0, 0, []
        while True:
            action = agent.act(obs, info)
            minutes = float(info["minutes"])
            obs, reward, terminated, truncated, info = env.step(action)
            ret += float(reward)
            steps += 1
            if info.get("mixed"):
                mix_minutes.append(minutes)
            if terminated or truncated:
                break
        rows.append({"policy": policy, "episode": first_episode + i, "seed": int(seed),
                     "sim_seed": sim_seed,
                     "final_Y": float(info["Y"]), "return": ret, "steps": steps,
                     "mixes": int(info.get("mixes_used", 0)),
                     "mix_minutes": ";".join(f"{m:g}" for m in mix_minutes)})
    env.close()
    return rows


def _run_batches(env_id: str, policies: Sequence[str], seeds: Sequence[int],
                 env_kwargs: dict[str, Any] | None, workers: int, backend: str,
                 address: str | None) -> list[dict[str, Any]]:
    """Every policy on every seed, in (policy, episode) order."""
    from .parallel import run_tasks

    per_policy = max(1, min(len(seeds), math.ceil(workers / len(policies))))
    size = math.ceil(len(seeds) / per_policy)
    tasks = [{"env_id": env_id, "policy": p, "seeds": list(seeds[k:k + size]),
              "env_kwargs": env_kwargs, "first_episode": k}
             for p in policies for k in range(0, len(seeds), size)]
    parts: list[list[dict[str, Any]] | None] = [None] * len(tasks)
    for oc in run_tasks(run_episodes, tasks, backend=backend, workers=workers,
                        address=address):
        if not oc.ok:
            t = tasks[oc.index]
            raise RuntimeError(f"evaluate: policy {t['policy']!r} on seeds {t['seeds'][0]}.."
                               f"{t['seeds'][-1]} failed: {oc.error}\n{oc.traceback}")
        parts[oc.index] = oc.value
    return [r for part in parts for r in part or ()]


def _finite(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def summarise(rows: Sequence[dict[str, Any]], policies: Sequence[str],
              reference: str = REFERENCE) -> list[dict[str, Any]]:
    """One summary row per policy (columns :data:`SUMMARY_COLUMNS`); p-values
    are None for the reference itself and where undefined (e.g. zero variance)."""
    from scipy import stats

    by = {p: np.array([r["final_Y"] for r in rows if r["policy"] == p]) for p in policies}
    rets = {p: np.array([r["return"] for r in rows if r["policy"] == p]) for p in policies}
    ref = by[reference]
    out = []
    for p in policies:
        y, n = by[p], len(by[p])
        mean = float(y.mean())
        sd = float(y.std(ddof=1)) if n > 1 else 0.0
        half = float(stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n)) if n > 1 else 0.0
        gain = mean - float(ref.mean())
        welch = mwu = None
        if p != reference and n > 1 and len(ref) > 1:
            if sd > 0 or ref.std() > 0:
                welch = _finite(stats.ttest_ind(y, ref, equal_var=False,
                                                alternative="greater").pvalue)
            mwu = _finite(stats.mannwhitneyu(y, ref, alternative="greater").pvalue)
        out.append({"policy": p, "n": n, "mean_Y": mean, "sd_Y": sd,
                    "ci95_low": mean - half, "ci95_high": mean + half, "gain_Y": gain,
                    "gain_pct": _finite(100.0 * gain / ref.mean()) if ref.mean() > 0 else None,
                    "welch_p": welch, "mannwhitney_p": mwu,
                    "mean_return": float(rets[p].mean()),
                    "sd_return": float(rets[p].std(ddof=1)) if n > 1 else 0.0})
    return out


def pairwise(rows: Sequence[dict[str, Any]], policies: Sequence[str],
             references: Sequence[str]) -> list[dict[str, Any]]:
    """Each policy against each reference, paired by env seed (columns
    :data:`PAIRWISE_COLUMNS`): d = final Y(policy) - final Y(reference) per seed.

    p-values are one-sided ("policy greater"), None where undefined (fewer than
    two pairs, or every difference zero).
    """
    from scipy import stats

    y = {(r["policy"], r["seed"]): r["final_Y"] for r in rows}
    out = []
    for ref in references:
        for p in policies:
            if p == ref:
                continue
            seeds = sorted(s for (q, s) in y if q == p and (ref, s) in y)
            d = np.array([y[p, s] - y[ref, s] for s in seeds])
            n = len(d)
            mean = float(d.mean()) if n else float("nan")
            half = 0.0
            t_p = w_p = None
            if n > 1:
                sd = float(d.std(ddof=1))
                half = float(stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n))
                if np.any(d != 0):
                    if sd > 0:
                        t_p = _finite(stats.ttest_1samp(d, 0.0, alternative="greater").pvalue)
                    w_p = _finite(stats.wilcoxon(d, alternative="greater").pvalue)
            out.append({"policy": p, "reference": ref, "n": n, "mean_diff": mean,
                        "ci95_low": mean - half, "ci95_high": mean + half,
                        "wins": int((d > 0).sum()), "ties": int((d == 0).sum()),
                        "losses": int((d < 0).sum()), "paired_t_p": t_p, "wilcoxon_p": w_p})
    return out


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def markdown_table(summary: Sequence[dict[str, Any]]) -> str:
    head = ("| policy | n | final Y mean ± sd | 95 % CI | gain vs untouched | Welch p (>) "
            "| Mann-Whitney p (>) | return mean ± sd |")
    lines = [head, "|" + "---|" * 8]
    for s in summary:
        gain = _fmt(s["gain_Y"]) + (f" ({s['gain_pct']:+.1f} %)" if s["gain_pct"] is not None
                                    else "")
        lines.append(f"| {s['policy']} | {s['n']} | {s['mean_Y']:.4f} ± {s['sd_Y']:.4f} "
                     f"| [{s['ci95_low']:.4f}, {s['ci95_high']:.4f}] | {gain} "
                     f"| {_fmt(s['welch_p'])} | {_fmt(s['mannwhitney_p'])} "
                     f"| {s['mean_return']:.4f} ± {s['sd_return']:.4f} |")
    return "\n".join(lines) + "\n"


def pairwise_table(pairs: Sequence[dict[str, Any]]) -> str:
    head = ("| policy | vs | n | mean ΔY (paired) | 95 % CI | wins/ties/losses "
            "| paired t p (>) | Wilcoxon p (>) |")
    lines = [head, "|" + "---|" * 8]
    for s in pairs:
        lines.append(f"| {s['policy']} | {s['reference']} | {s['n']} | {s['mean_diff']:+.4f} "
                     f"| [{s['ci95_low']:+.4f}, {s['ci95_high']:+.4f}] "
                     f"| {s['wins']}/{s['ties']}/{s['losses']} | {_fmt(s['paired_t_p'])} "
                     f"| {_fmt(s['wilcoxon_p'])} |")
    return "\n".join(lines) + "\n"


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


def evaluate(env_id: str, policies: Sequence[str], *, episodes: int = 15,
             seed_base: int = EVAL_SEED_BASE, out: str | Path = "runs/evaluation",
             env_kwargs: dict[str, Any] | None = None, workers: int = 1,
             references: Sequence[str] = (REFERENCE,),
             backend: str = "process", address: str | None = None,
             echo: Callable[[str], Any] | None = print) -> dict[str, Any]:
    """Run, summarise and write; return ``{"episodes": rows, "summary": rows,
    "pairwise": rows, ...}``.  ``references``: the baselines every policy is
    compared with, paired by seed (``untouched`` always among them).

    ``workers`` > 1 or ``backend="ray"``: the episodes run as batches (each
    policy's seeds split into enough batches to keep ``workers`` busy) through
    :func:`conjugation_env.parallel.run_tasks`; the rows are the same as in
    one process.  A failed batch raises ``RuntimeError`` with its error.
    """
    references = list(dict.fromkeys([REFERENCE, *references]))
    policies = list(dict.fromkeys([*references, *policies]))
    seeds = [seed_base + i for i in range(episodes)]
    rows = _run_batches(env_id, policies, seeds, env_kwargs, workers, backend, address)
    summary = summarise(rows, policies)
    pairs = pairwise(rows, policies, references)
    out = Path(out)
    table = markdown_table(summary)
    ptable = pairwise_table(pairs)
    atomic_write_text(out / "episodes.csv", _csv_text(rows, EPISODE_COLUMNS))
    atomic_write_text(out / "summary.csv", _csv_text(summary, SUMMARY_COLUMNS))
    atomic_write_text(out / "summary.md", f"# {env_id}: final Y on seeds {seeds[0]}.."
                      f"{seeds[-1]}\n\n" + table)
    atomic_write_text(out / "pairwise.csv", _csv_text(pairs, PAIRWISE_COLUMNS))
    atomic_write_text(out / "pairwise.md", f"# {env_id}: paired final-Y differences on seeds "
                      f"{seeds[0]}..{seeds[-1]}\n\n" + ptable)
    result = {"env_id": env_id, "env_kwargs": env_kwargs or {}, "seeds": seeds,
              "policies": policies, "references": references, "episodes": rows,
              "summary": summary, "pairwise": pairs}
    atomic_write_text(out / "results.json", json.dumps(result, indent=2) + "\n")
    _plot(out / "final_Y.png", summary, rows, env_id)
    if echo is not None:
        echo(table.rstrip())
        echo("")
        echo(ptable.rstrip())
        echo(f"-> {out}/")
    return result
