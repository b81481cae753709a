"""The reference code's statistics, measured on this project's simulator with the same definitions.

``conjugation_env/validation/reference/README.md`` defines the statistics of the
reference code's own runs (DiSCUS, commit 79d1dd6): its pipe and a donor/recipient
surface.  :class:`Recorder` measures the same statistics on a run of the scenes
``reference_pipe`` and ``reference_surface``, at the same times (an
:class:`~conjugation_env.runs.Observer` every 5 or 1 minutes: the sample at minute
t after the physics step of iteration ``ceil(4.5 t)``); the pure functions below
compute each one from arrays, so that they can be checked on colonies whose
answer is known.  Lengths are lattice units, areas their squares, times
simulated minutes, speeds lattice units per minute.

Definitions (the reference README's; "ours" where it leaves a choice):

* ``density``: area of the cell outlines clipped to the box x 150-450, y
  42.5-107.5, over the box's area (overlaps count twice); exact
  (:func:`~.capsules.capsule_box_areas`).  ``density_centre``: the full area of
  the cells whose centre lies in the box (``150 <= x < 450``), over the same area.
* ``overlap_frac``: the summed overlap area of every pair of cells (each pair
  once) over the total cell area; ``max_cell_overlap_frac``: the largest share of
  one cell's area that overlaps other cells (exact,
  :func:`~.capsules.capsule_pair_areas`).  The reference's own runs fix the
  pair-once reading: its t = 0 value, 0.041 +- 0.008, is that of its initial
  placement counted this way (0.039), not counted per cell (0.082).
* ``blocked_frac`` (touching >= ``max_overlap`` shapes), ``mean_touching``: the
  shapes (cells and walls) each cell touches in the contacts of the last physics
  step, the count the growth rule reads.  At t = 0 no step has run: 0.
* ``n_wall_penetrating``: cells reaching more than 0.5 beyond a wall's surface
  (``wall radius + width - distance between the axes``); ``max_wall_penetration``
  the deepest reach (0 when none reaches).  ``n_beyond_wall_axis`` (ours: the
  README does not define it): centres beyond a wall's centre line;
  ``n_outside_window``: centres outside the window.
* ``vel_a, vel_b, vel_n``: least-squares fit ``v_x = a + b (x - 300)`` over the
  cells alive in this and the previous sample (a grown cell is the same cell,
  daughters are new), ``v_x`` their displacement over the elapsed simulated time
  (ours: the sample grid's 22 or 23 iterations, not a nominal 5 min), ``x`` the
  mean of the two centres, cells with ``|x - 300| < 250``; ``_20``: the same over
  the sample 20 min earlier (always 90 iterations).
* ``growth_rate_100 = [ln M(t) - ln M(t - 100)]/100``, ``M = N + washed``;
  ``prod_rate_100``: ``M(t) - M(t - 100)`` over 100 min and over the mean of N at
  the samples from t - 100 to t (the reference's own values fix that mean).
* ``washed_left``, ``washed_right``: by the side of the window the cell's centre
  was on at the previous sample (a cell moves a few units in 5 min).
* surface: ``D``, ``R``, ``T`` by role, ``Y = T/(R+T)``, ``conj`` cumulative
  conjugations and ``conj_from_D``/``conj_from_T`` by the giver's role (the
  giver's strain: transconjugants are of the recipients' strain),
  ``n_conjugating``, ``max_length``, ``ordering`` of all cells, ``max_radius``
  (ours: the README does not define it) the largest distance of a centre from the
  window's centre (the reference's t = 0 value, 94.6 +- 1.1, is that of its
  placement: 93.4), ``overlap_frac`` every 10 min as the reference measured it.

Scalars per run: ``t_full`` (first sample with density >= 80 % of the run's
maximum), ``density_max``, ``t_washout_start`` (minute of the first removal, at
iteration precision: ``ite/4.5`` with the reference's 1-based iteration),
``t_washout_start_sample``, ``n_washed_at_ite1``, ``t_washout_start_after_ite1``,
``t_washout_sustained`` (first sample s such that each block [s + 25 k, s + 25
(k + 1)], cut at the run's end, holds a removal: the reading that reproduces the
reference's own values exactly), ``n_final``, ``washed_final``,
``vel_b_pooled_450_900`` and ``_600_900`` (one fit over every 5-min displacement
ending in (450, 900] or (600, 900]), ``vel_b_20_mean_600_900`` (mean of
``vel_b_20`` over the samples in (600, 900]); surface: ``first_T_time`` (inf
without one), ``first_T_sample``, ``n_final``.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..sim.cells import DIVIDED, DONOR, RECIPIENT, TRANSCONJUGANT, WASHED_OUT
from ..sim.metrics import Positions, matched_centres, tracked_positions
from ..sim.params import rod_area
from ..sim.simulator import Simulator
from .capsules import (
    capsule_box_areas,
    capsule_pair_areas,
    rounded_box_areas,
    rounded_pair_areas,
    rounded_reach,
    rounded_wall_distances,
    segment_distances,
)
from .stats import nan_mean

__all__ = ["PIPE_SERIES", "SURFACE_SERIES", "PIPE_SCALARS", "SURFACE_SCALARS", "REGION",
           "Recorder", "cell_axes", "overlap_shares", "box_density", "wall_reach",
           "velocity_fit", "growth_rates", "first_at_least", "washout_sustained",
           "round_significant"]

#: The density box of the pipe statistics (x0, y0, x1, y1; lattice units).
REGION = (150.0, 42.5, 450.0, 107.5)
#: Centre and half-width of the band of the velocity fit (x; lattice units).
FIT_CENTRE, FIT_HALF = 300.0, 250.0
#: Reach beyond a wall surface that counts as penetrating (lattice units).
PENETRATION = 0.5
#: Minutes of a wash-out block (``t_washout_sustained``).
SUSTAIN_BLOCK = 25.0
#: Time series of the pipe, as named in the reference's tables.
PIPE_SERIES = ("N", "washed", "total_produced", "divisions", "conj", "density",
               "density_centre", "n_region", "ordering", "ordering_region", "mean_length",
               "blocked_frac", "blocked_frac_region", "mean_touching", "overlap_frac",
               "max_cell_overlap_frac", "n_wall_penetrating", "max_wall_penetration",
               "n_beyond_wall_axis", "n_outside_window", "vel_a", "vel_b", "vel_n",
               "vel_a_20", "vel_b_20", "vel_n_20", "growth_rate_100", "prod_rate_100",
               "washed_left", "washed_right")
SURFACE_SERIES = ("N", "D", "R", "T", "Y", "washed", "washed_D", "washed_R", "washed_T",
                  "conj", "conj_from_D", "conj_from_T", "n_conjugating", "divisions",
                  "mean_length", "max_length", "blocked_frac", "mean_touching",
                  "overlap_frac", "ordering", "max_radius")
PIPE_SCALARS = ("t_full", "density_max", "t_washout_start", "t_washout_start_sample",
                "n_washed_at_ite1", "t_washout_start_after_ite1", "t_washout_sustained",
                "n_final", "washed_final", "vel_b_pooled_450_900", "vel_b_pooled_600_900",
                "vel_b_20_mean_600_900")
SURFACE_SCALARS = ("first_T_time", "first_T_sample", "n_final")
#: Minutes between the surface's overlap samples (the reference's).
SURFACE_OVERLAP_EVERY = 10


# --------------------------------------------------------------------------
# the statistics, from arrays
# --------------------------------------------------------------------------
def cell_axes(xy: np.ndarray, angle: np.ndarray, length: np.ndarray, w: float
              ) -> tuple[np.ndarray, np.ndarray]:
    """Axis endpoints ``p, q`` ((n, 2)) of capsules with centres ``xy``, axis angles
    ``angle`` (radians), tip-to-tip ``length`` and half-width ``w``."""
    half = 0.5 * np.asarray(length, dtype=float) - w
    u = np.stack([np.cos(angle), np.sin(angle)], axis=1) * half[:, None]
    return xy - u, xy + u


def overlap_shares(p: np.ndarray, q: np.ndarray, w: float, rounding: float = 1.0
                   ) -> tuple[float, float]:
    """``(overlap_frac, max_cell_overlap_frac)`` of cells with axis ends ``p``-``q``: the
    summed overlap of every pair (once) over the total area, and the largest share of
    one cell's area overlapped by the others (0, 0 for fewer than 2 cells).  Exact for
    either outline: capsules (``rounding`` 1) or rounded rectangles of corner radius
    ``rounding * w`` (see :func:`~..sim.params.rod_area`)."""
    n = len(p)
    if n < 2:
        return 0.0, 0.0
    area = rod_area(w, np.linalg.norm(q - p, axis=1) + 2 * w, rounding)
    centre = 0.5 * (p + q)
    bound = rounded_reach(w, rounding * w)  # outline to axis segment, at most (w: capsule)
    reach = float(np.max(np.linalg.norm(q - p, axis=1))) + 2 * bound  # nearer can overlap
    pairs = cKDTree(centre).query_pairs(reach, output_type="ndarray")
    if len(pairs) == 0:
        return 0.0, 0.0
    i, j = pairs[:, 0], pairs[:, 1]
    near = segment_distances(p[i], q[i], p[j], q[j]) < 2 * bound
    i, j = i[near], j[near]
    if rounding == 1.0:
        shared = capsule_pair_areas(p[i], q[i], p[j], q[j], w)
    else:
        shared = rounded_pair_areas(p[i], q[i], p[j], q[j], w, rounding * w)
    per_cell = np.bincount(i, shared, minlength=n) + np.bincount(j, shared, minlength=n)
    return float(shared.sum() / area.sum()), float(np.max(per_cell / area))


def box_density(p: np.ndarray, q: np.ndarray, w: float,
                box: tuple[float, float, float, float] = REGION, *, rounding: float = 1.0
                ) -> tuple[float, float, int]:
    """``(density, density_centre, n_region)`` in ``box``: outline area clipped to it,
    the full area of the cells whose centre has ``x0 <= x < x1`` (and y in the box),
    both over its area, and the number of those cells; either outline (``rounding``, as
    in :func:`overlap_shares`), exact."""
    x0, y0, x1, y1 = box
    size = (x1 - x0) * (y1 - y0)
    if len(p) == 0:
        return 0.0, 0.0, 0
    centre = 0.5 * (p + q)
    inside = ((centre[:, 0] >= x0) & (centre[:, 0] < x1) & (centre[:, 1] >= y0)
              & (centre[:, 1] <= y1))
    area = rod_area(w, np.linalg.norm(q - p, axis=1) + 2 * w, rounding)
    clipped = (capsule_box_areas(p, q, w, box) if rounding == 1.0
               else rounded_box_areas(p, q, w, rounding * w, box))
    return (float(clipped.sum() / size),
            float(area[inside].sum() / size), int(inside.sum()))


def wall_reach(p: np.ndarray, q: np.ndarray, w: float, walls: list[tuple[Any, Any, float]],
               rounding: float = 1.0) -> np.ndarray:
    """How far each cell reaches beyond the surface of the walls (``(a, b, radius)``
    segments): the largest ``radius + r - distance`` over the walls, ``distance`` from
    the wall's axis to the cell's core (its axis segment for a capsule, ``r = w``; its
    inner rectangle for a rounded rectangle, ``r = rounding * w``); negative: clear of
    every wall.  (n,), lattice units."""
    reach = np.full(len(p), -np.inf)
    r = rounding * w
    for a, b, radius in walls:
        a, b = np.broadcast_to(np.asarray(a, float), p.shape), np.broadcast_to(
            np.asarray(b, float), p.shape)
        distance = (segment_distances(p, q, a, b) if rounding == 1.0
                    else rounded_wall_distances(p, q, w, r, a, b))
        reach = np.maximum(reach, radius + r - distance)
    return reach


def velocity_fit(x0: np.ndarray, x1: np.ndarray, minutes: float,
                 centre: float = FIT_CENTRE, half: float = FIT_HALF
                 ) -> tuple[float, float, int]:
    """``(a, b, n)`` of the least-squares fit ``v = a + b (x - centre)``: ``v`` the
    displacement ``x1 - x0`` over ``minutes``, ``x`` their mean, cells with
    ``|x - centre| < half``; NaN for a and b with fewer than 2 cells or no spread."""
    xm = 0.5 * (np.asarray(x0, float) + np.asarray(x1, float)) - centre
    sel = np.abs(xm) < half
    xm, v = xm[sel], (np.asarray(x1, float) - np.asarray(x0, float))[sel] / minutes
    return (*_fit(xm, v), int(sel.sum()))


def _fit(xm: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """Intercept and slope of ``v = a + b xm`` (NaN if undetermined)."""
    if len(xm) < 2:
        return math.nan, math.nan
    d = xm - xm.mean()
    var = float(d @ d)
    if var == 0:
        return math.nan, math.nan
    b = float(d @ (v - v.mean())) / var
    return float(v.mean() - b * xm.mean()), b


def growth_rates(t: np.ndarray, n: np.ndarray, washed: np.ndarray, span: float = 100.0
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``growth_rate_100`` and ``prod_rate_100`` at each sample time ``t`` (NaN before
    ``span``): see the module docstring."""
    t, n = np.asarray(t, float), np.asarray(n, float)
    m = n + np.asarray(washed, float)
    g, r = np.full(len(t), np.nan), np.full(len(t), np.nan)
    for k in np.flatnonzero(t >= span - 1e-9):
        j = int(np.argmin(np.abs(t - (t[k] - span))))
        if abs(t[j] - (t[k] - span)) > 1e-6 or m[j] <= 0:
            continue
        g[k] = (math.log(m[k]) - math.log(m[j])) / span
        r[k] = (m[k] - m[j]) / span / n[j:k + 1].mean()
    return g, r


def first_at_least(t: np.ndarray, y: np.ndarray, fraction: float = 0.8) -> float:
    """First ``t`` with ``y >= fraction * max(y)`` (``t_full``); NaN without values."""
    y = np.asarray(y, float)
    if not np.isfinite(y).any():
        return math.nan
    return float(np.asarray(t)[np.argmax(y >= fraction * np.nanmax(y))])


def washout_sustained(t: np.ndarray, washed: np.ndarray, block: float = SUSTAIN_BLOCK
                      ) -> float:
    """First sample time s such that every block ``[s + k block, s + (k + 1) block]``
    (the last cut at the end of the run) holds a removal (the cumulative ``washed``
    rises over it); NaN if none.  Times must lie on a grid that holds every block
    edge."""
    t, washed = np.asarray(t, float), np.asarray(washed, float)
    at = {round(float(x), 6): float(v) for x, v in zip(t, washed, strict=True)}
    end = float(t[-1])
    for s in t:
        a, ok = float(s), True
        while a < end - 1e-9:
            b = min(a + block, end)
            if at.get(round(b, 6), math.nan) - at[round(a, 6)] <= 0:
                ok = False
                break
            a += block
        if ok and s < end:
            return float(s)
    return math.nan


def round_significant(values: np.ndarray, digits: int = 6) -> list[float]:
    """``values`` rounded to ``digits`` significant digits (as the reference's tables
    print them; NaN stays NaN), as a list."""
    out = []
    for v in np.asarray(values, dtype=float).tolist():
        out.append(float(f"{v:.{digits}g}") if math.isfinite(v) else v)
    return out


# --------------------------------------------------------------------------
# the recorder of one run
# --------------------------------------------------------------------------
class Recorder:
    """The reference statistics of one run of ``reference_pipe`` (``kind="pipe"``)
    or ``reference_surface`` (``"surface"``), sampled every ``interval`` minutes.

    Give :func:`conjugation_env.runs.run` ``Observer(recorder.sample,
    minutes=interval)`` and, for the surface, ``Observer(recorder.watch,
    iterations=1)`` (the minute of the first conjugation); :meth:`result` returns
    the series and the scalars.  ``end``: the reference run's length (minutes);
    the scalars that need a whole run are NaN in a shorter one.
    """

    def __init__(self, sim: Simulator, kind: str, interval: float, end: float) -> None:
        if kind not in ("pipe", "surface"):
            raise ValueError(f"kind={kind!r}: expected 'pipe' or 'surface'")
        self.kind, self.interval, self.end = kind, float(interval), float(end)
        self.names = PIPE_SERIES if kind == "pipe" else SURFACE_SERIES
        self.rows: dict[str, list[float]] = {k: [] for k in self.names}
        self.t: list[float] = []
        self.lag20 = max(1, round(20.0 / self.interval))
        self.history: deque[Positions] = deque(maxlen=self.lag20)
        self.pooled: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.sides = np.zeros(2, dtype=np.int64)  # washed out on the left, on the right
        self.sided = np.zeros(0, dtype=np.int64)  # ids of washed-out cells given a side
        self.first_conjugation: int | None = None
        self.walls = [(w.a, w.b, w.radius) for w in sim.scene.walls]
        ys = [c for w in sim.scene.walls for c in (w.a[1], w.b[1])]
        self.axis_band = (min(ys), max(ys)) if ys else (-math.inf, math.inf)

    # -- callbacks ------------------------------------------------------------
    def watch(self, sim: Simulator) -> None:
        """After every iteration: note the iteration of the first conjugation."""
        if self.first_conjugation is None and sim.conjugations > 0:
            self.first_conjugation = sim.iteration

    def sample(self, sim: Simulator) -> None:
        """One sample of every statistic (see the module docstring)."""
        t = len(self.t) * self.interval
        p = sim.params
        n = sim.cells.n
        xy = sim.world.positions().copy() if n else np.zeros((0, 2))
        angle = sim.world.angles().copy() if n else np.zeros(0)
        length = p.length + sim.cells.elongation
        pa, qa = cell_axes(xy, angle, length, p.width)
        touching = sim.world.touching_counts() if n else np.zeros(0, dtype=np.int64)
        row = self._common(sim, xy, angle, length, touching)
        if self.kind == "pipe":
            row.update(self._pipe(sim, t, xy, angle, pa, qa, touching))
        else:
            row.update(self._surface(sim, t, xy, pa, qa))
        for k in self.names:
            self.rows[k].append(float(row.get(k, math.nan)))
        self.t.append(t)
        if self.kind == "pipe":  # the velocity fits and the wash-out sides
            self.history.append(tracked_positions(sim))

    # -- per kind -------------------------------------------------------------
    def _common(self, sim: Simulator, xy: np.ndarray, angle: np.ndarray, length: np.ndarray,
                touching: np.ndarray) -> dict[str, float]:
        fate = sim.ledger.column("fate")
        n = sim.cells.n
        blocked = touching >= sim.params.max_overlap
        return {"N": n, "washed": int(np.count_nonzero(fate == WASHED_OUT)),
                "divisions": int(np.count_nonzero(fate == DIVIDED)),
                "conj": sim.conjugations,
                "ordering": float(np.mean(np.abs(np.cos(angle)))) if n else math.nan,
                "mean_length": float(length.mean()) if n else math.nan,
                "blocked_frac": float(blocked.mean()) if n else math.nan,
                "mean_touching": float(touching.mean()) if n else math.nan}

    def _pipe(self, sim: Simulator, t: float, xy: np.ndarray, angle: np.ndarray,
              pa: np.ndarray, qa: np.ndarray, touching: np.ndarray) -> dict[str, float]:
        w = sim.params.width
        row: dict[str, float] = {}
        rounding = sim.params.end_rounding
        row["density"], row["density_centre"], row["n_region"] = box_density(pa, qa, w,
                                                                            rounding=rounding)
        row["overlap_frac"], row["max_cell_overlap_frac"] = overlap_shares(pa, qa, w, rounding)
        band = (xy[:, 0] >= REGION[0]) & (xy[:, 0] < REGION[2])
        row["ordering_region"] = (float(np.mean(np.abs(np.cos(angle[band]))))
                                  if band.any() else math.nan)
        row["blocked_frac_region"] = (float(np.mean(touching[band] >= sim.params.max_overlap))
                                      if band.any() else math.nan)
        reach = wall_reach(pa, qa, w, self.walls, rounding)
        row["n_wall_penetrating"] = int(np.count_nonzero(reach > PENETRATION))
        row["max_wall_penetration"] = float(max(0.0, reach.max())) if len(reach) else 0.0
        lo, hi = self.axis_band
        row["n_beyond_wall_axis"] = int(np.count_nonzero((xy[:, 1] < lo) | (xy[:, 1] > hi)))
        scene = sim.scene
        row["n_outside_window"] = int(np.count_nonzero(
            (xy[:, 0] < 0) | (xy[:, 0] > scene.width) | (xy[:, 1] < 0)
            | (xy[:, 1] > scene.height)))
        row.update(self._velocities(sim, t))
        self._attribute_sides(sim)
        row["washed_left"], row["washed_right"] = (int(v) for v in self.sides)
        row["total_produced"] = sim.cells.n + int(np.count_nonzero(
            sim.ledger.column("fate") == WASHED_OUT))
        return row

    def _velocities(self, sim: Simulator, t: float) -> dict[str, float]:
        """``vel_*`` from the previous sample and ``vel_*_20`` from 20 min earlier."""
        row = dict(vel_a=math.nan, vel_b=math.nan, vel_n=0, vel_a_20=math.nan,
                   vel_b_20=math.nan, vel_n_20=0)
        if self.history:
            prev = self.history[-1]
            x0, x1 = matched_centres(prev, sim)
            dt = sim.minutes - prev.minutes
            row["vel_a"], row["vel_b"], row["vel_n"] = velocity_fit(x0[:, 0], x1[:, 0], dt)
            xm = 0.5 * (x0[:, 0] + x1[:, 0]) - FIT_CENTRE
            sel = np.abs(xm) < FIT_HALF
            self.pooled.append((t, xm[sel], (x1[sel, 0] - x0[sel, 0]) / dt))
        if len(self.history) == self.lag20:
            prev = self.history[0]
            x0, x1 = matched_centres(prev, sim)
            row["vel_a_20"], row["vel_b_20"], row["vel_n_20"] = velocity_fit(
                x0[:, 0], x1[:, 0], sim.minutes - prev.minutes)
        return row

    def _attribute_sides(self, sim: Simulator) -> None:
        """Give each cell washed out since the last sample the side of the window its
        centre (or its mother's) was on at the last sample."""
        ledger = sim.ledger
        fate = ledger.column("fate")
        gone = np.flatnonzero(fate == WASHED_OUT)
        new = np.setdiff1d(gone, self.sided, assume_unique=True)
        if len(new) == 0:
            return
        x = np.full(len(new), np.nan)
        if self.history:
            prev = self.history[-1]
            for ids in (new, ledger.column("parent")[new]):
                pos = np.searchsorted(prev.ids, ids)
                pos = np.minimum(pos, max(len(prev.ids) - 1, 0))
                hit = (len(prev.ids) > 0) & (prev.ids[pos] == ids) & np.isnan(x)
                x[hit] = prev.xy[pos[hit], 0]
        left = np.where(np.isnan(x), True, x < 0.5 * sim.scene.width)
        self.sides += [int(left.sum()), int((~left).sum())]
        self.sided = gone

    def _surface(self, sim: Simulator, t: float, xy: np.ndarray, pa: np.ndarray,
                 qa: np.ndarray) -> dict[str, float]:
        cells, ledger = sim.cells, sim.ledger
        role = cells.role
        d, r, tr = (int(np.count_nonzero(role == k)) for k in (DONOR, RECIPIENT, TRANSCONJUGANT))
        fate, fate_role = ledger.column("fate"), ledger.column("fate_role")
        gone = fate == WASHED_OUT
        strains = sim.scene.strains
        by = sim.conjugations_by_strain
        row = {"D": d, "R": r, "T": tr, "Y": tr / (r + tr) if r + tr else 0.0,
               "washed_D": int(np.count_nonzero(gone & (fate_role == DONOR))),
               "washed_R": int(np.count_nonzero(gone & (fate_role == RECIPIENT))),
               "washed_T": int(np.count_nonzero(gone & (fate_role == TRANSCONJUGANT))),
               "conj_from_D": int(by[strains.index("donor")]) if "donor" in strains else 0,
               "conj_from_T": (int(by[strains.index("recipient")]) if "recipient" in strains
                               else 0),
               "n_conjugating": int(np.count_nonzero(cells.conjugating)),
               "max_length": (float((sim.params.length + cells.elongation).max())
                              if cells.n else math.nan),
               "max_radius": (float(np.max(np.hypot(xy[:, 0] - 0.5 * sim.scene.width,
                                                     xy[:, 1] - 0.5 * sim.scene.height)))
                              if cells.n else math.nan)}
        if round(t) % SURFACE_OVERLAP_EVERY == 0:
            row["overlap_frac"] = overlap_shares(pa, qa, sim.params.width,
                                                 sim.params.end_rounding)[0]
        return row

    # -- the result -------------------------------------------------------------
    def result(self, sim: Simulator) -> dict[str, Any]:
        """``{"t": minutes, "series": {name: values}, "scalars": {name: value}}``
        (values rounded to 6 significant digits, as the reference's tables)."""
        t = np.asarray(self.t)
        series = {k: np.asarray(v, dtype=float) for k, v in self.rows.items()}
        if self.kind == "pipe":
            series["growth_rate_100"], series["prod_rate_100"] = growth_rates(
                t, series["N"], series["washed"])
        whole = len(t) > 0 and t[-1] >= self.end - 1e-9
        scalars = self._scalars(sim, t, series) if whole else {}
        return {"t": t.tolist(), "series": {k: round_significant(v) for k, v in series.items()},
                "scalars": {k: float(scalars.get(k, math.nan)) for k in (
                    PIPE_SCALARS if self.kind == "pipe" else SURFACE_SCALARS)}}

    def _scalars(self, sim: Simulator, t: np.ndarray, s: dict[str, np.ndarray]
                 ) -> dict[str, float]:
        ipm = sim.params.iterations_per_minute
        if self.kind == "surface":
            hit = np.flatnonzero(s["conj"] > 0)
            return {"first_T_time": (self.first_conjugation / ipm
                                     if self.first_conjugation is not None else math.inf),
                    "first_T_sample": float(t[hit[0]]) if len(hit) else math.inf,
                    "n_final": float(s["N"][-1])}
        ledger = sim.ledger
        gone = ledger.column("fate") == WASHED_OUT
        ite = ledger.column("fate_iteration")[gone] + 1  # the reference's 1-based iteration
        removed = np.flatnonzero(s["washed"] > 0)
        out = {"t_full": first_at_least(t, s["density"]),
               "density_max": float(np.nanmax(s["density"])),
               "t_washout_start": float(ite.min() / ipm) if len(ite) else math.inf,
               "t_washout_start_sample": float(t[removed[0]]) if len(removed) else math.inf,
               "n_washed_at_ite1": float(np.count_nonzero(ite == 1)),
               "t_washout_start_after_ite1": (float(ite[ite > 1].min() / ipm)
                                              if (ite > 1).any() else math.inf),
               "t_washout_sustained": washout_sustained(t, s["washed"]),
               "n_final": float(s["N"][-1]), "washed_final": float(s["washed"][-1])}
        for lo in (450, 600):
            got = [(xm, v) for tt, xm, v in self.pooled if lo < tt <= 900 + 1e-9]
            xm = np.concatenate([g[0] for g in got]) if got else np.zeros(0)
            v = np.concatenate([g[1] for g in got]) if got else np.zeros(0)
            out[f"vel_b_pooled_{lo}_900"] = _fit(xm, v)[1]
        late = (t > 600 + 1e-9) & (t <= 900 + 1e-9)
        out["vel_b_20_mean_600_900"] = nan_mean(s["vel_b_20"][late])
        return out
