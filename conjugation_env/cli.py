"""The ``conjugation-env`` command line.

``conjugation-env run SCENE`` runs a scene through the run service
(:mod:`conjugation_env.runs`: the metrics, the progress bar, the movie frames
and the snapshots are its observers) and writes, under ``--out``:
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

Other packages add commands as entry points of the group
:data:`COMMANDS_GROUP`: ``train`` and ``evaluate`` come from
:mod:`training.commands` that way, so this package never imports its consumers
(``agents``, ``training``); such a command is imported only when it is
invoked (``conjugation-env --help`` reads its help from its source).
"""

from __future__ import annotations

import ast
import contextlib
import importlib.util
import json
import math
import sys
import tempfile
import time
from collections.abc import Iterable
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from . import __version__
from .sim.params import MAX_MINUTES, PARAMETER_TABLE, ParameterError, Parameters
from .sim.scene import SceneError, load_scene, shipped_scenes
from .sim.snapshot import SnapshotError

if TYPE_CHECKING:
    from .runs import Observer, RunSpec
    from .sim.metrics import MetricsRecorder
    from .sim.scene import Scene
    from .sim.simulator import Simulator

__all__ = ["main", "backend_options", "check_output_folder", "CommandGroup", "COMMANDS_GROUP"]

#: The entry-point group through which other packages add sub-commands.
COMMANDS_GROUP = "conjugation_env.commands"


class CommandGroup(click.Group):
    """The built-in commands and those declared under :data:`COMMANDS_GROUP`: listed by
    name, imported only when invoked (a built-in command wins over a same-named one)."""

    def _declared(self) -> dict[str, EntryPoint]:
        return {ep.name: ep for ep in entry_points(group=COMMANDS_GROUP)
                if ep.name not in self.commands}

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*self.commands, *self._declared()})

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name in self.commands:
            return self.commands[name]
        ep = self._declared().get(name)
        if ep is None:
            return None
        try:
            return ep.load()
        except ImportError as e:
            raise click.ClickException(
                f"'{name}' comes from {ep.value}, which cannot be imported ({e}): install "
                "the package that provides it (pip install 'conjugation_env[train]')"
            ) from None

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """Click's command list, with the declared commands' help read from their
        source instead of importing them."""
        commands = {n: c for n, c in self.commands.items() if not c.hidden}
        for name, ep in self._declared().items():
            commands[name] = click.Command(name, help=_source_help(ep) or f"(from {ep.module})")
        if commands:
            limit = formatter.width - 6 - max(len(n) for n in commands)
            rows = [(n, commands[n].get_short_help_str(limit)) for n in sorted(commands)]
            with formatter.section("Commands"):
                formatter.write_dl(rows)


def _source_help(ep: EntryPoint) -> str:
    """The docstring of the function that ``ep`` names, read from its module's source
    file without importing anything ("" where the file or function is not found)."""
    top, *rest = ep.module.split(".")
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return ""
    if spec is None or spec.origin is None:
        return ""
    path = Path(spec.origin)
    for part in rest:
        sub = path.parent / part
        path = sub / "__init__.py" if sub.is_dir() else sub.with_suffix(".py")
    try:
        tree = ast.parse(path.read_text(encoding="utf-8"))
    except (OSError, SyntaxError, ValueError):
        return ""
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == ep.attr:
            return ast.get_docstring(node) or ""
    return ""


class _Minutes(click.ParamType):
    """A number of simulated minutes in (0, MAX_MINUTES] (``zero_ok``: [0, MAX_MINUTES])."""

    name = "minutes"

    def __init__(self, zero_ok: bool = False) -> None:
        self.zero_ok = zero_ok

    def convert(self, value, param, ctx):
        try:
            x = float(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not a number of minutes", param, ctx)
        if not math.isfinite(x) or x < 0 or (x == 0 and not self.zero_ok) or x > MAX_MINUTES:
            self.fail(f"{value!r}: expected a number in {'[' if self.zero_ok else '('}0, "
                      f"{MAX_MINUTES:g}] (simulated minutes)", param, ctx)
        return x


@click.group(cls=CommandGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="conjugation-env")
def main() -> None:
    """Agent-based simulation of bacterial conjugation (the DiSCUS model)."""


_BACKEND_CHOICE = click.Choice(["process", "ray"])


def backend_options(fn):
    """The ``--backend`` and ``--address`` options, shared by sweep, validate and
    evaluate (:mod:`training.commands`)."""
    fn = click.option("--address", default=None, metavar="ADDR",
                      help="Ray cluster to use with --backend ray ('auto', HOST:6379 or "
                      "ray://HOST:10001); default: start a local Ray instance.")(fn)
    fn = click.option("--backend", type=_BACKEND_CHOICE, default="process", show_default=True,
                      help="Where runs go: a local process pool, or Ray (pip install "
                      "'conjugation_env[ray]').")(fn)
    return fn


def check_output_folder(out: Path, files: Iterable[str] = (), *, option: str = "--out",
                        error: type[Exception] = click.ClickException) -> Path:
    """Make the folder ``out`` (with its parents) and check, before any work, that the
    files ``files`` (names under ``out``) can be written there; return ``out``.

    A file is created in ``out`` and removed again (permission bits alone do not
    tell, e.g. for root or on a read-only file system), and none of ``files`` may be
    a folder.  A problem raises ``error`` with one line naming ``option`` and the path.
    """
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise error(f"{option} {out}: is a file, not a folder") from None
    except NotADirectoryError:
        blocker = next((p for p in (*reversed(out.parents), out) if p.is_file()), out)
        raise error(f"{option} {out}: cannot make this folder: {blocker} is a file") from None
    except OSError as e:
        raise error(f"{option} {out}: cannot make this folder ({e.strerror})") from None
    try:
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-check-"):
            pass
    except OSError as e:
        raise error(f"{option} {out}: cannot write in this folder ({e.strerror})") from None
    for name in files:
        if (out / name).is_dir():
            raise error(f"{option} {out}: {out / name} is a folder, where the output file "
                        f"{name} goes; remove it or choose another {option}")
    return out


#: The files ``run`` writes under ``--out`` (and, with the options, the movie and
#: ``snapshot.npz``).
RUN_FILES = ("metrics.csv", "final.npz", "colony.png", "timeseries.png", "summary.json")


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
              help="Also write snapshot.npz every this many simulated minutes (a snapshot "
              "rebuilds the physics space, so the run's details, not its statistics, differ "
              "from a run without snapshots; README, 'Determinism and snapshots').")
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
        movie_format: str, flow_arrows: bool, progress: bool) -> None:
    """Run SCENE (a shipped scene name, NAME:VARIANT, or a scene file)."""
    from .runs import Observer
    from .runs import run as run_to_end
    from .sim.metrics import MetricsRecorder
    from .sim.physics import SubstepBudgetError

    spec, sc, params = _run_spec(scene, assignments, accuracy, seed, minutes, mix_at)
    out = out or Path("runs") / sc.name.replace(":", "_")
    files = [*RUN_FILES, *([f"movie.{movie_format}"] if movie else []),
             *(["snapshot.npz"] if snapshot_every else [])]
    check_output_folder(out, files)
    snap_path = out / "snapshot.npz"
    sim, metrics_state = _simulator(spec, params, snap_path, resume)
    recorder = MetricsRecorder(sim)
    recorder.load_state(metrics_state)
    try:
        target = spec.end_iteration(sim)
    except ParameterError as e:  # e.g. a resumed snapshot past what the run may reach
        raise click.ClickException(str(e)) from None
    # in this order at each iteration: sample, progress, frame, then the snapshot (it
    # holds the samples so far)
    observers = [Observer(lambda _: recorder.sample_once(), minutes=recorder.interval,
                          at_end=True)]
    start = time.perf_counter()
    with contextlib.ExitStack() as stack:
        if progress:
            observers.append(_progress_bar(stack, sim, target, sc.name))
        if movie:
            observers.append(_movie(stack, sim, out / f"movie.{movie_format}", movie_every,
                                    movie_width, flow_arrows))
        if snapshot_every and sim.params.minutes_to_iterations(snapshot_every):
            observers.append(_snapshots(sim, recorder, snapshot_every, target, snap_path))
        try:
            run_to_end(sim, observers, until=target)
        except SubstepBudgetError as e:
            raise click.ClickException(f"stopped at iteration {sim.iteration}: {e}") from None
    _write_outputs(sim, recorder, out, time.perf_counter() - start, flow_arrows)


def _run_spec(scene: str, assignments: tuple[str, ...], accuracy: str | None, seed: int,
              minutes: float | None, mix_at: tuple[float, ...]
              ) -> tuple[RunSpec, Scene, Parameters]:
    """``(RunSpec, Scene, Parameters)`` of ``conjugation-env run``'s arguments (a bad
    scene or parameter is a one-line error)."""
    from .runs import RunSpec

    try:
        sc = _load_scene(scene)
        overrides = dict(Parameters.parse_assignment(a) for a in assignments)
        if accuracy is not None:
            overrides = {"accuracy": accuracy, **overrides}
        params = sc.build_parameters(overrides)
        spec = RunSpec(sc, overrides, seed=seed, minutes=minutes, mix_at=mix_at)
    except (SceneError, ValueError) as e:  # ParameterError is a ValueError
        raise click.ClickException(str(e)) from None
    return spec, sc, params


def _load_scene(scene: str) -> Scene:
    """:func:`load_scene`; a variant of a scene that has none is refused as such."""
    try:
        return load_scene(scene)
    except SceneError as e:
        base, sep, _ = scene.rpartition(":")
        if not sep or Path(scene).exists():
            raise
        try:
            has_variants = bool(load_scene(base).source.get("variants"))
        except SceneError:
            raise e from None
        if has_variants:
            raise
        raise SceneError(f"no scene {scene!r}: scene {base!r} has no variants; run it as "
                         f"{base!r} ('conjugation-env scenes' lists the scenes with variants)"
                         ) from None


def _simulator(spec: RunSpec, params: Parameters, snap_path: Path, resume: bool
               ) -> tuple[Simulator, dict[str, Any]]:
    """``(simulator, metrics state)``: fresh from ``spec``, or with ``resume`` continued
    from ``snap_path`` (which must come from the same scene, seed and parameters)."""
    from .sim.simulator import PlacementError
    from .sim.snapshot import load_snapshot

    if not resume:
        try:
            return spec.simulator(spec.scene), {}
        except (PlacementError, ValueError) as e:
            raise click.ClickException(str(e)) from None
    try:
        sim, extra = load_snapshot(snap_path)
    except SnapshotError as e:
        raise click.ClickException(f"--resume: {e}") from None
    if sim.params != params or sim.scene.name != spec.scene.name or sim.seed != spec.seed:
        raise click.ClickException(
            f"--resume: {snap_path} was written by another run (scene, seed or "
            "parameters differ); run without --resume or use another --out")
    return sim, extra.get("metrics", {})


def _progress_bar(stack: contextlib.ExitStack, sim: Simulator, target: int, name: str
                  ) -> Observer:
    """An observer that moves a progress bar (stderr) every iteration; cell count and
    Y every 200 iterations, and those of the final state when the bar closes."""
    from tqdm import tqdm

    from .runs import Observer

    bar = tqdm(total=target, initial=min(sim.iteration, target), unit="it", desc=name,
               file=sys.stderr)

    def show_state() -> None:
        bar.set_postfix(cells=sim.cells.n, Y=f"{sim.Y:.4f}", refresh=False)

    def close() -> None:
        show_state()
        bar.close()

    stack.callback(close)

    def advance(sim: Simulator) -> None:
        bar.update(sim.iteration - bar.n)
        if sim.iteration % 200 == 0:
            show_state()

    return Observer(advance, iterations=1, at_start=False)


def _movie(stack: contextlib.ExitStack, sim: Simulator, path: Path, every: float, width: int,
           flow_arrows: bool) -> Observer:
    """An observer that adds a movie frame every ``every`` simulated minutes (whole
    iterations, at least one), after a first frame of the state now."""
    from .runs import Observer
    from .sim.render import MovieWriter

    film = stack.enter_context(MovieWriter(path, sim, width_px=width,
                                           flow_arrows=flow_arrows))
    film.add_frame(sim)
    return Observer(film.add_frame, iterations=sim.params.minutes_to_iterations(every) or 1,
                    at_start=False)


def _snapshots(sim: Simulator, recorder: MetricsRecorder, every: float, target: int,
               path: Path) -> Observer:
    """An observer that writes ``path`` every ``every`` simulated minutes (multiples of
    that many whole iterations), except at the run's last iteration ``target``.

    A snapshot rebuilds the physics space from the state, so its iterations are
    part of the trajectory: a resumed run continues exactly like an unbroken one.
    """
    from .runs import Observer
    from .sim.snapshot import save_snapshot

    def save(sim: Simulator) -> None:
        if sim.iteration < target:
            save_snapshot(sim, path, extra={"metrics": recorder.state()})

    return Observer(save, iterations=sim.params.minutes_to_iterations(every), at_start=False)


def _write_outputs(sim: Simulator, recorder: MetricsRecorder, out: Path, wall: float,
                   flow_arrows: bool) -> None:
    """Write ``metrics.csv``, ``final.npz``, the two pictures and ``summary.json``
    under ``out``, and say where in one line."""
    from .sim.io import atomic_write_text
    from .sim.render import save_colony_png, save_timeseries_png
    from .sim.snapshot import save_snapshot

    name = sim.scene.name
    recorder.to_csv(out / "metrics.csv")
    save_snapshot(sim, out / "final.npz", extra={"metrics": recorder.state()})
    save_colony_png(sim, out / "colony.png", flow_arrows=flow_arrows)
    save_timeseries_png(recorder.table(), out / "timeseries.png",
                        title=f"{name}, seed {sim.seed}")
    summary = {"scene": name, "seed": sim.seed, "minutes": sim.minutes,
               "iterations": sim.iteration, "wall_seconds": round(wall, 3),
               **sim.describe(), "stage_seconds": sim.timing_report()}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    c = sim.counts()
    click.echo(f"{name}: {sim.minutes:.0f} min, {c['total']} cells (D={c['donor']} "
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
@backend_options
def validate(quick: bool, out: Path, seed_base: int, workers: int | None, backend: str,
             address: str | None) -> None:
    """Run the paper's validation experiments; print claim, figure, criterion, PASS/FAIL.

    A FAIL is a result, not an error: the command exits 0 once the table is written.
    """
    from .parallel import BackendError
    from .validation import run_validation

    check_output_folder(out, ("summary.csv", "summary.md", "results.json"))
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
@backend_options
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
        target = out or Path("runs") / "sweep" / sp.name
        if dry_run:
            done = read_journal(target / "runs.jsonl")
            n_ok = sum(1 for r in sp.runs if done.get(r.key, {}).get("status") == "ok")
            click.echo(f"sweep {sp.name}: {len(sp.runs)} runs ({len(sp.scenes)} scenes); "
                       f"{n_ok} already done in {target}")
            return
        check_output_folder(target, ("results.csv", "results.parquet", "spec.json",
                                     "runs.jsonl"))
        res = run_sweep(sp, target, backend=backend, workers=workers, address=address, fmt=fmt,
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


if __name__ == "__main__":  # pragma: no cover
    main()
