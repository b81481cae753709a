"""Observations of a simulator: an occupancy grid, a vector of scalars, and their layout.

Everything here is plain numpy (no RL library) and bulk: no Python loop over cells.

Grid, shape ``(C, H, W)``, float32 in [0, 1]
    :func:`occupancy_grid` spreads rods over the ``H x W`` bins of the domain
    ``[0, width] x [0, height]`` (lattice units), one channel per value of a
    per-cell channel index; :func:`role_grid` is the envs' grid of a colony by
    role: channel 0 donors, 1 recipients, 2 transconjugants.  Row 0 is the
    *top* of the domain (``y`` near ``height``) and column 0 its left edge, so
    ``grid.transpose(1, 2, 0)`` looks like the rendered frame.  A bin's value is
    the fraction of its area covered by cells of that channel: each rod is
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

Image variant (``image=True``, the envs' ``image_obs=True``): the Dict form with
the grid as an image, uint8 in [0, 255] = ``rint(255 * area fraction)``, still
channel-first ``(C, H, W)`` (:data:`IMAGE_MAX`), which is what Stable-Baselines3
takes as an image without transposing: ``MultiInputPolicy`` runs its NatureCNN on
it (SB3 divides by 255) and an MLP on the float32 scalars, and SB3's
``check_env`` has nothing to warn about.  Bins covered less than half of 1/255
read 0.

:class:`ObservationLayout` names these parts for an env (its
``observation_layout``): build an observation with :meth:`~ObservationLayout.join`,
take one apart with :meth:`~ObservationLayout.split` (``parts["grid"]``,
``parts["washed_out"]``), never by index.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..checks import integer
from ..sim.cells import WASHED_OUT
from ..sim.params import rod_area

if TYPE_CHECKING:
    from ..sim.params import Parameters
    from ..sim.scene import Scene
    from ..sim.simulator import Simulator

__all__ = ["CHANNELS", "SCALAR_NAMES", "SAMPLES_PER_CELL", "GRID_SHAPE", "MAX_FLOW", "IMAGE_MAX",
           "ObservationLayout", "occupancy_grid", "role_grid", "rod_lengths", "check_grid_shape",
           "capacity", "scalar_vector", "washed_out_by_role"]

#: Grid channels, by role index.
CHANNELS = ("donor", "recipient", "transconjugant")
#: Names of the entries of the scalar vector, in order.
SCALAR_NAMES = ("progress", "donors", "recipients", "transconjugants", "Y", "mixes_left",
                "flow", "washed_out")
#: Points per rod used to spread its area over the grid bins.
SAMPLES_PER_CELL = 5
#: The grid's value for a fully covered bin in the image variant (uint8).
IMAGE_MAX = 255
#: Default grid (rows, columns): the smallest that SB3's NatureCNN accepts.
GRID_SHAPE = (36, 36)
#: Bins per grid side accepted by :func:`check_grid_shape`.
GRID_MIN, GRID_MAX = 4, 512
#: Default flow at which the ``flow`` scalar reads 1 (lattice units per minute; the
#: traps:strong condition): ConjugationEnv's default ``max_flow``, and strains_v0's scale.
MAX_FLOW = 150.0


@dataclass(frozen=True)
class ObservationLayout:
    """The parts of an env's observation: a grid of named channels, then named scalars.

    ``grid_shape`` is ``(rows, columns)`` in bins; ``flat`` observations are one
    vector (the grid raveled in C-order, then the scalars), the others a dict
    ``{"grid": (C, H, W), "scalars": (S,)}``, whose grid is uint8 in [0,
    :data:`IMAGE_MAX`] when ``image`` (the dict form only).  Without ``grid`` the
    observation is the scalars alone (``{"scalars": (S,)}``, or the ``(S,)`` vector
    when ``flat``).  Every conjugation_env env has one as ``observation_layout``
    (:meth:`of` finds it through wrappers).
    """

    grid_shape: tuple[int, int]
    channels: tuple[str, ...] = CHANNELS
    scalars: tuple[str, ...] = SCALAR_NAMES
    flat: bool = False
    image: bool = False
    grid: bool = True

    def __post_init__(self) -> None:
        if self.flat and self.image:
            raise ValueError("image_obs=True needs the Dict observation: flat_obs=True puts "
                             "the grid and the float scalars in one vector (choose one)")
        if self.image and not self.grid:
            raise ValueError("image_obs=True needs the grid: grid_obs=False observes the "
                             "scalars alone (choose one)")
        clash = {"grid", "scalars"} & set(self.scalars)
        if clash or len(set(self.scalars)) != len(self.scalars):
            raise ValueError(f"scalars={self.scalars!r}: expected distinct names other than "
                             "'grid' and 'scalars'")

    @classmethod
    def of(cls, env: Any) -> ObservationLayout:
        """The layout of a conjugation_env env (Gymnasium or PettingZoo, wrapped or not)."""
        return getattr(env, "unwrapped", env).observation_layout

    @property
    def grid_size(self) -> int:
        """Entries of the grid: channels x rows x columns (0 without ``grid``)."""
        rows, cols = self.grid_shape
        return len(self.channels) * rows * cols if self.grid else 0

    @property
    def size(self) -> int:
        """Entries of a flat observation: the grid's, then one per scalar."""
        return self.grid_size + len(self.scalars)

    def join(self, grid: np.ndarray | None, scalars: np.ndarray) -> Any:
        """The observation of a ``(C, H, W)`` grid (float, in [0, 1]) and an ``(S,)``
        scalar vector; the image variant's grid as uint8; without ``grid``, the scalars
        alone (``grid`` is then ignored and may be None)."""
        if not self.grid:
            return scalars if self.flat else {"scalars": scalars}
        if self.image:
            grid = np.rint(grid * np.float32(IMAGE_MAX)).astype(np.uint8)
        if self.flat:
            return np.concatenate([grid.ravel(), scalars])
        return {"grid": grid, "scalars": scalars}

    def split(self, observation: Any) -> dict[str, Any]:
        """An observation (dict or flat) by name: ``"grid"`` ``(C, H, W)``, ``"scalars"``
        ``(S,)``, and every scalar as a float under its own name (``"grid"`` is None
        without ``grid``)."""
        if isinstance(observation, Mapping):
            grid = np.asarray(observation["grid"]) if self.grid else None
            scalars = np.asarray(observation["scalars"])
        else:
            flat = np.asarray(observation)
            if flat.shape != (self.size,):
                raise ValueError(f"observation of shape {flat.shape}: expected a flat "
                                 f"observation of shape ({self.size},) for {self}")
            grid = (flat[:self.grid_size].reshape(len(self.channels), *self.grid_shape)
                    if self.grid else None)
            scalars = flat[self.grid_size:]
        parts: dict[str, Any] = {"grid": grid, "scalars": scalars}
        parts.update({name: float(v) for name, v in zip(self.scalars, scalars, strict=True)})
        return parts


def check_grid_shape(value: Any) -> tuple[int, int]:
    """``value`` (one integer, or a pair rows, columns) as a grid shape, each side in
    [``GRID_MIN``, ``GRID_MAX``] bins, else ValueError naming ``grid_shape``."""
    msg = (f"grid_shape={value!r}: expected an integer or a pair (rows, columns) of integers "
           f"in [{GRID_MIN}, {GRID_MAX}]")
    if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
        value = (value, value)
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise ValueError(msg)
    try:
        rows, cols = (integer("grid_shape", v, lo=GRID_MIN, hi=GRID_MAX) for v in value)
    except ValueError:
        raise ValueError(msg) from None
    return rows, cols


def occupancy_grid(centres: np.ndarray, angles: np.ndarray, lengths: np.ndarray,
                   channel: np.ndarray, *, cell_width: float, domain: tuple[float, float],
                   shape: tuple[int, int], channels: int = len(CHANNELS),
                   rounding: float = 1.0) -> np.ndarray:
    """Area fraction covered by each channel's rods in each bin, ``(channels, H, W)``
    float32 in [0, 1] (layout in the module docstring).

    ``centres`` ``(n, 2)`` and ``lengths`` ``(n,)`` (tip to tip) in lattice units,
    ``angles`` ``(n,)`` in radians, ``channel`` ``(n,)`` integers in
    ``[0, channels)``; ``cell_width`` is the model's ``width`` (the rod radius,
    lattice units); ``domain`` is ``(width, height)`` in lattice units and
    ``shape`` ``(H, W)`` in bins; ``rounding`` the outline's ``end_rounding`` (a
    rod's area, :func:`~conjugation_env.sim.params.rod_area`).
    """
    rows, cols = shape
    out = np.zeros(channels * rows * cols, dtype=np.float64)
    n = len(channel)
    if n:
        ch = np.asarray(channel).astype(np.int64)
        if ch.min() < 0 or ch.max() >= channels:
            raise ValueError(f"channel values {ch.min()}..{ch.max()}: expected integers in "
                             f"[0, {channels - 1}]")
        half_core = np.maximum(0.5 * lengths - cell_width, 0.0)
        t = np.linspace(-1.0, 1.0, SAMPLES_PER_CELL)
        reach = half_core[:, None] * t[None, :]                      # (n, k)
        px = (centres[:, 0:1] + reach * np.cos(angles)[:, None]).ravel()
        py = (centres[:, 1:2] + reach * np.sin(angles)[:, None]).ravel()
        width, height = float(domain[0]), float(domain[1])
        col = np.floor(px * (cols / width)).astype(np.int64)
        row = rows - 1 - np.floor(py * (rows / height)).astype(np.int64)
        inside = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
        which = np.repeat(ch, SAMPLES_PER_CELL)
        share = np.repeat(rod_area(cell_width, lengths, rounding) / SAMPLES_PER_CELL,
                          SAMPLES_PER_CELL)
        index = (which * rows + row) * cols + col
        out += np.bincount(index[inside], weights=share[inside], minlength=out.size)
        out /= (width / cols) * (height / rows)
    np.clip(out, 0.0, 1.0, out=out)
    return out.reshape(channels, rows, cols).astype(np.float32)


def rod_lengths(sim: Simulator) -> np.ndarray:
    """Tip-to-tip length of every living cell of ``sim`` (lattice units), float64."""
    return sim.params.length + sim.cells.elongation.astype(np.float64)


def role_grid(sim: Simulator, shape: tuple[int, int]) -> np.ndarray:
    """The colony of ``sim`` by role, ``(3, H, W)`` float32 in [0, 1] (:data:`CHANNELS`)."""
    return occupancy_grid(sim.world.positions(), sim.world.angles(), rod_lengths(sim),
                          sim.cells.role, cell_width=sim.params.width,
                          domain=(sim.scene.width, sim.scene.height), shape=shape,
                          rounding=sim.params.end_rounding)


def capacity(scene: Scene, params: Parameters) -> float:
    """Cells of mean length (1.5 x birth length) that would tile the whole window."""
    return float(scene.width * scene.height / rod_area(params.width, 1.5 * params.length,
                                                        params.end_rounding))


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
