"""Steady Stokes (creeping, laminar) flow through a scene's geometry.

:class:`FlowField` solves the incompressible Stokes equations

    mu * lap(u) = grad(p),    div(u) = 0

once per geometry, for **unit strength**: the mean inflow speed over all the
inlets is 1 lattice unit per time unit.  Stokes flow is linear in its
boundary data, so the field for a flow strength ``s`` is exactly ``s`` times
this one; the simulator multiplies :meth:`FlowField.velocity` by the strength
(and may change it at any iteration without a new solve).  The viscosity
``mu`` drops out of the velocity (only the pressure scales with it); the
stored pressure is for ``mu = 1``.

Geometry (all lengths in lattice units):

* solid = points within ``radius`` of a wall segment or inside an obstacle
  disc; no-slip there;
* the window ``[0, width] x [0, height]`` is closed (no-slip) except for the
  scene's inlet and outlet stretches; an inlet gets a parabolic inflow
  normal to its side, zero at the ends of every fluid stretch of it (its own
  ends, or where solid covers it), with mean speed 1 over each such stretch;
  an outlet is an open boundary with zero pressure and zero normal velocity
  gradient (``du_n/dn = 0``: zero normal viscous stress; tangential velocity
  free, ``du_t/dn = 0``);
* fluid pockets not connected to any outlet (e.g. the space outside a
  channel's walls) are stagnant: their velocity is zero.

Discretisation: a MAC (marker-and-cell) staggered grid: pressure at cell
centres, ``u`` on the vertical cell faces, ``v`` on the horizontal ones, so
that the discrete divergence is exactly the net flux out of a cell.  A face
is open when both its cells' centres are fluid and the segment between them
crosses no solid (so walls thinner than a cell stay tight); its velocity is
then an unknown, otherwise it is zero (a staircase for the velocity normal
to the face).  The viscous term uses a Shortley-Weller stencil: where a
velocity node's neighbour lies across a solid surface, the no-slip value 0
is imposed at the surface's true position (found by bisection on the signed
distance along the link), so walls and round columns are placed to a small
fraction of a cell.  Outlets: a ghost pressure 0 half a cell outside and
mirrored velocities.  The saddle-point system ``[A G; D 0]`` (``G = -D^T``)
is assembled with :mod:`scipy.sparse` and solved directly
(:func:`scipy.sparse.linalg.spsolve`, SuperLU); several disconnected bodies,
thin walls and recirculating cavities need nothing special.

Accuracy (measured, see ``tests/sim/test_flow.py``): for walls parallel to
the grid the nodal solution of Poiseuille flow is exact (the stencil is
exact for quadratics, wherever the wall falls in a cell) and
:meth:`FlowField.velocity` converges at second order (max error 2.6e-2,
6.5e-3, 1.6e-3 at spacings 5, 2.5, 1.25 across a channel 38 wide); around
round columns the solution converges at order ~1-2 (the normal-velocity
staircase), e.g. max error ~9% of the peak speed at spacing 2.5 in a gap
only four cells wide, ~2% at 1.25.

:meth:`FlowField.velocity` interpolates each staggered component bilinearly
on its own grid.  Nodes next to the flow that are not unknowns (in solid,
or closed by the staircase) carry values extended from the flow (``u ~ g *
phi`` near a no-slip surface, ``phi`` the signed distance to it), so the
interpolant vanishes at the surface rather than at the next node: exactly
for straight walls, to ``O(h^2 / R)`` next to a column of radius ``R``.  The
result is set to zero inside solid (the signed distance interpolated from a
raster at a quarter of the spacing) and outside the window.

Caching: :meth:`FlowField.for_scene` keeps solved fields in memory, keyed by
a hash of the geometry and spacing, and, when the environment variable
``CONJUGATION_ENV_CACHE`` names a directory, on disk as ``.npz`` files
(numeric arrays only, read with ``allow_pickle=False``, written atomically).
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import threading
import time
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import spsolve

from ..checks import number
from .io import atomic_path
from .scene import SIDES, OpenBoundary, Scene

__all__ = ["FlowField", "CACHE_ENV", "SOLVER_VERSION", "geometry_key"]

#: Environment variable naming the on-disk cache directory (no disk cache when unset).
CACHE_ENV = "CONJUGATION_ENV_CACHE"
#: Bumped whenever the discretisation changes, so stale cache files are not reused.
SOLVER_VERSION = "mac-sw-1"

_THETA_MIN = 1e-2  # smallest wall distance (fraction of a link) in the viscous stencil
_THETA_GHOST = 0.1  # smallest wall distance used to extrapolate interpolation ghosts
_MIN_INLET_CELLS = 4  # fewest face nodes across a fluid stretch of an inlet
_MAX_CELLS = 1_500_000  # refuse grids larger than this (a direct solve would take minutes)
_MAX_MAP = 8_000_000  # largest solid bitmap used by velocity()
_MEMORY_SIZE = 16  # fields kept in the in-memory cache

_SIDE_DIR = {"left": (0, +1.0), "right": (0, -1.0), "bottom": (1, +1.0), "top": (1, -1.0)}
_DIRICHLET, _COUPLE, _NEUMANN = 0, 1, 2


# --------------------------------------------------------------------------
# geometry: signed distance to the solid and first crossings of links
class _Solid:
    """Signed distance to the union of wall capsules and obstacle discs (lattice units).

    Negative inside solid, positive in fluid (the exact Euclidean distance to
    the solid outside it); ``+inf`` everywhere when there is no solid.
    """

    def __init__(self, scene: Scene) -> None:
        walls, obs = scene.walls, scene.obstacles
        self.a = np.array([w.a for w in walls], dtype=float).reshape(-1, 2)
        self.ab = np.array([w.b for w in walls], dtype=float).reshape(-1, 2) - self.a
        self.inv_ab2 = 1.0 / np.maximum((self.ab * self.ab).sum(axis=1), 1e-300)
        self.r = np.array([w.radius for w in walls], dtype=float)
        self.c = np.array([o.center for o in obs], dtype=float).reshape(-1, 2)
        self.rc = np.array([o.radius for o in obs], dtype=float)
        radii = np.concatenate([self.r, self.rc])
        #: thinnest solid body (diameter), lattice units
        self.thinnest = float(2 * radii.min()) if radii.size else math.inf
        self.count = len(radii)

    def phi(self, pts: np.ndarray) -> np.ndarray:
        """Signed distance at ``pts`` (n, 2)."""
        pts = np.asarray(pts, dtype=float).reshape(-1, 2)
        out = np.full(len(pts), np.inf)
        if self.count == 0 or len(pts) == 0:
            return out
        chunk = max(1, 1_000_000 // self.count)
        for s in range(0, len(pts), chunk):
            px = pts[s:s + chunk, 0:1]
            py = pts[s:s + chunk, 1:2]
            best = out[s:s + chunk]
            if len(self.r):
                dx = px - self.a[:, 0]
                dy = py - self.a[:, 1]
                t = np.clip((dx * self.ab[:, 0] + dy * self.ab[:, 1]) * self.inv_ab2, 0.0, 1.0)
                dx -= t * self.ab[:, 0]
                dy -= t * self.ab[:, 1]
                np.minimum(best, (np.sqrt(dx * dx + dy * dy) - self.r).min(axis=1), out=best)
            if len(self.rc):
                dx = px - self.c[:, 0]
                dy = py - self.c[:, 1]
                np.minimum(best, (np.sqrt(dx * dx + dy * dy) - self.rc).min(axis=1), out=best)
        return out

    def first_crossing(self, p: np.ndarray, q: np.ndarray, tmax: float = 1.0,
                       phi_p: np.ndarray | None = None) -> np.ndarray:
        """First ``t`` in ``[0, tmax]`` where ``p + t (q - p)`` is solid (``inf`` if none).

        ``p``, ``q``: (n, 2).  Links whose start is farther from the solid than
        their length are skipped (``phi`` is a distance); the others are
        sampled finer than the thinnest body and the crossing is bisected.
        """
        n = len(p)
        out = np.full(n, np.inf)
        if self.count == 0 or n == 0:
            return out
        phi_p = self.phi(p) if phi_p is None else phi_p
        d = q - p
        length = np.sqrt((d * d).sum(axis=1)) * tmax
        out[phi_p <= 0] = 0.0
        cand = np.flatnonzero((phi_p > 0) & (phi_p < length))
        if cand.size == 0:
            return out
        k = int(np.clip(math.ceil(4 * length[cand].max() / self.thinnest), 4, 64))
        ts = tmax * np.arange(1, k + 1) / k
        pc, dc = p[cand], d[cand]
        samples = pc[:, None, :] + ts[None, :, None] * dc[:, None, :]
        solid = (self.phi(samples.reshape(-1, 2)) <= 0).reshape(len(cand), k)
        hit = solid.any(axis=1)
        cand, pc, dc = cand[hit], pc[hit], dc[hit]
        first = solid[hit].argmax(axis=1)
        hi = ts[first]
        lo = np.where(first > 0, ts[np.maximum(first - 1, 0)], 0.0)
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            s = self.phi(pc + mid[:, None] * dc) <= 0
            hi = np.where(s, mid, hi)
            lo = np.where(s, lo, mid)
        out[cand] = hi
        return out


def _fluid_intervals(solid: _Solid, side: str, lo: float, hi: float, width: float,
                     height: float, spacing: float) -> list[tuple[float, float]]:
    """The fluid stretches ``[a, b]`` of ``[lo, hi]`` along a side of the window."""

    def points(s: np.ndarray) -> np.ndarray:
        if side == "left":
            return np.stack([np.zeros_like(s), s], axis=1)
        if side == "right":
            return np.stack([np.full_like(s, width), s], axis=1)
        if side == "bottom":
            return np.stack([s, np.zeros_like(s)], axis=1)
        return np.stack([s, np.full_like(s, height)], axis=1)

    step = min(spacing / 8, solid.thinnest / 4, (hi - lo) / 8)
    s = np.linspace(lo, hi, max(int(math.ceil((hi - lo) / step)) + 1, 9))
    fluid = solid.phi(points(s)) > 0

    def edge(a: float, b: float) -> float:  # fluid at a, solid at b: the surface between
        for _ in range(50):
            m = 0.5 * (a + b)
            if solid.phi(points(np.array([m])))[0] > 0:
                a = m
            else:
                b = m
        return 0.5 * (a + b)

    out = []
    k = 0
    while k < len(s):
        if not fluid[k]:
            k += 1
            continue
        e = k
        while e + 1 < len(s) and fluid[e + 1]:
            e += 1
        a = lo if k == 0 else edge(s[k], s[k - 1])
        b = hi if e == len(s) - 1 else edge(s[e], s[e + 1])
        if b - a > 1e-9:
            out.append((a, b))
        k = e + 1
    return out


def geometry_key(scene: Scene, spacing: float) -> str:
    """Hash of everything the flow depends on: window, walls, obstacles, flow spec, spacing."""
    def f(x: float) -> str:
        return float(x).hex()

    parts = [SOLVER_VERSION, f(scene.width), f(scene.height), f(spacing)]
    parts += [f"W{f(w.a[0])},{f(w.a[1])},{f(w.b[0])},{f(w.b[1])},{f(w.radius)}"
              for w in scene.walls]
    parts += [f"O{f(o.center[0])},{f(o.center[1])},{f(o.radius)}" for o in scene.obstacles]
    if scene.flow is not None:
        parts += [f"I{b.side},{f(b.lo)},{f(b.hi)}" for b in scene.flow.inlets]
        parts += [f"X{b.side},{f(b.lo)},{f(b.hi)}" for b in scene.flow.outlets]
    return hashlib.sha256(";".join(parts).encode()).hexdigest()


def _in_stretches(s: np.ndarray, stretches: Sequence[OpenBoundary]) -> np.ndarray:
    """Which coordinates ``s`` along a side lie in one of ``stretches`` (closed)."""
    m = np.zeros(s.shape, dtype=bool)
    for b in stretches:
        m |= (s >= b.lo) & (s <= b.hi)
    return m


def _index(f: np.ndarray, hi: int) -> np.ndarray:
    """Cell index ``floor(f)`` clamped to ``[0, hi]`` (truncation equals floor once clamped
    at 0; cheaper than ``np.clip``)."""
    i = f.astype(np.intp)
    np.maximum(i, 0, out=i)
    np.minimum(i, hi, out=i)
    return i


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


# --------------------------------------------------------------------------
class FlowField:
    """A steady Stokes velocity field on a regular grid, for unit strength.

    Build with :meth:`solve` (always solves) or :meth:`for_scene` (cached).
    Grid: ``nx x ny`` cells of ``hx x hy`` lattice units covering the window
    exactly (``hx = width / nx`` with ``nx = round(width / spacing)``, and
    likewise in y).  Velocities are in lattice units per time unit for a
    mean inlet speed of 1.

    Public arrays (read-only) follow matplotlib's convention, row = y:
    :attr:`x` (nx,), :attr:`y` (ny,) cell-centre coordinates; :attr:`u`,
    :attr:`v` (ny, nx) velocity at cell centres (0 outside the solved
    fluid); :attr:`solid` (ny, nx) cell centres in solid; :attr:`fluid`
    (ny, nx) cells where the flow was solved.  So
    ``plt.streamplot(f.x, f.y, f.u, f.v)`` draws the streamlines.  The raw
    MAC arrays are indexed ``[i, j]`` (x first): :attr:`u_faces` (nx+1, ny)
    at ``(i hx, (j + 1/2) hy)``, :attr:`v_faces` (nx, ny+1) at ``((i + 1/2)
    hx, j hy)``, :attr:`pressure` (nx, ny) (NaN outside the fluid, mu = 1).
    """

    _memory: OrderedDict[str, FlowField] = OrderedDict()
    _lock = threading.Lock()

    def __init__(self, *, width: float, height: float, spacing: float, nx: int, ny: int,
                 u_faces: np.ndarray, v_faces: np.ndarray, pressure: np.ndarray,
                 active: np.ndarray, solid_cells: np.ndarray, u_pad: np.ndarray,
                 v_pad: np.ndarray, phi_map: np.ndarray, key: str = "",
                 solve_seconds: float = 0.0, source: str = "solved") -> None:
        """Wrap solved arrays (internal; use :meth:`solve` or :meth:`for_scene`).

        ``u_faces`` (nx+1, ny) and ``v_faces`` (nx, ny+1) are the MAC face
        velocities, ``pressure``/``active``/``solid_cells`` (nx, ny) per cell,
        ``u_pad`` (nx+1, ny+2) and ``v_pad`` (nx+2, ny+1) the interpolation
        arrays with ghost rows/columns, ``phi_map`` (mx+1, my+1) the signed
        distance to the solid at the corners of a fine raster of the window
        (interpolated by :meth:`velocity` to zero the field in solid).
        """
        self.width, self.height, self.spacing = float(width), float(height), float(spacing)
        self.nx, self.ny = int(nx), int(ny)
        #: actual cell size (lattice units)
        self.hx, self.hy = self.width / self.nx, self.height / self.ny
        self.key = key
        #: wall-clock seconds of the solve that produced this field
        self.solve_seconds = float(solve_seconds)
        #: where this object came from: "solved" or "disk"
        self.source = source
        self.u_faces = _readonly(np.asarray(u_faces, dtype=float))
        self.v_faces = _readonly(np.asarray(v_faces, dtype=float))
        self.pressure = _readonly(np.asarray(pressure, dtype=float))
        self._active = _readonly(np.asarray(active, dtype=bool))
        self._solid = _readonly(np.asarray(solid_cells, dtype=bool))
        self._u_pad = _readonly(np.asarray(u_pad, dtype=float).ravel())
        self._v_pad = _readonly(np.asarray(v_pad, dtype=float).ravel())
        fm = np.asarray(phi_map, dtype=float)
        self._map = _readonly(fm.ravel())
        self._map_shape = fm.shape
        self._map_sx = (fm.shape[0] - 1) / self.width
        self._map_sy = (fm.shape[1] - 1) / self.height
        self._ihx, self._ihy = 1.0 / self.hx, 1.0 / self.hy
        act = self._active
        uc = 0.5 * (self.u_faces[:-1] + self.u_faces[1:]) * act
        vc = 0.5 * (self.v_faces[:, :-1] + self.v_faces[:, 1:]) * act
        self.u = _readonly(uc.T)
        self.v = _readonly(vc.T)
        self.x = _readonly((np.arange(self.nx) + 0.5) * self.hx)
        self.y = _readonly((np.arange(self.ny) + 0.5) * self.hy)
        self.solid = _readonly(self._solid.T)
        self.fluid = _readonly(act.T)
        self._max_speed = float(max(np.hypot(uc, vc).max(initial=0.0),
                                    np.abs(self.u_faces).max(initial=0.0),
                                    np.abs(self.v_faces).max(initial=0.0)))

    # ------------------------------------------------------------------
    @property
    def max_speed(self) -> float:
        """Largest speed at the grid's nodes (lattice units per time unit, unit strength)."""
        return self._max_speed

    def velocity(self, xy: np.ndarray, strength: float = 1.0) -> np.ndarray:
        """Fluid velocity at points ``xy`` (n, 2), lattice units per time unit.

        Bilinear interpolation of each staggered component; exactly zero in
        solid and outside the window.  ``strength`` multiplies the result
        (the mean inlet speed); ``velocity(xy, s) == velocity(xy) * s``.
        Returns an (n, 2) float array (or (2,) for a single point (2,)).
        """
        xy = np.asarray(xy, dtype=float)
        shape = xy.shape
        pts = xy.reshape(-1, 2)
        x, y = pts[:, 0], pts[:, 1]
        nx, ny = self.nx, self.ny
        # u: nodes at (i hx, (j - 1/2) hy) in the padded array, i in [0, nx], j in [0, ny + 1]
        fx = x * self._ihx
        i = _index(fx, nx - 1)
        fx -= i
        fy = y * self._ihy + 0.5
        j = _index(fy, ny)
        fy -= j
        k = i * (ny + 2) + j
        up = self._u_pad
        u0 = up[k] + (up[k + 1] - up[k]) * fy
        u1 = up[k + ny + 2] + (up[k + ny + 3] - up[k + ny + 2]) * fy
        out = np.empty((len(pts), 2))
        out[:, 0] = u0 + (u1 - u0) * fx
        # v: nodes at ((i - 1/2) hx, j hy), i in [0, nx + 1], j in [0, ny]
        gx = x * self._ihx + 0.5
        i = _index(gx, nx)
        gx -= i
        gy = y * self._ihy
        j = _index(gy, ny - 1)
        gy -= j
        k = i * (ny + 1) + j
        vp = self._v_pad
        v0 = vp[k] + (vp[k + 1] - vp[k]) * gy
        v1 = vp[k + ny + 1] + (vp[k + ny + 2] - vp[k + ny + 1]) * gy
        out[:, 1] = v0 + (v1 - v0) * gx
        # zero in solid (interpolated signed distance <= 0) and outside the window
        mx, my = self._map_shape
        gx = x * self._map_sx
        a = _index(gx, mx - 2)
        gx -= a
        gy = y * self._map_sy
        b = _index(gy, my - 2)
        gy -= b
        k = a * my + b
        pm = self._map
        d0 = pm[k] + (pm[k + 1] - pm[k]) * gy
        d1 = pm[k + my] + (pm[k + my + 1] - pm[k + my]) * gy
        keep = (d0 + (d1 - d0) * gx > 0) & (x >= 0) & (x <= self.width) & (y >= 0) & (
            y <= self.height)
        out[~keep] = 0.0
        if strength != 1.0:
            out *= strength
        return out.reshape(shape)

    def divergence(self) -> np.ndarray:
        """Discrete divergence per cell, (ny, nx), in 1/time unit; NaN outside the fluid.

        The net volume flux out of each cell divided by its area (zero up to
        the solver's round-off).
        """
        div = (np.diff(self.u_faces, axis=0) / self.hx + np.diff(self.v_faces, axis=1) / self.hy)
        return np.where(self._active, div, np.nan).T

    def inflow(self, boundary: OpenBoundary) -> float:
        """Volume flux into the window through a stretch of a side (lattice units^2/time).

        Positive where fluid enters, negative where it leaves; the sum over
        the faces whose centres lie in ``[boundary.lo, boundary.hi]``.
        """
        axis, sign = _SIDE_DIR[boundary.side]
        if axis == 0:
            col = self.u_faces[0 if boundary.side == "left" else -1]
            s, h = self.y, self.hy
        else:
            col = self.v_faces[:, 0 if boundary.side == "bottom" else -1]
            s, h = self.x, self.hx
        m = (s >= boundary.lo) & (s <= boundary.hi)
        return float(sign * col[m].sum() * h)

    def __repr__(self) -> str:
        return (f"FlowField({self.width:g} x {self.height:g}, {self.nx} x {self.ny} cells of "
                f"{self.hx:g} x {self.hy:g}, max_speed={self.max_speed:.3g}, {self.source})")

    # ------------------------------------------------------------------
    # caching
    @classmethod
    def for_scene(cls, scene: Scene, spacing: float) -> FlowField:
        """The scene's unit-strength flow at ``spacing`` (lattice units), cached.

        In memory, keyed by :func:`geometry_key` (a second call returns the
        same object); on disk under ``$CONJUGATION_ENV_CACHE`` when set.
        """
        spacing = number("flow grid spacing", spacing, lo=0, lo_open=True, unit="lattice units")
        key = geometry_key(scene, spacing)
        with cls._lock:
            hit = cls._memory.get(key)
            if hit is not None:
                cls._memory.move_to_end(key)
                return hit
        field = None
        path = _cache_path(key)
        if path is not None and path.is_file():
            field = cls._load(path, key)
        if field is None:
            field = cls.solve(scene, spacing)
            if path is not None:
                with contextlib.suppress(OSError):
                    field._save(path)
        with cls._lock:
            field = cls._memory.setdefault(key, field)
            while len(cls._memory) > _MEMORY_SIZE:
                cls._memory.popitem(last=False)
        return field

    @classmethod
    def clear_cache(cls) -> None:
        """Forget the in-memory cache (the disk cache is left alone)."""
        with cls._lock:
            cls._memory.clear()

    def _arrays(self) -> dict[str, np.ndarray]:
        return {"version": np.array(SOLVER_VERSION), "key": np.array(self.key),
                "scalars": np.array([self.width, self.height, self.spacing, self.solve_seconds]),
                "shape": np.array([self.nx, self.ny]), "u_faces": self.u_faces,
                "v_faces": self.v_faces, "pressure": self.pressure, "active": self._active,
                "solid_cells": self._solid,
                "u_pad": self._u_pad.reshape(self.nx + 1, self.ny + 2),
                "v_pad": self._v_pad.reshape(self.nx + 2, self.ny + 1),
                "phi_map": self._map.reshape(self._map_shape)}

    def _save(self, path: Path) -> None:
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, **self._arrays())

    @classmethod
    def _load(cls, path: Path, key: str) -> FlowField | None:
        """Load a cached field; None if the file is unreadable or for another geometry."""
        try:
            with np.load(path, allow_pickle=False) as z:
                if str(z["version"]) != SOLVER_VERSION or str(z["key"]) != key:
                    return None
                w, h, spacing, secs = (float(s) for s in z["scalars"])
                nx, ny = (int(s) for s in z["shape"])
                return cls(width=w, height=h, spacing=spacing, nx=nx, ny=ny,
                           u_faces=z["u_faces"], v_faces=z["v_faces"], pressure=z["pressure"],
                           active=z["active"], solid_cells=z["solid_cells"], u_pad=z["u_pad"],
                           v_pad=z["v_pad"], phi_map=z["phi_map"], key=key,
                           solve_seconds=secs, source="disk")
        except (OSError, ValueError, KeyError, EOFError, TypeError):
            return None

    # ------------------------------------------------------------------
    @classmethod
    def solve(cls, scene: Scene, spacing: float, *, mean_inlet_speed: float = 1.0) -> FlowField:
        """Solve the steady Stokes flow of ``scene`` on a grid of about ``spacing``.

        ``spacing``: target cell size (lattice units, > 0).  The result is
        for mean inlet speed ``mean_inlet_speed`` (default 1: unit strength,
        what the simulator uses and scales).  Raises :class:`ValueError` for
        a scene without a flow spec, a non-positive spacing, an inlet or
        outlet completely blocked by solid, an inlet not connected to any
        outlet, overlapping inlet/outlet stretches, or a grid too coarse to
        resolve an inlet (fewer than 4 cells across a fluid stretch of it).
        """
        t0 = time.perf_counter()
        spacing = number("flow grid spacing", spacing, lo=0, lo_open=True, unit="lattice units")
        return _Solver(scene, spacing, float(mean_inlet_speed)).run(cls, t0)


def _cache_path(key: str) -> Path | None:
    root = os.environ.get(CACHE_ENV)
    if not root:
        return None
    return Path(root) / f"flow-{key[:40]}.npz"


# --------------------------------------------------------------------------
class _System:
    """The sparse saddle-point system ``[A G; D 0] x = rhs`` as triplets (row, column,
    value; duplicates are summed) and its right-hand side."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []
        self.rhs = np.zeros(n)

    def add(self, rows: np.ndarray, cols: np.ndarray, vals: np.ndarray) -> None:
        """Add ``vals`` at (``rows``, ``cols``)."""
        self.rows.append(rows)
        self.cols.append(cols)
        self.vals.append(vals)

    def solve(self) -> np.ndarray:
        """The solution (direct sparse solve, SuperLU); refuses a singular system."""
        n = self.n
        A = sp.csc_matrix((np.concatenate(self.vals),
                           (np.concatenate(self.rows), np.concatenate(self.cols))),
                          shape=(n, n))
        sol = spsolve(A, self.rhs) if n else np.zeros(0)
        if not np.all(np.isfinite(sol)):
            raise ValueError("the flow solve failed (singular system): check the geometry")
        return sol


class _Nodes(NamedTuple):
    """The unknown nodes of one velocity family (``"u"`` or ``"v"``): grid indices,
    positions ``P`` (lattice units), signed distances ``phiP`` and the family's arrays."""

    fam: str
    ii: np.ndarray
    jj: np.ndarray
    P: np.ndarray
    phiP: np.ndarray
    idx: np.ndarray
    known: np.ndarray
    near: np.ndarray


class _Link(NamedTuple):
    """Per node, its neighbour along one link: ``kind`` (Dirichlet, coupled unknown or
    Neumann), ``theta`` (distance to a wall along the link, fraction of a cell), ``col``
    (the coupled unknown) and ``val`` (the known value)."""

    kind: np.ndarray
    theta: np.ndarray
    col: np.ndarray
    val: np.ndarray


class _Ghosts:
    """Interpolation ghosts collected while assembling: ghost = factor * u of a row."""

    def __init__(self) -> None:
        self.pad: list[np.ndarray] = []
        self.node: list[np.ndarray] = []
        self.fac: list[np.ndarray] = []

    def add(self, pad: np.ndarray, node: np.ndarray, fac: np.ndarray) -> None:
        """Ghosts at padded flat indices ``pad``, from the fluid nodes ``node`` (positions
        in the family's node list) times ``fac``."""
        self.pad.append(pad)
        self.node.append(node)
        self.fac.append(fac)

    def arrays(self, row: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(padded flat index, row of the fluid node, factor), in the order collected."""
        if self.pad:
            return (np.concatenate(self.pad), row[np.concatenate(self.node)],
                    np.concatenate(self.fac))
        return (np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp), np.zeros(0))


# --------------------------------------------------------------------------
class _Solver:
    """Assembles and solves the MAC saddle-point system for one scene.

    :meth:`run` takes the steps in order; each step leaves its arrays on the
    solver for the next ones (indexed ``[i, j]``, x first): ``fluid_c`` (cells
    whose centre is fluid), ``open_u``/``open_v`` (faces whose velocity is an
    unknown), ``ub``/``vb`` (prescribed face velocities: the inlet profiles),
    ``active`` (cells connected to an outlet), ``near_u``/``near_v`` (velocity
    nodes touching an active cell) and ``iu``/``iv``/``ip`` (the unknowns'
    numbers, -1 where none).
    """

    def __init__(self, scene: Scene, spacing: float, speed: float) -> None:
        if scene.flow is None:
            raise ValueError(f"scene {scene.name!r} has no flow spec (inlets and outlets)")
        self.scene, self.flow, self.speed = scene, scene.flow, speed
        self.W, self.H = float(scene.width), float(scene.height)
        self.nx = max(1, round(self.W / spacing))
        self.ny = max(1, round(self.H / spacing))
        if self.nx * self.ny > _MAX_CELLS:
            raise ValueError(f"flow grid spacing={spacing:g} gives {self.nx} x {self.ny} cells "
                             f"(more than {_MAX_CELLS}); use a coarser spacing")
        self.spacing = spacing
        self.hx, self.hy = self.W / self.nx, self.H / self.ny
        self.solid = _Solid(scene)
        for group in (self.flow.inlets, self.flow.outlets):
            for b in group:
                extent = self.H if b.side in ("left", "right") else self.W
                if not (0 <= b.lo < b.hi <= extent):
                    raise ValueError(f"flow stretch {b} lies outside its side [0, {extent:g}]")
        for a in self.flow.inlets:
            for b in self.flow.outlets:
                if a.side == b.side and a.lo < b.hi and b.lo < a.hi:
                    raise ValueError(f"inlet {_name(a)} overlaps outlet {_name(b)}")

    # positions of the node families
    def _pos(self, fam: str, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        ox, oy = {"c": (0.5, 0.5), "u": (0.0, 0.5), "v": (0.5, 0.0)}[fam]
        return np.stack([(i + ox) * self.hx, (j + oy) * self.hy], axis=-1).reshape(-1, 2)

    def run(self, cls: type[FlowField], t0: float) -> FlowField:
        """Solve and wrap the result; ``t0`` (``time.perf_counter``) starts the clock.

        The steps: classify the cells (fluid or solid) and the faces (open
        between fluid cells; prescribed on the sides: the inlet profiles, 0 on
        walls), keep the cells connected to an outlet (the rest is stagnant),
        number the unknowns, assemble momentum, pressure gradient and
        continuity rows, solve, and extend the solution through the walls for
        interpolation.
        """
        self._cells()
        self._interior_faces()
        self._side_faces()
        self._active_cells()
        self._close_stagnant_faces()
        system = self._number_unknowns()
        ghosts = {fam: self._momentum(fam, idx, known, near, system)
                  for fam, idx, known, near in (("u", self.iu, self.ub, self.near_u),
                                                ("v", self.iv, self.vb, self.near_v))}
        self._pressure_gradient(system)
        self._continuity(system)
        return self._field(cls, t0, system.solve(), ghosts)

    # --- the steps of run, in order ------------------------------------
    def _cells(self) -> None:
        """Cell centres ``pc`` (nx*ny, 2) and which of them lie in fluid (``fluid_c``)."""
        nx, ny = self.nx, self.ny
        ic, jc = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        self.pc = self._pos("c", ic, jc)
        self.fluid_c = self.solid.phi(self.pc).reshape(nx, ny) > 0

    def _interior_faces(self) -> None:
        """Open interior faces: both centres fluid and nothing solid between them.

        Sets ``open_u`` (nx+1, ny) and ``open_v`` (nx, ny+1) (the side faces
        closed for now) and the prescribed face velocities ``ub``, ``vb`` (0).
        """
        nx, ny, fluid_c = self.nx, self.ny, self.fluid_c
        self.open_u = np.zeros((nx + 1, ny), dtype=bool)
        self.open_v = np.zeros((nx, ny + 1), dtype=bool)
        self.ub = np.zeros((nx + 1, ny))
        self.vb = np.zeros((nx, ny + 1))
        centres = self.pc.reshape(nx, ny, 2)
        for fam in "uv":
            if fam == "u":
                a = centres[:-1].reshape(-1, 2)
                b = centres[1:].reshape(-1, 2)
                both = (fluid_c[:-1] & fluid_c[1:]).ravel()
            else:
                a = centres[:, :-1].reshape(-1, 2)
                b = centres[:, 1:].reshape(-1, 2)
                both = (fluid_c[:, :-1] & fluid_c[:, 1:]).ravel()
            ok = both.copy()
            idx = np.flatnonzero(both)
            ok[idx] = ~np.isfinite(self.solid.first_crossing(a[idx], b[idx]))
            if fam == "u":
                self.open_u[1:-1] = ok.reshape(nx - 1, ny)
            else:
                self.open_v[:, 1:-1] = ok.reshape(nx, ny - 1)

    def _side_faces(self) -> None:
        """The window's side faces: outlets open (unknown), inlets the prescribed
        parabolic profile (into ``ub``/``vb``), walls 0.  Refuses blocked inlets
        and outlets and inlets too narrow for the grid."""
        inlet_flux_total = 0.0
        for side in SIDES:
            inl = [b for b in self.flow.inlets if b.side == side]
            out = [b for b in self.flow.outlets if b.side == side]
            if not inl and not out:
                continue
            s, face_pos, cell_pos, cells = self._side(side)
            reach = ~np.isfinite(self.solid.first_crossing(cell_pos, face_pos)) & (
                self.fluid_c.ravel()[cells])
            if out:
                self._set_side(side, self.open_u, self.open_v, _in_stretches(s, out) & reach)
                for b in out:
                    if not self._fluid_stretches(b):
                        raise ValueError(f"outlet {_name(b)} is completely blocked by solid")
            vals = np.zeros(len(s))
            for b in inl:
                self._inlet_profile(b, s, reach, vals)
            vals *= reach * self.speed * _SIDE_DIR[side][1]
            inlet_flux_total += abs(vals).sum()
            self._set_side(side, self.ub, self.vb, vals)
        if inlet_flux_total == 0.0 and self.speed != 0.0:
            raise ValueError("no inlet reaches the fluid: the inlets are blocked by solid")

    def _fluid_stretches(self, b: OpenBoundary) -> list[tuple[float, float]]:
        """The fluid stretches ``[a, b]`` of an inlet or outlet (lattice units along its side)."""
        return _fluid_intervals(self.solid, b.side, b.lo, b.hi, self.W, self.H, self.spacing)

    def _inlet_profile(self, b: OpenBoundary, s: np.ndarray, reach: np.ndarray,
                       vals: np.ndarray) -> None:
        """Write inlet ``b``'s unit-mean parabola over each of its fluid stretches into
        ``vals`` (at the side's face coordinates ``s``)."""
        ivs = self._fluid_stretches(b)
        if not ivs:
            raise ValueError(f"inlet {_name(b)} is completely blocked by solid")
        for lo, hi in ivs:
            m = (s > lo) & (s < hi)
            n_res = int((m & reach).sum())
            if n_res < _MIN_INLET_CELLS:
                raise ValueError(
                    f"flow grid spacing={self.spacing:g} is too coarse for inlet "
                    f"{_name(b)}: its fluid stretch [{lo:g}, {hi:g}] (width "
                    f"{hi - lo:g}) spans only {n_res} grid cell(s), at least "
                    f"{_MIN_INLET_CELLS} needed; use a spacing <= {(hi - lo) / 5:.3g}")
            vals[m] = 6.0 * (s[m] - lo) * (hi - s[m]) / (hi - lo) ** 2

    def _active_cells(self) -> None:
        """``active`` (nx, ny): fluid cells connected to an outlet through open faces.

        Refuses an inlet whose cells are not connected to any outlet.
        """
        nx, ny, open_u, open_v = self.nx, self.ny, self.open_u, self.open_v
        ncell = nx * ny
        cid = np.arange(ncell).reshape(nx, ny)
        rows = [cid[:-1][open_u[1:-1]], cid[:, :-1][open_v[:, 1:-1]]]
        cols = [cid[1:][open_u[1:-1]], cid[:, 1:][open_v[:, 1:-1]]]
        out_cells = np.concatenate([cid[0][open_u[0]], cid[-1][open_u[-1]],
                                    cid[:, 0][open_v[:, 0]], cid[:, -1][open_v[:, -1]]])
        rows.append(out_cells)
        cols.append(np.full(len(out_cells), ncell))
        r, c = np.concatenate(rows), np.concatenate(cols)
        graph = sp.coo_matrix((np.ones(len(r)), (r, c)), shape=(ncell + 1, ncell + 1))
        _, label = connected_components(graph, directed=False)
        active = (label[:ncell] == label[ncell]).reshape(nx, ny) & self.fluid_c
        if len(out_cells) == 0:
            active[:] = False
        fed = np.zeros((nx, ny), dtype=bool)
        fed[0] |= self.ub[0] != 0
        fed[-1] |= self.ub[-1] != 0
        fed[:, 0] |= self.vb[:, 0] != 0
        fed[:, -1] |= self.vb[:, -1] != 0
        if (fed & ~active).any():
            raise ValueError("an inlet is not connected to any outlet through the fluid "
                             "(walls or obstacles close the way)")
        self.active = active

    def _close_stagnant_faces(self) -> None:
        """Close the faces of stagnant pockets; ``near_u``/``near_v``: the velocity nodes
        touching an active cell."""
        nx, ny, active = self.nx, self.ny, self.active
        act_pad_x = np.zeros((nx + 2, ny), dtype=bool)
        act_pad_x[1:-1] = active
        self.open_u &= act_pad_x[:-1] | act_pad_x[1:]
        self.open_u[1:-1] &= active[:-1] & active[1:]
        act_pad_y = np.zeros((nx, ny + 2), dtype=bool)
        act_pad_y[:, 1:-1] = active
        self.open_v &= act_pad_y[:, :-1] | act_pad_y[:, 1:]
        self.open_v[:, 1:-1] &= active[:, :-1] & active[:, 1:]
        self.near_u = act_pad_x[:-1] | act_pad_x[1:]
        self.near_v = act_pad_y[:, :-1] | act_pad_y[:, 1:]

    def _number_unknowns(self) -> _System:
        """Number the unknowns (open u faces, open v faces, active cells' pressures):
        ``iu``, ``iv``, ``ip`` (-1 where not an unknown); an empty system of that size."""
        nx, ny = self.nx, self.ny
        self.nu, self.nv = int(self.open_u.sum()), int(self.open_v.sum())
        npr = int(self.active.sum())
        self.iu = np.full((nx + 1, ny), -1)
        self.iu[self.open_u] = np.arange(self.nu)
        self.iv = np.full((nx, ny + 1), -1)
        self.iv[self.open_v] = self.nu + np.arange(self.nv)
        self.ip = np.full((nx, ny), -1)
        self.ip[self.active] = self.nu + self.nv + np.arange(npr)
        return _System(self.nu + self.nv + npr)

    def _pressure_gradient(self, system: _System) -> None:
        """The pressure-gradient columns of the momentum rows (scaled by hx*hy like the
        viscous part)."""
        nx, ny, hx, hy, ip = self.nx, self.ny, self.hx, self.hy, self.ip
        scale = hx * hy
        for fam, idx in (("u", self.iu), ("v", self.iv)):
            ii, jj = np.nonzero(idx >= 0)
            row = idx[ii, jj]
            h = hx if fam == "u" else hy
            for shift, sign in ((0, 1.0), (-1, -1.0)):
                ci = ii + shift if fam == "u" else ii
                cj = jj + shift if fam == "v" else jj
                ok = (ci >= 0) & (ci < nx) & (cj >= 0) & (cj < ny)
                pi = np.full(len(row), -1)
                pi[ok] = ip[ci[ok], cj[ok]]
                ok &= pi >= 0
                system.add(row[ok], pi[ok], np.full(ok.sum(), sign * scale / h))

    def _continuity(self, system: _System) -> None:
        """The continuity rows: net outflow of each active cell (scaled by h); the
        prescribed faces' flux goes to the right-hand side."""
        ai, aj = np.nonzero(self.active)
        prow = self.ip[ai, aj]
        hs = math.sqrt(self.hx * self.hy)
        for fam, idx, known, h in (("u", self.iu, self.ub, self.hx),
                                   ("v", self.iv, self.vb, self.hy)):
            for shift, sign in ((1, 1.0), (0, -1.0)):
                fi = ai + shift if fam == "u" else ai
                fj = aj + shift if fam == "v" else aj
                col = idx[fi, fj]
                unk = col >= 0
                system.add(prow[unk], col[unk], np.full(unk.sum(), sign * hs / h))
                np.add.at(system.rhs, prow[~unk], -sign * hs / h * known[fi[~unk], fj[~unk]])

    def _field(self, cls: type[FlowField], t0: float, sol: np.ndarray,
               ghosts: dict[str, tuple]) -> FlowField:
        """The solved face velocities and pressures, their interpolation arrays, wrapped."""
        nu, nv = self.nu, self.nv
        u = self.ub.copy()
        u[self.open_u] = sol[:nu]
        v = self.vb.copy()
        v[self.open_v] = sol[nu:nu + nv]
        p = np.full((self.nx, self.ny), np.nan)
        p[self.active] = sol[nu + nv:]
        u_pad = self._pad("u", self._extend("u", u, self.iu, self.near_u), ghosts["u"], sol)
        v_pad = self._pad("v", self._extend("v", v, self.iv, self.near_v), ghosts["v"], sol)
        return cls(width=self.W, height=self.H, spacing=self.spacing, nx=self.nx, ny=self.ny,
                   u_faces=u, v_faces=v, pressure=p, active=self.active,
                   solid_cells=~self.fluid_c, u_pad=u_pad, v_pad=v_pad,
                   phi_map=self._phi_map(), key=geometry_key(self.scene, self.spacing),
                   solve_seconds=time.perf_counter() - t0)

    # ------------------------------------------------------------------
    def _side(self, side: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Coordinates along ``side`` of its face nodes, their positions, their cells'
        centres and flat cell indices."""
        nx, ny, hx, hy = self.nx, self.ny, self.hx, self.hy
        if side in ("left", "right"):
            j = np.arange(ny)
            i_face = 0 if side == "left" else nx
            i_cell = 0 if side == "left" else nx - 1
            s = (j + 0.5) * hy
            face = np.stack([np.full(ny, i_face * hx), s], axis=1)
            cell = np.stack([np.full(ny, (i_cell + 0.5) * hx), s], axis=1)
            return s, face, cell, i_cell * ny + j
        i = np.arange(nx)
        j_face = 0 if side == "bottom" else ny
        j_cell = 0 if side == "bottom" else ny - 1
        s = (i + 0.5) * hx
        face = np.stack([s, np.full(nx, j_face * hy)], axis=1)
        cell = np.stack([s, np.full(nx, (j_cell + 0.5) * hy)], axis=1)
        return s, face, cell, i * ny + j_cell

    @staticmethod
    def _set_side(side: str, a_u: np.ndarray, a_v: np.ndarray, vals: np.ndarray) -> None:
        if side == "left":
            a_u[0] = vals
        elif side == "right":
            a_u[-1] = vals
        elif side == "bottom":
            a_v[:, 0] = vals
        else:
            a_v[:, -1] = vals

    def _momentum(self, fam: str, idx: np.ndarray, known: np.ndarray, near: np.ndarray,
                  system: _System) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Viscous rows ``-lap(u) * hx*hy`` of one velocity family (Shortley-Weller).

        ``idx``: the family's unknown numbers (-1: not an unknown), ``known``: its
        prescribed values, ``near``: its nodes touching an active cell.  Returns
        the interpolation ghosts it determines (rows beyond the window's sides,
        stagnant nodes across a wall) as (padded flat index, row of the fluid
        node, factor): ghost = factor * u_P.
        """
        ii, jj = np.nonzero(idx >= 0)
        P = self._pos(fam, ii, jj)
        nodes = _Nodes(fam, ii, jj, P, self.solid.phi(P), idx, known, near)
        row = idx[ii, jj]
        ghosts = _Ghosts()
        diag = np.zeros(len(row))
        for axis in (0, 1):
            links = [self._link(nodes, axis, step, ghosts) for step in (-1, +1)]
            self._second_difference(self.hx if axis == 0 else self.hy, links, row, diag,
                                    system)
        system.add(row, row, diag)
        return ghosts.arrays(row)

    def _link(self, nodes: _Nodes, axis: int, step: int, ghosts: _Ghosts) -> _Link:
        """Each node's neighbour one step along ``axis``: how the stencil treats it
        (an unknown to couple, a known or no-slip value, or a mirror at an outlet)
        and the wall distance ``theta`` along the link (fraction of a cell)."""
        n = len(nodes.P)
        qi, qj = (nodes.ii + step, nodes.jj) if axis == 0 else (nodes.ii, nodes.jj + step)
        Q = nodes.P.copy()
        Q[:, axis] += step * (self.hx if axis == 0 else self.hy)
        link = _Link(np.full(n, _DIRICHLET), np.ones(n), np.full(n, -1), np.zeros(n))
        qa = qi if axis == 0 else qj
        beyond = (qa < 0) | (qa >= nodes.idx.shape[axis])
        inside = ~beyond
        if beyond.any():
            self._beyond_window(nodes, axis, step, qi, qj, Q, np.flatnonzero(beyond), link,
                                ghosts)
        if inside.any():
            self._across_link(nodes, qi, qj, Q, np.flatnonzero(inside), link, ghosts)
        return link._replace(theta=np.maximum(link.theta, _THETA_MIN))

    def _beyond_window(self, nodes: _Nodes, axis: int, step: int, qi: np.ndarray,
                       qj: np.ndarray, Q: np.ndarray, b: np.ndarray, link: _Link,
                       ghosts: _Ghosts) -> None:
        """Neighbours ``b`` beyond the window: a mirror (zero gradient) at an outlet,
        no-slip at the closed side; their interpolation ghosts."""
        if axis == (0 if nodes.fam == "u" else 1):
            # only outlet face nodes have their normal neighbour outside
            link.kind[b] = _NEUMANN
            return
        side = ("left" if step < 0 else "right") if axis == 0 else (
            "bottom" if step < 0 else "top")
        s = nodes.P[b, 1 - axis]
        outl = _in_stretches(s, [o for o in self.flow.outlets if o.side == side])
        link.kind[b[outl]] = _NEUMANN
        d = b[~outl]
        t = self.solid.first_crossing(nodes.P[d], Q[d], 0.5, nodes.phiP[d])
        link.theta[d] = np.minimum(t, 0.5)
        gi, gj = self._pad_index(nodes.fam, qi[b], qj[b])
        fac = np.where(outl, 1.0, -(1 - np.maximum(link.theta[b], _THETA_GHOST))
                       / np.maximum(link.theta[b], _THETA_GHOST))
        ghosts.add(self._pad_flat(nodes.fam, gi, gj), b, fac)

    def _across_link(self, nodes: _Nodes, qi: np.ndarray, qj: np.ndarray, Q: np.ndarray,
                     d: np.ndarray, link: _Link, ghosts: _Ghosts) -> None:
        """Neighbours ``d`` inside the window: across a solid surface no-slip at the
        surface (and a ghost for a stagnant fluid node beyond it), else the neighbour
        itself, an unknown or a prescribed value."""
        fam, idx = nodes.fam, nodes.idx
        t = self.solid.first_crossing(nodes.P[d], Q[d], 1.0, nodes.phiP[d])
        cross = t < 1.0
        qidx = idx[qi[d], qj[d]]
        # node beyond a surface: no-slip at the surface
        link.theta[d[cross]] = t[cross]
        # interpolation ghost for a stagnant fluid node across a wall: the linear
        # extension of this side's field through the surface (solid and closed nodes
        # get theirs from _extend)
        q_i, q_j = qi[d], qj[d]
        lim_n = idx.shape[0] - 1 if fam == "u" else idx.shape[1] - 1
        qn = q_i if fam == "u" else q_j
        ok = (idx[q_i, q_j] < 0) & (qn > 0) & (qn < lim_n) & cross
        ok &= ~nodes.near[q_i, q_j] & (self.solid.phi(Q[d]) > 0)
        th = np.maximum(np.where(cross, t, 1.0), _THETA_GHOST)
        gi, gj = self._pad_index(fam, q_i[ok], q_j[ok])
        ghosts.add(self._pad_flat(fam, gi, gj), d[ok], (-(1 - th) / th)[ok])
        # regular neighbour: unknown or prescribed
        dr = d[~cross]
        qr = qidx[~cross]
        unk = qr >= 0
        link.kind[dr[unk]] = _COUPLE
        link.col[dr[unk]] = qr[unk]
        link.val[dr[~unk]] = nodes.known[qi[dr[~unk]], qj[dr[~unk]]]

    def _second_difference(self, h: float, links: list[_Link], row: np.ndarray,
                           diag: np.ndarray, system: _System) -> None:
        """The Shortley-Weller second difference along one axis (cell size ``h``) from
        the two links: diagonal into ``diag``, couplings and known values into ``system``."""
        scale = self.hx * self.hy
        tm, tp = links[0].theta, links[1].theta
        nm, np_ = links[0].kind == _NEUMANN, links[1].kind == _NEUMANN
        tm = np.where(nm, 1.0, tm)
        tp = np.where(np_, 1.0, tp)
        cm = 2.0 / (h * h * tm * (tm + tp)) * scale
        cp = 2.0 / (h * h * tp * (tm + tp)) * scale
        cP = 2.0 / (h * h * tm * tp) * scale
        both_neumann = nm & np_
        cm[both_neumann] = cp[both_neumann] = cP[both_neumann] = 0.0
        diag += cP
        for link, coef in ((links[0], cm), (links[1], cp)):
            neu = link.kind == _NEUMANN
            diag[neu] -= coef[neu]  # ghost = u_P
            cpl = link.kind == _COUPLE
            system.add(row[cpl], link.col[cpl], -coef[cpl])
            dir_ = link.kind == _DIRICHLET
            np.add.at(system.rhs, row[dir_], coef[dir_] * link.val[dir_])

    def _pad_index(self, fam: str, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Node (i, j) of a family -> index in its padded interpolation array."""
        return (i, j + 1) if fam == "u" else (i + 1, j)

    def _pad_flat(self, fam: str, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        ncol = self.ny + 2 if fam == "u" else self.ny + 1
        return i * ncol + j

    def _extend(self, fam: str, vals: np.ndarray, idx: np.ndarray, near: np.ndarray
                ) -> np.ndarray:
        """Node values for interpolation: the solution, extended through the walls.

        Near a no-slip surface the velocity is proportional to the distance to
        it, ``u ~ g * phi``.  ``g = u / phi`` is taken at solved nodes at least
        a quarter cell from the solid and spread (weighted 3x3 averages, three
        layers) to the nodes that are not unknowns: solid nodes within two
        cells of the surface (``u = g * phi < 0``: the linear extension) and
        fluid nodes closed by the staircase next to the flow (``u = g * phi``
        instead of 0).  Bilinear interpolation of these values vanishes close
        to the true surface, also a curved one.  Side faces of the window keep
        their exact boundary values.
        """
        NX, NY = idx.shape
        h = min(self.hx, self.hy)
        ii, jj = np.meshgrid(np.arange(NX), np.arange(NY), indexing="ij")
        phi = np.minimum(self.solid.phi(self._pos(fam, ii, jj)), 1e6).reshape(NX, NY)
        unk = idx >= 0
        side = np.zeros((NX, NY), dtype=bool)
        if fam == "u":
            side[[0, -1]] = True
        else:
            side[:, [0, -1]] = True
        target = ~unk & ~side & (((phi <= 0) & (phi > -2 * h)) | ((phi > 0) & near))
        have = unk & (phi >= 0.25 * h)
        g = np.where(have, vals / np.where(have, phi, 1.0), 0.0)
        todo = target.copy()
        for _ in range(3):
            if not todo.any():
                break
            gp = np.pad(g * have, 1)
            wp = np.pad(have.astype(float), 1)
            num = np.zeros((NX, NY))
            den = np.zeros((NX, NY))
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    if di == dj == 0:
                        continue
                    w = 1.0 if di == 0 or dj == 0 else 0.5
                    sl = (slice(1 + di, 1 + di + NX), slice(1 + dj, 1 + dj + NY))
                    num += w * gp[sl]
                    den += w * wp[sl]
            new = todo & (den > 0)
            g[new] = num[new] / den[new]
            have |= new
            todo &= ~new
        out = vals.copy()
        done = target & ~todo
        out[done] = g[done] * np.maximum(phi[done], -2 * h)
        return out

    def _pad(self, fam: str, vals: np.ndarray, ghosts: tuple, sol: np.ndarray) -> np.ndarray:
        """The interpolation array of a family: node values plus averaged ghost values."""
        nx, ny = self.nx, self.ny
        shape = (nx + 1, ny + 2) if fam == "u" else (nx + 2, ny + 1)
        pad = np.zeros(shape)
        if fam == "u":
            pad[:, 1:-1] = vals
        else:
            pad[1:-1, :] = vals
        flat = pad.ravel()
        g_pad, g_row, g_fac = ghosts
        if len(g_pad):
            total = np.zeros(flat.size)
            count = np.zeros(flat.size)
            np.add.at(total, g_pad, g_fac * sol[g_row])
            np.add.at(count, g_pad, 1.0)
            m = count > 0
            flat[m] = total[m] / count[m]
        return pad

    def _phi_map(self) -> np.ndarray:
        """Signed distance to the solid at the corners of a raster of the window.

        Raster step: a quarter of the spacing, at most half the thinnest body, so
        that bilinear interpolation of the distance finds every body's surface
        to well under a cell (exactly for straight walls).  Clipped to
        +-1e6 (no solid: all fluid).
        """
        res = min(self.hx, self.hy) / 4
        if self.solid.thinnest < math.inf:
            res = min(res, self.solid.thinnest / 2)
        mx = max(1, math.ceil(self.W / res))
        my = max(1, math.ceil(self.H / res))
        if (mx + 1) * (my + 1) > _MAX_MAP:
            f = math.sqrt((mx + 1) * (my + 1) / _MAX_MAP)
            mx, my = max(1, int(mx / f)), max(1, int(my / f))
        gx = np.linspace(0.0, self.W, mx + 1)
        gy = np.linspace(0.0, self.H, my + 1)
        pts = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)
        return np.clip(self.solid.phi(pts), -1e6, 1e6).reshape(mx + 1, my + 1)


def _name(b: OpenBoundary) -> str:
    return f"{b.side} [{b.lo:g}, {b.hi:g}]"
