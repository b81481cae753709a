"""The ``conjugation-env`` command line.

``conjugation-env run SCENE`` runs a scene and writes, under ``--out``:
``metrics.csv`` (time series with ``#`` header lines), ``final.npz`` (a
snapshot of the final state), ``colony.png`` (donors red, recipients yellow,
transconjugants green), ``timeseries.png``, ``summary.json`` (counts,
ledger, wall time and the time spent per effect) and, with ``--movie``,
``movie.gif`` (or ``.mp4``).  With ``--snapshot-every``
it also keeps ``snapshot.npz`` up to date, from which ``--resume`` continues.
All files are written atomically.

``conjugation-env scenes`` lists the shipped scenes; ``conjugation-env
params`` lists the parameters with defaults and units.  ``conjugation-env
sweep SPEC`` runs a grid of runs into one table (:mod:`conjugation_env.sweep`);
``validate``, ``evaluate`` and ``sweep`` take ``--backend process|ray``.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from pathlib import Path

import click

from . import __version__
from .sim.params import PARAMETER_TABLE, ParameterError, Parameters
from .sim.scene import SceneError, load_scene, shipped_scenes
from .sim.snapshot import SnapshotError

__all__ = ["main"]


class _Minutes(click.ParamType):
    """A finite number of simulated minutes (> 0, or >= 0 with ``zero_ok``)."""

    name = "minutes"

    def __init__(self, zero_ok: bool = False) -> None:
        self.zero_ok = zero_ok

    def convert(self, value, param, ctx):
        try:
            x = float(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not a number of minutes", param, ctx)
        if not math.isfinite(x) or x < 0 or (x == 0 and not self.zero_ok):
            self.fail(f"{value!r}: expected a finite number {'>=' if self.zero_ok else '>'} 0",
                      param, ctx)
        return x


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="conjugation-env")
def main() -> None:
    """Agent-based simulation of bacterial conjugation (the DiSCUS model)."""


_BACKEND_CHOICE = click.Choice(["process", "ray"])


def _backend_options(fn):
    """--backend / --workers / --address, shared by sweep, validate and evaluate."""
    fn = click.option("--address", default=None, metavar="ADDR",
                      help="Ray cluster to use with --backend ray ('auto', HOST:6379 or "
                      "ray://HOST:10001); default: start a local Ray instance.")(fn)
    fn = click.option("--backend", type=_BACKEND_CHOICE, default="process", show_default=True,
                      help="Where runs go: a local process pool, or Ray (pip install "
                      "'conjugation_env[ray]').")(fn)
    return fn


@main.command()
@click.argument("scene")
@click.option("--minutes", type=_Minutes(), default=None,
              help="Simulated minutes to run (default: the scene's duration).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Random seed.")
@click.option("--set", "assignments", multiple=True, metavar="NAME=VALUE",
              help="Override a parameter (repeatable), e.g. --set p_d=0.01.")
@click.option("--accuracy", type=click.Choice(["fast", "balanced", "reference"]),
              default=None, help="Accuracy preset (README, 'Accuracy and cost'), applied "
              "over the scene's parameters; --set values win over it.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder (default: runs/SCENE).")
@click.option("--snapshot-every", type=_Minutes(), default=None,
              help="Also write snapshot.npz every this many simulated minutes.")
@click.option("--resume", is_flag=True, help="Continue from OUT/snapshot.npz.")
@click.option("--mix-at", "mix_at", multiple=True, type=_Minutes(zero_ok=True),
              metavar="MIN", help="Mix (shuffle) the population at this simulated minute "
              "(repeatable; adds to the scene's own mix_at; with --resume the snapshot's "
              "schedule applies).")
@click.option("--movie", "movie", is_flag=True,
              help="Also write movie.gif (or movie.mp4 with --movie-format mp4).")
@click.option("--movie-every", type=_Minutes(), default=5.0,
              show_default=True, help="Simulated minutes between movie frames.")
@click.option("--movie-width", type=click.IntRange(min=64, max=4096), default=480,
              show_default=True, help="Movie frame width in pixels.")
@click.option("--movie-format", type=click.Choice(["gif", "mp4"]), default="gif",
              show_default=True, help="mp4 needs the imageio-ffmpeg package.")
@click.option("--flow-arrows", is_flag=True, help="Draw the fluid velocity in pictures.")
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="Show a progress bar.")
def run(scene: str, minutes: float | None, seed: int, assignments: tuple[str, ...],
        accuracy: str | None, out: Path | None, snapshot_every: float | None, resume: bool,
        mix_at: tuple[float, ...], movie: bool, movie_every: float, movie_width: int,
        movie_format: str,
        flow_arrows: bool, progress: bool) -> None:
    """Run SCENE (a shipped scene name, NAME:VARIANT, or a scene file)."""
    from tqdm import tqdm

    from .sim.metrics import MetricsRecorder
    from .sim.render import MovieWriter, save_colony_png, save_timeseries_png
    from .sim.simulator import PlacementError, Simulator
    from .sim.snapshot import load_snapshot, save_snapshot

    try:
        sc = load_scene(scene)
        overrides = dict(Parameters.parse_assignment(a) for a in assignments)
        if accuracy is not None:
            overrides = {"accuracy": accuracy, **overrides}
        params = sc.build_parameters(overrides)
    except (SceneError, ParameterError) as e:
        raise click.ClickException(str(e)) from None
    out = out or Path("runs") / sc.name.replace(":", "_")
    out.mkdir(parents=True, exist_ok=True)
    total_minutes = sc.minutes if minutes is None else minutes
    snap_path = out / "snapshot.npz"

    metrics_state: dict = {}
    if resume:
        try:
            sim, extra = load_snapshot(snap_path)
        except SnapshotError as e:
            raise click.ClickException(f"--resume: {e}") from None
        if sim.params != params or sim.scene.name != sc.name or sim.seed != seed:
            raise click.ClickException(
                f"--resume: {snap_path} was written by another run (scene, seed or "
                "parameters differ); run without --resume or use another --out")
        metrics_state = extra.get("metrics", {})
    else:
        try:
            sim = Simulator(sc, params, seed=seed)
            for minutes in mix_at:
                sim.schedule_mix(minutes)
        except (PlacementError, ValueError) as e:
            raise click.ClickException(str(e)) from None
    recorder = MetricsRecorder(sim)
    recorder.load_state(metrics_state)
    recorder.maybe_sample()
    target = params.minutes_to_iterations(total_minutes)
    snap_every = (params.minutes_to_iterations(snapshot_every) if snapshot_every else None)
    frame_every = params.minutes_to_iterations(movie_every) or 1
    start = time.perf_counter()
    bar = tqdm(total=target, initial=min(sim.iteration, target), unit="it",
               disable=not progress, desc=sc.name, file=sys.stderr)
    with contextlib.ExitStack() as stack:
        film = None
        if movie:
            film = stack.enter_context(MovieWriter(out / f"movie.{movie_format}", sim,
                                                   width_px=movie_width,
                                                   flow_arrows=flow_arrows))
            film.add_frame(sim)
        while sim.iteration < target:
            sim.step()
            recorder.maybe_sample()
            bar.update(1)
            if sim.iteration % 200 == 0:
                bar.set_postfix(cells=sim.cells.n, Y=f"{sim.Y:.3f}", refresh=False)
            if film is not None and sim.iteration % frame_every == 0:
                film.add_frame(sim)
            if snap_every and sim.iteration % snap_every == 0 and sim.iteration < target:
                save_snapshot(sim, snap_path, extra={"metrics": recorder.state()})
    bar.close()
    wall = time.perf_counter() - start
    if not recorder.rows or recorder.rows[-1]["iteration"] != sim.iteration:
        recorder.sample()

    recorder.to_csv(out / "metrics.csv")
    save_snapshot(sim, out / "final.npz", extra={"metrics": recorder.state()})
    save_colony_png(sim, out / "colony.png", flow_arrows=flow_arrows)
    save_timeseries_png(recorder.table(), out / "timeseries.png",
                        title=f"{sc.name}, seed {seed}")
    summary = {"scene": sc.name, "seed": seed, "minutes": sim.minutes,
               "iterations": sim.iteration, "wall_seconds": round(wall, 3),
               **sim.describe(), "stage_seconds": sim.timing_report()}
    from .sim.io import atomic_write_text
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    c = sim.counts()
    click.echo(f"{sc.name}: {sim.minutes:.0f} min, {c['total']} cells (D={c['donor']} "
               f"R={c['recipient']} T={c['transconjugant']}), Y={sim.Y:.4f}, "
               f"{wall:.1f} s wall -> {out}/")


@main.command()
@click.option("--quick", is_flag=True, help="Fewer replicates (a few minutes).")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path),
              default=Path("runs/validation"), show_default=True, help="Output folder.")
@click.option("--seed-base", type=click.IntRange(min=0), default=1000, show_default=True,
              help="First replicate seed.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Simulations at a time (default 2; on a Ray cluster, as many as it has).")
@_backend_options
def validate(quick: bool, out: Path, seed_base: int, workers: int | None, backend: str,
             address: str | None) -> None:
    """Run the paper's validation experiments; print claim, figure, criterion, PASS/FAIL.

    A FAIL is a result, not an error: the command exits 0 once the table is written.
    """
    from .parallel import BackendError
    from .validation import run_validation

    try:
        run_validation(quick=quick, out=out, seed_base=seed_base, echo=click.echo,
                       workers=workers, backend=backend, address=address)
    except BackendError as e:
        raise click.ClickException(str(e)) from None


@main.command()
@click.argument("spec", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder (default: runs/sweep/NAME).")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Runs at a time (default: the CPU count; on a Ray cluster: its CPUs).")
@_backend_options
@click.option("--format", "fmt", type=click.Choice(["csv", "parquet", "both"]),
              default="csv", show_default=True, help="Results table format (parquet needs "
              "pyarrow).")
@click.option("--retry-failed/--keep-failed", default=True, show_default=True,
              help="Run again the runs that failed last time, or keep their failure.")
@click.option("--dry-run", is_flag=True, help="Check the spec, count the runs, run nothing.")
@click.option("--progress/--no-progress", default=True, show_default=True)
def sweep(spec: Path, out: Path | None, workers: int | None, backend: str,
          address: str | None, fmt: str, retry_failed: bool, dry_run: bool,
          progress: bool) -> None:
    """Run the sweep SPEC (TOML/YAML: scenes x grid x protocols x seeds); write one row
    per run (inputs and final metrics) to OUT/results.csv.

    Resumable: the same command again runs only the runs not yet in OUT/runs.jsonl.
    Exits 1 if a run failed (its error is in the table; the other runs are kept).
    """
    from .parallel import BackendError
    from .sweep import SweepError, load_spec, read_journal, run_sweep

    try:
        sp = load_spec(spec)
        if dry_run:
            target = out or Path("runs") / "sweep" / sp.name
            done = read_journal(target / "runs.jsonl")
            n_ok = sum(1 for r in sp.runs if done.get(r.key, {}).get("status") == "ok")
            click.echo(f"sweep {sp.name}: {len(sp.runs)} runs ({len(sp.scenes)} scenes); "
                       f"{n_ok} already done in {target}")
            return
        res = run_sweep(sp, out, backend=backend, workers=workers, address=address, fmt=fmt,
                        retry_failed=retry_failed, progress=progress, echo=click.echo)
    except (SweepError, BackendError) as e:
        raise click.ClickException(str(e)) from None
    if res.failed:
        sys.exit(1)


@main.command()
def scenes() -> None:
    """List the shipped scenes, one line each."""
    for name, path in sorted(shipped_scenes().items()):
        try:
            sc = load_scene(path)
            variants = sorted(sc.source.get("variants", {}))
            extra = f"  [variants: {', '.join(variants)}]" if variants else ""
            click.echo(f"{name:12s} {sc.description}{extra}")
        except SceneError as e:
            click.echo(f"{name:12s} (invalid: {e})")


@main.command()
@click.option("--markdown", is_flag=True, help="Print a Markdown table (as in the README).")
def params(markdown: bool) -> None:
    """List every parameter with its default, unit and meaning."""
    if markdown:
        click.echo("| name | default | unit | meaning |\n|---|---|---|---|")
    for name, default, unit, doc, paper in PARAMETER_TABLE:
        if markdown:
            mark = "" if paper else " *(not in the paper)*"
            click.echo(f"| `{name}` | {default} | {unit} | {doc}{mark} |")
        else:
            click.echo(f"{name:24s} {default:>10s}  {unit:22s} {doc}")


@main.command(context_settings={"ignore_unknown_options": True, "allow_extra_args": True,
                                "help_option_names": []})
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def train(args: tuple[str, ...]) -> None:
    """Train a policy: ENV_ID --algo ppo|dqn|sac [...] with SB3 (python -m training.train -h),
    or ENV_ID --algo ppo --backend rllib [...] with RLlib (python -m training.rllib_train -h)."""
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
    if backend == "rllib":
        from training.rllib_train import main as rllib_main

        rllib_main(argv)
    elif backend == "sb3":
        from training.train import main as train_main

        train_main(argv)
    else:
        raise click.ClickException(f"--backend {backend!r}: expected sb3 (default) or rllib")


@main.command()
@click.argument("env_id")
@click.option("--policies", default="untouched,schedule,heuristic,random", show_default=True,
              help="Comma-separated agent names (ppo:PATH for a trained model; trusted files).")
@click.option("--episodes", type=click.IntRange(min=1), default=15, show_default=True)
@click.option("--seed-base", type=click.IntRange(min=0), default=10_000, show_default=True,
              help="First held-out env seed (training uses seeds < 10000).")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path),
              default=Path("runs/evaluation"), show_default=True)
@click.option("--env-kwargs", default="{}", show_default=True, help="JSON dict of env kwargs.")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Episode batches at a time (results do not depend on it).")
@click.option("--references", default="untouched", show_default=True,
              help="Comma-separated baselines every policy is compared with, paired by seed "
                   "(e.g. untouched,schedule or untouched,constant:0).")
@_backend_options
def evaluate(env_id: str, policies: str, episodes: int, seed_base: int, out: Path,
             env_kwargs: str, workers: int, references: str, backend: str,
             address: str | None) -> None:
    """Run policies on the same held-out seeds; write episodes, summary and paired tables, chart."""
    from .evaluate import evaluate as run_evaluation
    from .parallel import BackendError

    names = [p.strip() for p in policies.split(",") if p.strip()]
    refs = [p.strip() for p in references.split(",") if p.strip()]
    try:
        run_evaluation(env_id, names, episodes=episodes, seed_base=seed_base, out=out,
                       env_kwargs=json.loads(env_kwargs), workers=workers, references=refs,
                       backend=backend, address=address, echo=click.echo)
    except BackendError as e:
        raise click.ClickException(str(e)) from None


if __name__ == "__main__":  # pragma: no cover
    main()
