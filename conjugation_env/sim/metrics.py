"""Population metrics sampled as a time series, written as CSV.

Columns (one row per sample):

``minutes``, ``iteration``
    When.  In a :class:`MetricsRecorder`'s rows (the ``metrics.csv`` of
    ``conjugation-env run``), ``minutes`` is the time on the sampling grid the
    sample stands for, k * ``metrics_interval`` (0, 1, 2, ... at the default
    1), and ``iteration`` the iteration after which it was taken: the first at
    or after that time, ``ceil(t * iterations_per_minute)``
    (:func:`conjugation_env.runs.sample_iteration`; 0, 5, 9, 14, ... at the
    default 4.5 iterations per minute), so the state is up to one iteration
    later than ``minutes``; its own time is ``iteration /
    iterations_per_minute``.  A last sample off the grid (a run that ends
    between two grid times) gives that own time.  :func:`sample_metrics` alone
    gives the simulator's own time.
``total``, ``donor``, ``recipient``, ``transconjugant``, ``strain_<name>``
    Living cells.
``Y``
    Conjugation frequency T/(R+T).
``conjugations``, ``washed_out``
    Cumulative conjugation events and washed-out cells.
``cells_in_region``, ``density``
    Cells whose centre lies in the scene's monitored region, and the area
    fraction they cover (cell area / region area).
``order_cos``, ``order_nematic``
    Mean |cos θ| and ⟨cos 2θ⟩ of the angle θ between cell axes and the
    channel axis (1 = aligned; nematic 0 = random).
``velocity_gradient``
    Least-squares slope of the axial speed against the distance from the
    domain centre along the axis (1/min): positive when cells move faster
    toward the open ends than at the centre.  Speeds come from each cell's
    displacement since the previous sample (cells alive at both): the bodies'
    own velocities miss most of the motion, because growth pushes cells apart
    through pymunk's positional correction, which is not a velocity.  0 at
    the first sample.
``overlap_mean``, ``overlap_max``
    Penetration depth of touching pairs, as a fraction of the cell width
    2*width (mean over pairs, and the maximum).
``recipients_touching_carrier``, ``recipients_touching_donor``, ``interstrain_contacts``
    Contact-based mixing indices (see :func:`mixing_indices`).
``program_max_<species>``
    Largest program level over cells (scenes with a program).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from .cells import DONOR, RECIPIENT, WASHED_OUT
from .io import atomic_write_text
from .params import rod_area

if TYPE_CHECKING:
    from .simulator import Simulator

__all__ = ["sample_metrics", "velocity_gradient", "mixing_indices", "MetricsRecorder",
           "read_metrics_csv", "Positions", "tracked_positions", "matched_centres",
           "velocity_gradient_since"]


class Positions(NamedTuple):
    """The living cells' centres at one time: ``ids`` sorted, ``xy`` in that order,
    ``minutes`` the simulated time."""

    ids: np.ndarray
    xy: np.ndarray
    minutes: float


def tracked_positions(sim: Simulator) -> Positions:
    """The centres of the living cells now, sorted by cell id (copies)."""
    order = np.argsort(sim.cells.id)
    xy = sim.world.positions()[order] if sim.cells.n else np.zeros((0, 2))
    return Positions(sim.cells.id[order].copy(), xy.copy(), sim.minutes)


def matched_centres(previous: Positions, sim: Simulator) -> tuple[np.ndarray, np.ndarray]:
    """Centres then and now of the cells alive at both times (a grown cell is the
    same cell; daughters are new cells), in order of cell id."""
    ids0, xy0, _ = previous
    ids = sim.cells.id
    order = np.argsort(ids)
    pos = np.searchsorted(ids0, ids[order])
    pos = np.minimum(pos, max(len(ids0) - 1, 0))
    both = (ids0[pos] == ids[order]) if len(ids0) else np.zeros(len(ids), dtype=bool)
    return xy0[pos[both]], sim.world.positions()[order[both]]


def velocity_gradient_since(previous: Positions, sim: Simulator,
                            minutes: float | None = None) -> float:
    """:func:`velocity_gradient` of the cells' displacements from ``previous`` to now,
    about the domain centre along the scene's axis; ``minutes``: the time between
    the two (default: the difference of the simulated times)."""
    xy0, xy1 = matched_centres(previous, sim)
    scene = sim.scene
    dt = sim.minutes - previous.minutes if minutes is None else minutes
    return velocity_gradient(xy0, xy1, dt, (scene.width / 2, scene.height / 2), scene.axis)


def velocity_gradient(xy0: np.ndarray, xy1: np.ndarray, minutes: float,
                      centre: tuple[float, float], axis_degrees: float = 0.0) -> float:
    """Slope of the axial speed (|displacement . axis| / minutes) against the
    distance from ``centre`` along the axis (1/min; > 0: faster toward the ends),
    for the same cells at two times (rows matched); 0 for fewer than 2 cells."""
    xy0, xy1 = np.asarray(xy0, dtype=float), np.asarray(xy1, dtype=float)
    if len(xy0) < 2 or minutes <= 0:
        return 0.0
    a = math.radians(axis_degrees)
    u = np.array([math.cos(a), math.sin(a)])
    speed = np.abs((xy1 - xy0) @ u) / minutes
    dist = np.abs((0.5 * (xy0 + xy1) - np.asarray(centre, dtype=float)) @ u)
    if np.ptp(dist) == 0:
        return 0.0
    d0 = dist - dist.mean()
    return float(d0 @ (speed - speed.mean()) / (d0 @ d0))


def sample_metrics(sim: Simulator, previous: Positions | None = None) -> dict[str, float]:
    """All metrics of the current state (see the module docstring).

    ``previous``: the :func:`tracked_positions` of an earlier sample, from which
    ``velocity_gradient`` is measured (0 without it).
    """
    p, cells, world, scene = sim.params, sim.cells, sim.world, sim.scene
    counts = sim.counts()
    row: dict[str, float] = {"minutes": sim.minutes, "iteration": sim.iteration,
                             "total": counts["total"], "donor": counts["donor"],
                             "recipient": counts["recipient"],
                             "transconjugant": counts["transconjugant"], "Y": sim.Y,
                             "conjugations": sim.conjugations,
                             "washed_out": int(np.count_nonzero(
                                 sim.ledger.column("fate") == WASHED_OUT))}
    strain = cells.strain
    for k, name in enumerate(scene.strains):
        row[f"strain_{name}"] = int(np.count_nonzero(strain == k))
    n = cells.n
    if n:
        xy, ang = world.positions(), world.angles()
        x0, y0, x1, y1 = scene.monitor_region
        inside = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
        lengths = p.length + cells.elongation[inside]
        area = rod_area(p.width, lengths, p.end_rounding).sum() if inside.any() else 0.0
        row["cells_in_region"] = int(np.count_nonzero(inside))
        row["density"] = float(area / ((x1 - x0) * (y1 - y0)))
        axis = math.radians(scene.axis)
        rel = ang - axis
        row["order_cos"] = float(np.mean(np.abs(np.cos(rel))))
        row["order_nematic"] = float(np.mean(np.cos(2 * rel)))
        row["velocity_gradient"] = (0.0 if previous is None
                                    else velocity_gradient_since(previous, sim))
        ra, rb, depth = world.contacts()
        frac = np.sort(depth) / (2 * p.width)  # sorted: a sum independent of pair order
        row["overlap_mean"] = float(frac.mean()) if len(frac) else 0.0
        row["overlap_max"] = float(frac.max()) if len(frac) else 0.0
        row.update(mixing_indices(sim, ra, rb))
    else:
        row.update(cells_in_region=0, density=0.0, order_cos=0.0, order_nematic=0.0,
                   velocity_gradient=0.0, overlap_mean=0.0, overlap_max=0.0,
                   recipients_touching_carrier=0.0, recipients_touching_donor=0.0,
                   interstrain_contacts=0.0)
    if sim.program is not None:
        for k, name in enumerate(sim.program.species):
            row[f"program_max_{name}"] = float(cells.program[:, k].max()) if n else 0.0
    return row


def mixing_indices(sim: Simulator, ra: np.ndarray | None = None,
                   rb: np.ndarray | None = None) -> dict[str, float]:
    """Contact-based mixing indices of the living population.

    ``recipients_touching_carrier``: share of recipients touching a plasmid
    carrier (donor or transconjugant); ``recipients_touching_donor``: share
    touching a donor; ``interstrain_contacts``: share of cell-cell contacts
    that join two different strains.  ``ra, rb``: contacts from
    ``sim.world.contacts()`` (read if not given).
    """
    if ra is None or rb is None:
        ra, rb, _ = sim.world.contacts()
    cells = sim.cells
    pair = (ra >= 0) & (rb >= 0)
    ra, rb = ra[pair], rb[pair]
    role, plasmid = cells.role, cells.plasmid
    rec = role == RECIPIENT
    out = {}
    for key, partner in (("recipients_touching_carrier", plasmid),
                         ("recipients_touching_donor", role == DONOR)):
        hit = np.zeros(cells.n, dtype=bool)
        hit[ra[partner[rb]]] = True
        hit[rb[partner[ra]]] = True
        n_rec = int(np.count_nonzero(rec))
        out[key] = float(np.count_nonzero(hit & rec) / n_rec) if n_rec else 0.0
    strain = cells.strain
    out["interstrain_contacts"] = (float(np.count_nonzero(strain[ra] != strain[rb]) / len(ra))
                                   if len(ra) else 0.0)
    return out


class MetricsRecorder:
    """A time series of :func:`sample_metrics`, every ``interval`` simulated minutes
    (default: the scene's ``metrics_interval``).

    The recorder does not decide when to sample: the run service does.  Give
    :func:`conjugation_env.runs.run` the observer
    ``Observer(lambda sim: recorder.sample_once(), minutes=recorder.interval,
    at_end=True)``: it samples after the first iteration at or after each
    multiple of the interval (with 4.5 iterations per minute, a 1-minute
    interval samples at iterations 0, 5, 9, 14, ...) and after the last one.
    Each row's ``minutes`` is the grid time it stands for (0, 1, 2, 3, ...;
    :meth:`grid_minutes`), its ``iteration`` the iteration it was taken after.
    """

    def __init__(self, sim: Simulator, interval: float | None = None) -> None:
        interval = sim.scene.metrics_interval if interval is None else interval
        if not (isinstance(interval, (int, float)) and math.isfinite(interval)
                and interval > 0):
            raise ValueError(f"metrics interval={interval!r}: expected a number of "
                             "minutes > 0")
        self.sim = sim
        self.interval = float(interval)
        self.rows: list[dict[str, float]] = []
        self._previous: Positions | None = None

    def sample_once(self) -> dict[str, float] | None:
        """:meth:`sample`, unless the last sample is of this iteration (a resumed run's
        snapshot already holds the sample at its iteration); the row, or None."""
        if self.rows and self.rows[-1]["iteration"] == self.sim.iteration:
            return None
        return self.sample()

    def sample(self) -> dict[str, float]:
        """Sample now (and remember the centres for the next velocity gradient)."""
        sim = self.sim
        row = sample_metrics(sim, self._previous)
        row["minutes"] = self.grid_minutes(sim.iteration)
        self.rows.append(row)
        self._previous = tracked_positions(sim)
        return row

    def grid_minutes(self, iteration: int) -> float:
        """The grid time k * ``interval`` whose sample is taken after ``iteration``
        (the latest such time, when an interval is shorter than an iteration), or
        the iteration's own time if no grid time's sample falls on it."""
        from ..runs import sample_iteration  # the run service's sampling rule

        params = self.sim.params
        per = self.interval * params.iterations_per_minute  # iterations per interval
        grid = round(math.floor(iteration / per + 1e-9) * self.interval, 9)
        if sample_iteration(params, grid) == iteration:
            return grid
        return iteration / params.iterations_per_minute

    def table(self) -> dict[str, np.ndarray]:
        """The samples as columns."""
        if not self.rows:
            return {}
        keys = list(self.rows[0])
        return {k: np.array([r.get(k, np.nan) for r in self.rows]) for k in keys}

    def header(self) -> dict[str, Any]:
        """What the CSV's ``#`` lines record."""
        from .. import __version__

        sim = self.sim
        return {"scene": sim.scene.name, "seed": sim.seed, "version": __version__,
                "effects": sorted(sim.effects), "parameters": sim.params.to_dict()}

    def to_csv(self, path: str | Path, extra: Mapping[str, Any] | None = None) -> Path:
        """Write the samples as CSV (``#`` header lines first), atomically."""
        buf = io.StringIO()
        for k, v in {**self.header(), **(extra or {})}.items():
            buf.write(f"# {k}: {json.dumps(v, sort_keys=True)}\n")
        if self.rows:
            keys = list(self.rows[0])
            writer = csv.writer(buf, lineterminator="\n")
            writer.writerow(keys)
            for r in self.rows:
                writer.writerow([_fmt(r.get(k, "")) for k in keys])
        return atomic_write_text(path, buf.getvalue())

    # snapshot support -------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """The samples so far and the last sample's centres (JSON-serialisable)."""
        prev = None
        if self._previous is not None:
            ids, xy, minutes = self._previous
            prev = {"ids": ids.tolist(), "xy": xy.tolist(), "minutes": minutes}
        return {"rows": [dict(r) for r in self.rows], "previous": prev}

    def load_state(self, state: Mapping[str, Any]) -> None:
        """Continue from :meth:`state` output (e.g. a snapshot's extra data)."""
        self.rows = [dict(r) for r in state.get("rows", [])]
        for r in self.rows:  # older snapshots hold the simulator's own time
            r["minutes"] = self.grid_minutes(int(r["iteration"]))
        prev = state.get("previous")
        self._previous = None if prev is None else Positions(
            np.asarray(prev["ids"], dtype=np.int64),
            np.asarray(prev["xy"], dtype=float).reshape(-1, 2), float(prev["minutes"]))


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)


def read_metrics_csv(path: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a metrics CSV: ``(header, columns)``."""
    header: dict[str, Any] = {}
    text = Path(path).read_text(encoding="utf-8")
    lines = text.splitlines()
    body = []
    for line in lines:
        if line.startswith("# "):
            key, _, value = line[2:].partition(": ")
            header[key] = json.loads(value)
        elif line.strip():
            body.append(line)
    rows = list(csv.reader(body))
    if not rows:
        return header, {}
    names = rows[0]
    data = np.array([[float(x) for x in r] for r in rows[1:]]).reshape(-1, len(names))
    return header, {k: data[:, i] for i, k in enumerate(names)}
