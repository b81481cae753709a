"""Learning curves over training seeds: mean and band against env steps and wall time.

Reads the TensorBoard logs that :func:`training.train.train` writes
(``RUN/tb/<algo>_1``) for every run directory ``<algo>_seed<S>`` under one
env's folder, and plots, per algorithm, the mean over seeds with a band from the
lowest to the highest seed of

* ``rollout/ep_rew_mean``: the return of the training episodes (the stochastic
  policy as it explores; SB3's mean over the last 100 episodes), and
* ``eval/mean_reward``: the return of the EvalCallback's deterministic episodes
  (env seed ``seed + 5000``; the policy as ``evaluate`` runs it),

against total env steps and against wall time (seconds of training since the
run's first logged value).  A run resumed from another run's model
(``training.train --resume``) is read with the runs it continues, so its curves
start at step 0.  The return of every conjugation_env env is the change of Y
over the episode, so a curve is final Y minus starting Y.  Writes the PNG and a
JSON of the budget (steps, wall seconds and final values per run) atomically::

    python -m training.curves runs/training/conjugation_env_Mixing-v0 \\
        --out docs/training/curves/mixing.png
"""

from __future__ import annotations

import argparse
import json
import re
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Curve", "read_run", "read_runs", "resumed_stages", "plot_curves", "return_label",
           "main", "TAGS"]

#: The plotted TensorBoard scalars and their panel titles.
TAGS = {"rollout/ep_rew_mean": "training episodes (stochastic policy)",
        "eval/mean_reward": "evaluation episodes (deterministic policy)"}
_RUN = re.compile(r"^(?P<algo>[a-z0-9]+)_seed(?P<seed>\d+)$")


@dataclass(frozen=True)
class Curve:
    """One scalar of one run: ``steps`` (env steps), ``wall`` (s since the run's first
    logged value), ``value`` (the return)."""

    algo: str
    seed: int
    tag: str
    steps: np.ndarray
    wall: np.ndarray
    value: np.ndarray


def resumed_stages(run_dir: Path) -> list[Path]:
    """The run folders of one training run, oldest first: ``run_dir`` and, where its
    ``config.json`` says it resumed from a model (``--resume``), the run folder that
    model was saved in, and so on back.  A predecessor whose folder is gone (or has no
    logs) ends the chain there: its curves then start at the resumed step count."""
    stages = [Path(run_dir)]
    while True:
        config = stages[0] / "config.json"
        resume = json.loads(config.read_text(encoding="utf-8")).get("resume") \
            if config.is_file() else None
        if not resume:
            return stages
        # the model lies in its run folder, or in that folder's best/ or checkpoints/
        previous = next((p for p in Path(resume).parents if _RUN.match(p.name)), None)
        if previous is None or not (previous / "tb").is_dir() or previous in stages:
            return stages
        stages.insert(0, previous)


def read_run(run_dir: Path) -> list[Curve]:
    """The :data:`TAGS` curves of the run in ``run_dir`` (``<algo>_seed<S>``), with
    the stages it resumed from (:func:`resumed_stages`) before it.  Each stage's
    TensorBoard event files are read in order (a restarted log continues it); wall
    time counts training only: a stage starts where the one before it ended."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    m = _RUN.match(run_dir.name)
    if m is None:
        raise ValueError(f"{run_dir}: expected a run folder named <algo>_seed<S>")
    events: dict[str, list[tuple[int, float, float]]] = {t: [] for t in TAGS}
    ended = 0.0  # wall seconds of training in the stages before this one
    for stage in resumed_stages(run_dir):
        logs = sorted((stage / "tb").glob("*/events.out.tfevents.*"))
        if not logs:
            raise ValueError(f"{stage}: no TensorBoard events under {stage / 'tb'} "
                             "(train with tensorboard installed)")
        mine: dict[str, list[tuple[int, float, float]]] = {t: [] for t in TAGS}
        for log in logs:
            acc = EventAccumulator(str(log), size_guidance={"scalars": 0})
            acc.Reload()
            for tag in TAGS:
                if tag in acc.Tags()["scalars"]:
                    mine[tag] += [(e.step, e.wall_time, e.value) for e in acc.Scalars(tag)]
        walls = [w for ev in mine.values() for _, w, _ in ev]
        if not walls:
            continue
        start = min(walls)
        for tag, ev in mine.items():
            events[tag] += [(step, ended + wall - start, value) for step, wall, value in ev]
        ended += max(walls) - start
    out = []
    for tag, ev in events.items():
        if ev:
            steps, wall, value = (np.array(c, dtype=float) for c in zip(*sorted(ev), strict=True))
            out.append(Curve(m["algo"], int(m["seed"]), tag, steps, wall, value))
    return out


def read_runs(env_dir: Path) -> list[Curve]:
    """Every run's curves under one env's folder (``OUT/<env>/``)."""
    runs = sorted(p for p in Path(env_dir).iterdir() if p.is_dir() and _RUN.match(p.name))
    if not runs:
        raise ValueError(f"{env_dir}: no <algo>_seed<S> run folders")
    return [c for r in runs for c in read_run(r)]


def _band(curves: list[Curve], x: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mean, lowest and highest over the runs on a common grid of ``x`` ("steps" or
    "wall"), up to where the shortest run ends (linear interpolation)."""
    end = min(getattr(c, x)[-1] for c in curves)
    start = max(getattr(c, x)[0] for c in curves)
    grid = np.linspace(start, end, 60) if end > start else np.array([end])
    ys = np.array([np.interp(grid, getattr(c, x), c.value) for c in curves])
    return grid, ys.mean(axis=0), ys.min(axis=0), ys.max(axis=0)


def plot_curves(curves: list[Curve], path: Path, title: str,
                steps_label: str = "env steps",
                return_label: str = "return (change of Y)") -> Path:
    """One row per :data:`TAGS` entry the runs logged (a run without an EvalCallback,
    e.g. strains_v0's, has no evaluation row) by two columns (``steps_label``, wall
    time); one line and band per algorithm, the y axis labelled ``return_label``; the
    PNG written atomically."""
    from conjugation_env.validation.report import pyplot, save_figure

    plt = pyplot()
    tags = {t: n for t, n in TAGS.items() if any(c.tag == t for c in curves)} or TAGS
    fig, axes = plt.subplots(len(tags), 2, figsize=(10, 3.5 * len(tags)), squeeze=False)
    algos = sorted({c.algo for c in curves})
    for row, (tag, name) in enumerate(tags.items()):
        for col, (x, xlabel) in enumerate((("steps", steps_label),
                                           ("wall", "wall time (s)"))):
            ax = axes[row][col]
            for k, algo in enumerate(algos):
                mine = [c for c in curves if c.algo == algo and c.tag == tag]
                if not mine:
                    continue
                grid, mean, lo, hi = _band(mine, x)
                colour = f"C{k}"
                ax.plot(grid, mean, color=colour, marker="." if len(grid) < 2 else None,
                        label=f"{algo.upper()} mean of {len(mine)} seeds")
                ax.fill_between(grid, lo, hi, color=colour, alpha=0.25, linewidth=0,
                                label=f"{algo.upper()} lowest to highest seed")
            ax.set_xlabel(xlabel)
            ax.set_ylabel("\n".join(textwrap.wrap(return_label, 40)))  # long ones fit
            ax.set_title(name, fontsize=9)
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8, loc="lower right")
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)
    return path


def budget(curves: list[Curve]) -> list[dict[str, float | int | str]]:
    """Per run: env steps, wall seconds, and the last value of each curve."""
    rows = []
    for algo, seed in sorted({(c.algo, c.seed) for c in curves}):
        mine = {c.tag: c for c in curves if c.algo == algo and c.seed == seed}
        row: dict[str, float | int | str] = {
            "algo": algo, "seed": seed,
            "env_steps": int(max(c.steps[-1] for c in mine.values())),
            "wall_s": round(float(max(c.wall[-1] for c in mine.values())), 1)}
        row.update({f"last {tag}": round(float(c.value[-1]), 4) for tag, c in mine.items()})
        rows.append(row)
    return rows


def _config(env_dir: Path) -> dict:
    """The first run's ``config.json`` under ``env_dir`` (``{}`` without one)."""
    for config in sorted(Path(env_dir).glob("*_seed*/config.json")):
        return json.loads(config.read_text(encoding="utf-8"))
    return {}


#: What strains_v0's return is, by ``reward_mode`` (its per-agent reward summed).
STRAINS_RETURNS = {
    "cooperative": "return (change of Y minus the burden charge)",
    "competitive": "return (donors: transfers made; recipients: minus the share converted)",
}


def return_label(config: dict) -> str:
    """The y-axis label of a run's return: the change of Y for the Gymnasium envs,
    strains_v0's own reward by its ``reward_mode`` (the env's default if unset)."""
    if not str(config.get("env_id", "")).endswith("strains_v0"):
        return "return (change of Y)"
    from agents.tuning import env_defaults  # the env's own default reward_mode

    mode = (config.get("env_kwargs") or {}).get("reward_mode",
                                                env_defaults("strains_v0")["reward_mode"])
    return STRAINS_RETURNS.get(mode, f"return ({mode} reward)")


def main(argv: list[str] | None = None) -> Path:
    from conjugation_env.sim.io import atomic_write_text

    p = argparse.ArgumentParser(prog="python -m training.curves",
                                description=__doc__.split("\n")[0])
    p.add_argument("env_dir", type=Path, help="OUT/<env> folder of training.train runs")
    p.add_argument("--out", type=Path, required=True, help="PNG path (a .json beside it)")
    p.add_argument("--title", default=None)
    a = p.parse_args(argv)
    try:
        curves = read_runs(a.env_dir)
    except (ValueError, OSError) as e:
        p.error(str(e))
    config = _config(a.env_dir)
    env_id = str(config.get("env_id") or Path(a.env_dir).name)
    # strains_v0's SB3 timesteps are agent steps (training.train_strains: one slot per strain)
    steps = "agent steps (env steps x strains)" if env_id.endswith("strains_v0") else "env steps"
    plot_curves(curves, a.out, a.title or env_id, steps_label=steps,
                return_label=return_label(config))
    atomic_write_text(a.out.with_suffix(".json"), json.dumps(budget(curves), indent=2) + "\n")
    print(f"{a.out} and {a.out.with_suffix('.json')} written ({len(curves)} curves)")
    return a.out


if __name__ == "__main__":
    main()
