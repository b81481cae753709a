"""Observations of a simulator: an occupancy grid by role and a vector of scalars.

Everything here is plain numpy (no RL library) and bulk: no Python loop over cells.

Grid, shape ``(3, H, W)``, float32 in [0, 1]
    Channel 0 donors, 1 recipients, 2 transconjugants.  The domain ``[0, width]
    x [0, height]`` (lattice units) is cut into ``H x W`` bins; row 0 is the
    *top* of the domain (``y`` near ``height``) and column 0 its left edge, so
    ``grid.transpose(1, 2, 0)`` looks like the rendered frame.  A bin's value is
    the fraction of its area covered by cells of that role: each rod is
    represented by :data:`SAMPLES_PER_CELL` points evenly spaced along its axis
    (between its two cap centres), each carrying an equal share of the rod's
    area, and the shares are summed per bin (one ``np.bincount`` for all
    channels), divided by the bin area and clipped to 1 (overlaps and rods
    longer than a bin could exceed it).  Cells whose sample points lie outside
    the window are not counted.

Scalars, shape ``(8,)``, float32 in [0, 1] (see :data:`SCALAR_NAMES`)
    0 ``progress``          (minutes - start) / (end - start) of the episode
    1 ``donors``            donors / capacity
    2 ``recipients``        recipients / capacity
    3 ``transconjugants``   transconjugants / capacity
    4 ``Y``                 T / (R + T)
    5 ``mixes_left``        mixes left / mix budget (0 when the budget is 0)
    6 ``flow``              current main-channel flow / max_flow (0 without flow)
    7 ``washed_out``        cells washed out so far / cells ever created

    ``capacity`` = domain area / area of a rod of mean length (1.5 x birth
    length): roughly how many cells would tile the whole window; counts above
    it are clipped to 1.

Flat variant: ``concatenate([grid.ravel(), scalars])``, shape ``(3*H*W + 8,)``,
float32 in [0, 1] (grid first, C-order: channel, row, column; then the scalars).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..sim.cells import WASHED_OUT
from ..sim.params import rod_area

if TYPE_CHECKING:
    from ..sim.params import Parameters
    from ..sim.scene import Scene
    from ..sim.simulator import Simulator

__all__ = ["CHANNELS", "SCALAR_NAMES", "SAMPLES_PER_CELL", "occupancy_grid", "capacity",
           "scalar_vector", "washed_out_by_role"]

#: Grid channels, by role index.
CHANNELS = ("donor", "recipient", "transconjugant")
#: Names of the entries of the scalar vector, in order.
SCALAR_NAMES = ("progress", "donors", "recipients", "transconjugants", "Y", "mixes_left",
                "flow", "washed_out")
#: Points per rod used to spread its area over the grid bins.
SAMPLES_PER_CELL = 5


def occupancy_grid(sim: Simulator, shape: tuple[int, int]) -> np.ndarray:
    """Area fraction covered by each role in each bin, ``(3, H, W)`` float32 in [0, 1].

    ``shape`` is ``(H, W)`` in bins (see the module docstring for the layout).
    """
    rows, cols = shape
    out = np.zeros(len(CHANNELS) * rows * cols, dtype=np.float64)
    cells, p = sim.cells, sim.params
    n = cells.n
    if n:
        xy = sim.world.positions()
        ang = sim.world.angles()
        lengths = p.length + cells.elongation.astype(np.float64)
        half_core = np.maximum(0.5 * lengths - p.width, 0.0)
        t = np.linspace(-1.0, 1.0, SAMPLES_PER_CELL)
        reach = half_core[:, None] * t[None, :]                      # (n, k)
        px = (xy[:, 0:1] + reach * np.cos(ang)[:, None]).ravel()
        py = (xy[:, 1:2] + reach * np.sin(ang)[:, None]).ravel()
        width, height = float(sim.scene.width), float(sim.scene.height)
        col = np.floor(px * (cols / width)).astype(np.int64)
        row = rows - 1 - np.floor(py * (rows / height)).astype(np.int64)
        inside = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
        role = np.repeat(cells.role.astype(np.int64), SAMPLES_PER_CELL)
        share = np.repeat(rod_area(p.width, lengths) / SAMPLES_PER_CELL, SAMPLES_PER_CELL)
        index = (role * rows + row) * cols + col
        out += np.bincount(index[inside], weights=share[inside], minlength=out.size)
        out /= (width / cols) * (height / rows)
    np.clip(out, 0.0, 1.0, out=out)
    return out.reshape(len(CHANNELS), rows, cols).astype(np.float32)


def capacity(scene: Scene, params: Parameters) -> float:
    """Cells of mean length (1.5 x birth length) that would tile the whole window."""
    return float(scene.width * scene.height / rod_area(params.width, 1.5 * params.length))


def washed_out_by_role(sim: Simulator) -> dict[str, int]:
    """Cells washed out since the start of the simulation, by role at wash-out, and total."""
    ledger = sim.ledger
    gone = ledger.column("fate") == WASHED_OUT
    roles = np.bincount(ledger.column("fate_role")[gone].astype(np.int64),
                        minlength=len(CHANNELS))
    out = {name: int(roles[k]) for k, name in enumerate(CHANNELS)}
    out["total"] = int(np.count_nonzero(gone))
    return out


def scalar_vector(sim: Simulator, *, progress: float, mixes_left: int, mix_budget: int,
                  flow: float, max_flow: float, cell_capacity: float) -> np.ndarray:
    """The scalar observation, ``(8,)`` float32 in [0, 1] (see :data:`SCALAR_NAMES`).

    ``flow`` and ``max_flow`` in lattice units per minute; ``cell_capacity`` from
    :func:`capacity` (cells).
    """
    c = sim.counts()
    created = sim.ledger.n
    washed = int(np.count_nonzero(sim.ledger.column("fate") == WASHED_OUT))
    v = np.array([
        progress,
        c["donor"] / cell_capacity,
        c["recipient"] / cell_capacity,
        c["transconjugant"] / cell_capacity,
        sim.Y,
        mixes_left / mix_budget if mix_budget > 0 else 0.0,
        flow / max_flow if max_flow > 0 else 0.0,
        washed / created if created else 0.0,
    ], dtype=np.float64)
    return np.clip(v, 0.0, 1.0).astype(np.float32)
