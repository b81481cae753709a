"""6. The reference code side by side (scenes ``reference_pipe`` and ``reference_surface``).

Claims: the statistics of the reference code's own runs
(``conjugation_env/validation/reference/``: DiSCUS commit 79d1dd6, its pipe as
shipped over 12 replicates of 900 min sampled every 5 min, and a donor/recipient
surface with the paper's parameters over 20 replicates of 400 min sampled every
minute), each measured on this simulator with the reference's definitions
(:mod:`..reference_stats`) at the reference's sample times (the sample at minute
t after the physics step of iteration ceil(4.5 t)).  One row per statistic:
``Rpipe-NAME`` and ``Rsurf-NAME`` for the time series, the same for the per-run
scalars (``Rpipe-t_full``, ``Rsurf-first_T_time``, ...), which are judged only in
runs as long as the reference's.

Set-up (from the reference code and its statistics' README unless marked ours):
the scenes reproduce the reference's window, walls, populations, regions,
whole-degree random angles, birth length and parameters (see each scene's
comment), with this project's own mechanics (capsules, damping, wall friction,
the compression guard, one substep: the point is to compare them).  Full: 12 pipe
replicates x 900 min and 20 surface replicates x 400 min, as the reference;
quick: 2 x 600 and 2 x 300 min (ours, a smoke test).

Criterion (given by the issue, fixed before any comparison was run): at each
sample time t > 0 where both have a value, the replicate mean m_p of this
simulator lies within the reference's [min, max] and |m_p - m_r| <= 2 sqrt(s_p^2
/ n_p + s_r^2 / n_r) + 0.1 |m_r|.  A statistic PASSes if this holds at a share of
the sample times of at least min(s, 0.95) - 0.05, s the share the reference holds
against itself (the mean of one half of its replicates against the other half's
mean and sd and the whole range, both ways): "at every time" would fail a model
identical to the reference by chance (a band of 2 standard errors at each of up to
400 times), so the verdict is calibrated on the reference's own chance failures
(ours; the per-time test is the issue's).  A scalar must hold.  Details, t = 0 and
times of zero reference spread: :mod:`..reference_tables`.  ``measured`` gives the
share of times that hold, the worst time, and the reference's own share.

Left out: ``ite``, ``t_actual``, ``growth_phase`` (the sample grid: identical by
construction, checked by the tests); ``vel_b_bodypos`` (the reference's body sits
at a pole; this project's body is the cell's centre, so it would be ``vel_b``);
the scalars ``n_initial`` (the set-up), ``wall_s``, ``cpu_s``, ``sampling_s``
(the reference code's run times), the surface's ``N_300`` ... ``conj_400`` and
``n_conj_events_400`` (the time series at 300 and 400 min, judged there) and
``first_T_time_censored`` (the same as ``first_T_time``, which counts a run
without a transconjugant as later than any time).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ...checks import integer, number
from ...runs import Observer, RunSpec, run, sample_iteration
from ...sim import load_scene
from ..reference_stats import (
    PIPE_SCALARS,
    PIPE_SERIES,
    SURFACE_SCALARS,
    SURFACE_SERIES,
    Recorder,
)
from ..reference_tables import (
    KINDS,
    Band,
    band_of,
    fmt_band,
    judge,
    passes,
    scalars,
    self_check,
    summary,
)
from ..registry import Evaluation, Experiment, Task, register, run_seconds, seeds, select
from ..report import pyplot, row, save_figure

__all__ = ["Sizes", "FULL", "QUICK", "simulate", "tasks", "evaluate", "describe", "IDS",
           "DEFINITIONS"]

SCENES = {"pipe": "reference_pipe", "surface": "reference_surface"}
PREFIX = {"pipe": "Rpipe", "surface": "Rsurf"}
SERIES = {"pipe": PIPE_SERIES, "surface": SURFACE_SERIES}
SCALARS = {"pipe": PIPE_SCALARS, "surface": SURFACE_SCALARS}
FIGURES = {"pipe": "reference_pipe.png", "surface": "reference_surface.png"}
#: Headline times of the side-by-side tables (minutes).
HEADLINE = {"pipe": (300.0, 600.0, 900.0), "surface": (300.0, 400.0)}
#: Seconds for a run of so many simulated minutes on an idle 2-core machine.
REFERENCE_COST = {"pipe": (2.2, 900.0), "surface": (0.9, 400.0)}
#: Statistics drawn in the figures.
DRAWN = {"pipe": ("N", "washed", "density_centre", "ordering", "mean_length", "blocked_frac",
                  "overlap_frac", "vel_b_20"),
         "surface": ("N", "T", "Y", "conj", "mean_length", "blocked_frac", "overlap_frac",
                     "max_radius")}
EXPERIMENT_TEXT = {"pipe": "reference code side by side (reference_pipe)",
                   "surface": "reference code side by side (reference_surface)"}
#: What each statistic is (the reference README's definitions, shortened).
DEFINITIONS = {
    "N": "living cells", "washed": "cumulative washed-out cells",
    "total_produced": "N + washed", "divisions": "cumulative divisions",
    "conj": "cumulative conjugations",
    "density": "outline area clipped to x 150-450, y 42.5-107.5, over that area",
    "density_centre": "area of the cells centred in x 150-450 over that area",
    "n_region": "cells centred in x 150-450",
    "ordering": "mean |cos| of the cell axes to the x axis",
    "ordering_region": "mean |cos| to the x axis of the cells centred in x 150-450",
    "mean_length": "mean tip-to-tip length", "max_length": "largest tip-to-tip length",
    "blocked_frac": "share of cells touching >= 5 shapes (the growth rule)",
    "blocked_frac_region": "the same among the cells centred in x 150-450",
    "mean_touching": "mean number of shapes (cells, walls) a cell touches",
    "overlap_frac": "overlapping area over cell area",
    "max_cell_overlap_frac": "largest share of one cell's area overlapped",
    "n_wall_penetrating": "cells reaching more than 0.5 beyond a wall surface",
    "max_wall_penetration": "deepest reach beyond a wall surface",
    "n_beyond_wall_axis": "cell centres beyond a wall's centre line",
    "n_outside_window": "cell centres outside the window",
    "vel_a": "intercept a of v_x = a + b (x - 300) from 5-min displacements",
    "vel_b": "velocity gradient b of v_x = a + b (x - 300) from 5-min displacements",
    "vel_n": "cells in the 5-min velocity fit",
    "vel_a_20": "intercept a from 20-min displacements",
    "vel_b_20": "velocity gradient b from 20-min displacements",
    "vel_n_20": "cells in the 20-min velocity fit",
    "growth_rate_100": "[ln M(t) - ln M(t - 100)]/100 with M = N + washed",
    "prod_rate_100": "cells produced over the last 100 min per living cell per min",
    "washed_left": "cumulative washed out at the left end",
    "washed_right": "cumulative washed out at the right end",
    "D": "donors", "R": "recipients", "T": "transconjugants", "Y": "Y = T/(R+T)",
    "washed_D": "washed-out donors", "washed_R": "washed-out recipients",
    "washed_T": "washed-out transconjugants",
    "conj_from_D": "cumulative conjugations from donors",
    "conj_from_T": "cumulative conjugations from transconjugants",
    "n_conjugating": "cells joined by a pilus",
    "max_radius": "largest distance of a cell centre from the window's centre",
    "t_full": "first sample with density >= 80 % of the run's maximum (min)",
    "density_max": "the run's largest density",
    "t_washout_start": "minute of the first removal",
    "t_washout_start_sample": "first sample after a removal (min)",
    "n_washed_at_ite1": "cells removed at the first iteration",
    "t_washout_start_after_ite1": "minute of the first removal after the first iteration",
    "t_washout_sustained": "first sample from which every 25-min block holds a removal (min)",
    "n_final": "living cells at the end", "washed_final": "washed-out cells at the end",
    "vel_b_pooled_450_900": "one velocity-gradient fit over every 5-min displacement "
                            "in 450-900 min",
    "vel_b_pooled_600_900": "one velocity-gradient fit over every 5-min displacement "
                            "in 600-900 min",
    "vel_b_20_mean_600_900": "mean of vel_b_20 over the samples in 600-900 min",
    "first_T_time": "minute of the first conjugation (no transconjugant: later than all)",
    "first_T_sample": "first sample with a conjugation (min)",
}
#: Every row id, in report order.
IDS = tuple(f"{PREFIX[k]}-{s}" for k in KINDS for s in (*SERIES[k], *SCALARS[k]))


@dataclass(frozen=True)
class Sizes:
    """Replicates and simulated minutes of the pipe and the surface runs (minutes at
    most the reference's: 900 and 400)."""

    pipe_replicates: int = 12
    pipe_minutes: float = 900.0
    surface_replicates: int = 20
    surface_minutes: float = 400.0

    def __post_init__(self) -> None:
        for kind in KINDS:
            integer(f"reference {kind}_replicates", getattr(self, f"{kind}_replicates"), lo=1)
            number(f"reference {kind}_minutes", getattr(self, f"{kind}_minutes"), lo=0,
                   lo_open=True, hi=KINDS[kind][1], unit="minutes")

    def of(self, kind: str) -> tuple[int, float]:
        """``(replicates, minutes)`` of ``kind``."""
        return getattr(self, f"{kind}_replicates"), getattr(self, f"{kind}_minutes")


FULL = Sizes()
QUICK = Sizes(pipe_replicates=2, pipe_minutes=600.0, surface_replicates=2,
              surface_minutes=300.0)


def simulate(kind: str, seed: int, minutes: float, *,
             overrides: Mapping[str, Any] | None = None,
             count: int | None = None) -> dict[str, Any]:
    """One run of ``kind`` for ``minutes``: the reference statistics at every sample
    time (see :class:`~..reference_stats.Recorder`).  ``overrides`` sets parameters
    and ``count`` replaces every population's starting count (side-by-side studies of
    other settings; the validation runs the scenes as shipped)."""
    _, end, interval = KINDS[kind]
    scene = load_scene(SCENES[kind])
    if count is not None:
        scene = replace(scene, populations=tuple(replace(p, count=count)
                                                 for p in scene.populations))
    sim = RunSpec(scene, dict(overrides or {}), seed=seed, minutes=minutes).simulator()
    rec = Recorder(sim, kind, interval, end)
    observers = [Observer(rec.sample, minutes=interval)]
    if kind == "surface":
        observers.append(Observer(rec.watch, iterations=1))
    run(sim, observers, until=sample_iteration(sim.params, minutes))
    return {"kind": kind, "seed": seed, **rec.result(sim)}


def tasks(sizes: Sizes, seed_base: int) -> list[Task]:
    """One task per kind and replicate, keyed ``(kind, seed)``."""
    out = []
    for kind in KINDS:
        n, minutes = sizes.of(kind)
        out += [Task((kind, s), simulate, dict(kind=kind, seed=s, minutes=minutes),
                     run_seconds(REFERENCE_COST[kind], minutes)) for s in seeds(seed_base, n)]
    return out


# --------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------
def _bands(runs: list[dict[str, Any]], kind: str) -> tuple[dict[str, Band], dict[str, Band]]:
    """The run's bands: per-time statistics and scalars."""
    t = np.asarray(runs[0]["t"], dtype=float)
    m = min(len(r["t"]) for r in runs)
    series = {s: band_of(t[:m], np.array([np.asarray(r["series"][s], float)[:m]
                                          for r in runs])) for s in SERIES[kind]}
    one = np.array([math.nan])
    sc = {s: band_of(one, np.array([[r["scalars"][s]] for r in runs], dtype=float))
          for s in SCALARS[kind]}
    return series, sc


def _measured(verdict, ref: Band, mine: Band, calib: tuple[float, bool] | None) -> str:
    """The ``measured`` text of a row."""
    if verdict.worst is None:
        return "no time with values on both sides"
    t = verdict.t[verdict.worst]
    k_r, k_p = (ref.at(t), mine.at(t)) if math.isfinite(t) else (0, 0)
    where = f"t = {t:g} min: " if math.isfinite(t) else ""
    text = (f"holds at {int(verdict.ok.sum())}/{len(verdict.ok)} times "
            f"({100 * verdict.share:.0f} %); worst {where}this simulator "
            f"{fmt_band(mine, k_p)} vs reference {fmt_band(ref, k_r)}"
            if math.isfinite(t) else
            f"this simulator {fmt_band(mine, k_p)} vs reference {fmt_band(ref, k_r)}")
    if calib is not None:
        text += f"; reference against itself: {100 * calib[0]:.0f} % of times"
    return text


CRITERION = ("at each sample time 0 < t <= the run's end: this simulator's replicate mean "
             "within the reference's [min, max] and |m_p - m_r| <= 2 sqrt(s_p^2/n_p + "
             "s_r^2/n_r) + 0.1 |m_r|; holds at a share of the times >= min(s, 0.95) - 0.05, "
             "s the share the reference holds against itself")
SCALAR_CRITERION = ("this simulator's replicate mean within the reference's [min, max] and "
                    "|m_p - m_r| <= 2 sqrt(s_p^2/n_p + s_r^2/n_r) + 0.1 |m_r|")


def _rows(kind: str, sizes: Sizes, series: dict[str, Band], sc: dict[str, Band],
          calib: dict[str, tuple[float, bool]]) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The rows of ``kind`` and their verdicts."""
    n, minutes = sizes.of(kind)
    n_ref, end, _ = KINDS[kind]
    ref, ref_sc = summary(kind), scalars(kind)
    source = f"reference code statistics ({kind}, {n_ref} replicates)"
    reps = f"{n} (reference {n_ref})"
    rows, verdicts = [], {}
    for s in SERIES[kind]:
        v = judge(ref[s], series[s], t_max=minutes)
        verdicts[s] = v
        rows.append(row(f"{PREFIX[kind]}-{s}", EXPERIMENT_TEXT[kind],
                        f"{s} ({DEFINITIONS[s]}) follows the reference code's {kind} runs",
                        _measured(v, ref[s], series[s], calib.get(s)), CRITERION,
                        passes(v, calib[s][0] if s in calib else None),
                        replicates=reps, figure=FIGURES[kind], source=source))
    if minutes >= end - 1e-9:
        for s in SCALARS[kind]:
            v = judge(ref_sc[s], sc[s], skip_zero=False)
            verdicts[s] = v
            rows.append(row(f"{PREFIX[kind]}-{s}", EXPERIMENT_TEXT[kind],
                            f"{s} ({DEFINITIONS[s]}) as in the reference code's {kind} runs",
                            _measured(v, ref_sc[s], sc[s], None), SCALAR_CRITERION,
                            passes(v, None),
                            replicates=reps, source=source, figure=FIGURES[kind]))
    return rows, verdicts


def _table(kind: str, sizes: Sizes, series: dict[str, Band], sc: dict[str, Band],
           verdicts: dict[str, Any], calib: dict[str, tuple[float, bool]]) -> str:
    """The side-by-side table of ``kind`` (Markdown)."""
    _, minutes = sizes.of(kind)
    times = [t for t in HEADLINE[kind] if t <= minutes + 1e-9] or [minutes]
    ref, ref_sc = summary(kind), scalars(kind)
    head = ["statistic", *(f"{w} {t:g} min" for t in times for w in ("reference", "this")),
            "verdict (times held; reference vs itself)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in SERIES[kind]:
        cells = [fmt_band(b, b.at(t)) for t in times for b in (ref[s], series[s])]
        v = verdicts[s]
        c = calib.get(s)
        ok = passes(v, c[0] if c else None)
        lines.append("| " + " | ".join([s, *cells, (
            f"{'PASS' if ok else 'FAIL'} ({100 * v.share:.0f} %"
            + (f"; {100 * c[0]:.0f} %" if c else "") + ")")]) + " |")
    for s in SCALARS[kind]:
        if s in verdicts:
            v = verdicts[s]
            lines.append("| " + " | ".join(
                [s, fmt_band(ref_sc[s], 0), fmt_band(sc[s], 0), *([""] * (2 * len(times) - 2)),
                 "PASS" if passes(v, None) else "FAIL"]) + " |")
    return "\n".join(lines)


def _draw(kind: str, series: dict[str, Band], minutes: float, path: Path) -> None:
    """The drawn statistics over time: reference and this simulator (mean +- sd)."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 4, figsize=(16, 7))
    ref = summary(kind)
    for ax, s in zip(axes.ravel(), DRAWN[kind], strict=True):
        for band, label in ((ref[s], "reference code"), (series[s], "this simulator")):
            sel = band.t <= minutes + 1e-9
            t, m, sd = band.t[sel], band.mean[sel], np.nan_to_num(band.sd[sel])
            line, = ax.plot(t, m, label=label)
            ax.fill_between(t, m - sd, m + sd, alpha=0.2, color=line.get_color())
        ax.set(xlabel="minutes", title=s)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"{SCENES[kind]}: the reference code's statistics and this simulator's "
                 "(mean ± sd over replicates)")
    fig.tight_layout()
    save_figure(fig, path)


def evaluate(sizes: Sizes, results: Mapping[tuple[Any, ...], Any], out: Path) -> Evaluation:
    """One row per statistic of each kind, the figures and the side-by-side tables."""
    rows: list[dict[str, Any]] = []
    notes = [_departures()]
    for kind in KINDS:
        runs = select(results, kind)
        if not runs:
            continue
        _, minutes = sizes.of(kind)
        series, sc = _bands(runs, kind)
        calib = self_check(kind, minutes)
        kind_rows, verdicts = _rows(kind, sizes, series, sc, calib)
        rows += kind_rows
        _draw(kind, series, minutes, out / FIGURES[kind])
        failing_self = sorted(s for s in SERIES[kind] if s in calib and not calib[s][1])
        notes.append(
            f"**6. Reference code side by side: {SCENES[kind]}** ({len(runs)} replicates, "
            f"{minutes:g} min; {sum(r['result'] == 'PASS' for r in kind_rows)} of "
            f"{len(kind_rows)} statistics pass). Each cell: mean ± sd [min, max] over "
            "replicates. The criterion applied to the reference against itself (the mean of "
            "one half of its replicates against the other half's mean and sd and the whole "
            "range, both ways) does not hold at every time for "
            f"{len(failing_self)} of {len(SERIES[kind])} time series ("
            + ", ".join(failing_self) + "): with a band of 2 standard errors at each of "
            "many sample times, a model identical to the reference misses some times by "
            "chance, so each statistic must hold at a share of times of at least its "
            "reference's own share (at most 95 %) less 5 points.\n\n"
            + _table(kind, sizes, series, sc, verdicts, calib))
    return Evaluation(rows, notes)


def _departures() -> str:
    """Where this simulator departs from the reference code on purpose, and the
    expected size of each effect on the statistics."""
    return (
        "**6. Reference code side by side: expected effects of the deliberate "
        "departures.** Conjugation trial: the reference succeeds with 1/(1/p + 1) "
        "(p_d 0.001: -0.1 %; p_t1 0.02: -2.0 %; p_t2 0.05: -4.8 % against a Bernoulli(p) "
        "trial) and a success that picks a wall is wasted (no walls on the surface): this "
        "simulator's transfer rates are expected higher by 0.1 % (conj_from_D), 2-5 % "
        "(conj_from_T), about 2 % (conj, T, Y: both sources mixed) and first_T_time earlier "
        "by about 0.1 %: well within the criterion's 10 %. Cell outline: a capsule (area "
        "10 L - 21.5) instead of the reference's chamfered polygon (10 L - 16; a 15 x 10 "
        "rectangle, area 150, before the first growth): density, density_centre and the "
        "overlap statistics are expected lower by about 2.6 % at the channel's mean length "
        "(22.7) for the same arrangement, 14 % at t = 0 (not judged). Wash-out tests the "
        "centre, the reference its body point (0-15 from the centre along the axis, on "
        "either side): no change of the washed counts on average. Growth stops at full "
        "length in this simulator, while the reference lets a conjugating cell grow on "
        "(max_length 32-34 there): max_length cannot exceed 30 here. The mechanics "
        "(damping, wall friction, the compression guard, one substep) are this "
        "simulator's own: they are what the comparison measures.")


def describe(sizes: Sizes) -> str:
    """The parameter choices of a run with ``sizes``."""
    return (f"6. `reference_pipe` ({sizes.pipe_replicates} replicates x "
            f"{sizes.pipe_minutes:g} min, samples every 5 min) and `reference_surface` "
            f"({sizes.surface_replicates} x {sizes.surface_minutes:g} min, every minute): "
            "the reference code's own set-ups (window, walls, populations placed as it "
            "places them, its parameters) with this simulator's mechanics defaults; its "
            "statistics with the reference's definitions at the reference's sample times, "
            "judged against the reference's tables (package data, DiSCUS commit 79d1dd6). "
            "Deviations: capsule outlines and centre-based wash-out (the reference: "
            "polygons with the body at a pole); t = 0 is not judged (the placement).")


EXPERIMENT = register(Experiment(
    name="reference", number=6, ids=IDS, full=FULL, quick=QUICK,
    tasks=tasks, evaluate=evaluate, describe=describe, claims=__doc__ or ""))
