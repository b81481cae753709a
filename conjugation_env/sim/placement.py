"""Initial placement: where a scene's populations start, as a pure function of the seed.

:func:`place_populations` turns a scene's populations into one :class:`Pose`
per cell (centre, axis angle, role, strain, elongation at each pole), drawing
only from the generator it is given; the simulator then adds the cells in that
order.  Placements (the scene's ``placement``):

``random``
    centres uniform in the region, each cell's bounding circle clear of every
    cell placed before it (rejection sampling, 10 000 tries per cell); axis
    angle uniform over [0, 2 pi) unless the population gives an
    ``orientation``.
``lattice``
    rows along ``orientation`` packed end to end by the cells' own lengths,
    ``2*width + gap`` apart, in the largest rectangle of that orientation
    inside the region.
``even``
    one row through the region's centre, cells spaced evenly along it.
``reference``
    as the reference code (DiSCUS) places its cells: a point uniform in the
    region is the cell's tail pole (where the reference's body sits), the axis
    points away from it at a whole-degree angle uniform over 0-360 (both ends
    included, as its ``randint(0, 360)``) unless the population gives an
    ``orientation``, and overlaps are not checked.  The centre lies half the
    cell's length from that pole; a draw whose centre falls outside the domain
    (a cell the reference would wash out at its first iteration) is drawn again.

``elongation = "random"`` draws each cell's total elongation uniformly over a
growth cycle and splits it between the poles at random; ``"birth"`` starts
every cell at birth length.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .cells import DONOR, RECIPIENT
from .params import Parameters
from .scene import Population, Scene

__all__ = ["Pose", "PlacementError", "place_populations", "DIVISION_GAP", "PLACEMENT_TRIES"]

#: Gap left between cells placed end to end (and between the two daughters at
#: division), as a fraction of ``width``.
DIVISION_GAP = 0.05
#: Random centres tried per cell before a random placement is refused.
PLACEMENT_TRIES = 10_000


class PlacementError(ValueError):
    """An initial population cannot be placed as the scene asks."""


class Pose(NamedTuple):
    """Where one initial cell starts: centre (lattice units), axis angle (radians),
    role, strain index and the elongation already gained at each pole."""

    x: float
    y: float
    angle: float
    role: int
    strain: int
    elongation: tuple[int, int]


def place_populations(scene: Scene, params: Parameters, rng: np.random.Generator
                      ) -> list[Pose]:
    """One pose per initial cell of every population of ``scene``, in order."""
    poses: list[Pose] = []
    placed: list[tuple[float, float, float]] = []  # (x, y, radius) of bounding circles
    for i, pop in enumerate(scene.populations):
        count = pop.count
        if count is None:
            if pop.role == DONOR:
                count = params.number_donors
            elif pop.role == RECIPIENT:
                count = params.number_recipients
            else:
                raise PlacementError(f"populations[{i}]: a transconjugant population "
                                     "needs an explicit count")
        strain = scene.strains.index(pop.strain)
        if pop.placement == "reference":
            poses += _reference(i, pop, count, strain, params, rng, scene.width, scene.height)
        else:
            poses += _place(i, pop, count, strain, params, rng, placed)
    return poses


def _elongation(pop: Population, count: int, p: Parameters, rng: np.random.Generator
                ) -> tuple[np.ndarray, np.ndarray]:
    """Each starting cell's elongation (lattice units beyond ``length``: uniform in
    0..ceil(length)-1 with ``elongation = "random"``, else 0) and how much of it lies
    at the first pole (uniform in 0..total)."""
    total = (rng.integers(0, math.ceil(p.length), size=count) if pop.elongation == "random"
             else np.zeros(count, dtype=np.int64))
    return total, rng.integers(0, total + 1)


def _reference(index: int, pop: Population, count: int, strain: int, p: Parameters,
               rng: np.random.Generator, width: float, height: float) -> list[Pose]:
    """The reference code's placement (see the module docstring); ``width, height``:
    the domain (lattice units)."""
    x0, y0, x1, y1 = pop.region
    total, split = _elongation(pop, count, p, rng)
    out = []
    for j in range(count):
        half = 0.5 * (p.length + total[j])
        for _ in range(PLACEMENT_TRIES):
            px, py = rng.uniform(x0, x1), rng.uniform(y0, y1)
            angle = math.radians(rng.integers(0, 361) if pop.orientation is None
                                 else pop.orientation)
            x, y = px + half * math.cos(angle), py + half * math.sin(angle)
            if 0.0 <= x <= width and 0.0 <= y <= height:
                break
        else:
            raise PlacementError(f"populations[{index}]: no cell of region "
                                 f"{list(pop.region)} has its centre inside the domain")
        out.append(Pose(x, y, angle, pop.role, strain,
                        (int(split[j]), int(total[j] - split[j]))))
    return out


def _place(index: int, pop: Population, count: int, strain: int, p: Parameters,
           rng: np.random.Generator, placed: list[tuple[float, float, float]]) -> list[Pose]:
    x0, y0, x1, y1 = pop.region
    total, split = _elongation(pop, count, p, rng)
    poles = [(int(split[j]), int(total[j] - split[j])) for j in range(count)]
    if pop.placement in ("lattice", "even"):
        centres, angle = _lattice(index, pop, total, p, even=pop.placement == "even")
        return [Pose(x, y, angle, pop.role, strain, e)
                for (x, y), e in zip(centres, poles, strict=True)]
    out = []
    for j in range(count):
        radius = 0.5 * (p.length + total[j])
        for _ in range(PLACEMENT_TRIES):
            x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
            if all((x - a) ** 2 + (y - b) ** 2 >= (radius + r) ** 2 for a, b, r in placed):
                break
        else:
            raise PlacementError(
                f"populations[{index}]: cannot place {count} non-overlapping cells in "
                f"region {list(pop.region)}; enlarge it or use placement = 'lattice'")
        angle = (rng.uniform(0, 2 * math.pi) if pop.orientation is None
                 else math.radians(pop.orientation))
        placed.append((x, y, radius))
        out.append(Pose(x, y, angle, pop.role, strain, poles[j]))
    return out


def _lattice(index: int, pop: Population, total: np.ndarray, p: Parameters, even: bool
             ) -> tuple[list[tuple[float, float]], float]:
    """Centres of rows along ``orientation``, end to end by the cells' own lengths
    (``even``: one row through the region's centre, spaced evenly); and the angle."""
    x0, y0, x1, y1 = pop.region
    angle = math.radians(pop.orientation or 0.0)
    ax = np.array([math.cos(angle), math.sin(angle)])
    nx = np.array([-ax[1], ax[0]])
    corners = np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1]])
    along, across = corners @ ax, corners @ nx
    gap = DIVISION_GAP * p.width
    pitch = 2 * p.width + gap
    extent = p.length + total + gap
    # an inscribed rectangle of the region in the rotated frame
    a_lo, a_hi = float(np.sort(along)[1]), float(np.sort(along)[2])
    n_lo, n_hi = float(np.sort(across)[1]), float(np.sort(across)[2])
    if abs(math.sin(2 * angle)) < 1e-12:  # axis-aligned: the whole region
        a_lo, a_hi, n_lo, n_hi = along.min(), along.max(), across.min(), across.max()
    if even:
        step = (a_hi - a_lo) / max(len(total), 1)
        if len(total) and step < extent.max():
            raise PlacementError(
                f"populations[{index}]: {len(total)} cells spaced evenly do not fit in "
                f"region {list(pop.region)} along its length")
        mid = 0.5 * (n_lo + n_hi)
        return [tuple(float(c) for c in (a_lo + (j + 0.5) * step) * ax + mid * nx)
                for j in range(len(total))], angle
    centres = []
    a, n = a_lo, n_lo + pitch / 2
    for j in range(len(total)):
        if a + extent[j] > a_hi:
            a, n = a_lo, n + pitch
        if n + pitch / 2 > n_hi + 1e-9 or a + extent[j] > a_hi:
            raise PlacementError(
                f"populations[{index}]: a lattice of {len(total)} cells does not fit in "
                f"region {list(pop.region)} (room for {j})")
        x, y = (a + extent[j] / 2) * ax + n * nx
        centres.append((float(x), float(y)))
        a += extent[j]
    return centres, angle
