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

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import spsolve

from .io import atomic_path
from .scene import OpenBoundary, Scene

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
        _check_spacing(spacing)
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
        _check_spacing(spacing)
        return _Solver(scene, float(spacing), float(mean_inlet_speed)).run(cls, t0)


def _check_spacing(spacing: float) -> None:
    if isinstance(spacing, bool) or not isinstance(spacing, (int, float, np.floating)) or not (
            math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"flow grid spacing={spacing!r}: expected a finite number > 0 "
                         "(lattice units)")


def _cache_path(key: str) -> Path | None:
    root = os.environ.get(CACHE_ENV)
    if not root:
        return None
    return Path(root) / f"flow-{key[:40]}.npz"


# --------------------------------------------------------------------------
class _Solver:
    """Assembles and solves the MAC saddle-point system for one scene."""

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
        nx, ny, hx, hy, S = self.nx, self.ny, self.hx, self.hy, self.solid
        ic, jc = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        pc = self._pos("c", ic, jc)
        phic = S.phi(pc).reshape(nx, ny)
        fluid_c = phic > 0

        # ---- faces: open (unknown) / prescribed -------------------------------
        # u faces (nx+1, ny), v faces (nx, ny+1)
        open_u = np.zeros((nx + 1, ny), dtype=bool)
        open_v = np.zeros((nx, ny + 1), dtype=bool)
        ub = np.zeros((nx + 1, ny))
        vb = np.zeros((nx, ny + 1))
        # interior faces: both centres fluid and nothing solid between them
        for fam in "uv":
            if fam == "u":
                a = pc.reshape(nx, ny, 2)[:-1].reshape(-1, 2)
                b = pc.reshape(nx, ny, 2)[1:].reshape(-1, 2)
                both = (fluid_c[:-1] & fluid_c[1:]).ravel()
            else:
                a = pc.reshape(nx, ny, 2)[:, :-1].reshape(-1, 2)
                b = pc.reshape(nx, ny, 2)[:, 1:].reshape(-1, 2)
                both = (fluid_c[:, :-1] & fluid_c[:, 1:]).ravel()
            ok = both.copy()
            idx = np.flatnonzero(both)
            ok[idx] = ~np.isfinite(S.first_crossing(a[idx], b[idx]))
            if fam == "u":
                open_u[1:-1] = ok.reshape(nx - 1, ny)
            else:
                open_v[:, 1:-1] = ok.reshape(nx, ny - 1)

        # side faces: inlets (prescribed profile), outlets (unknown), walls (0)
        inlet_flux_total = 0.0
        for side in ("left", "right", "bottom", "top"):
            inl = [b for b in self.flow.inlets if b.side == side]
            out = [b for b in self.flow.outlets if b.side == side]
            if not inl and not out:
                continue
            s, face_pos, cell_pos, cells = self._side(side)
            reach = ~np.isfinite(S.first_crossing(cell_pos, face_pos)) & fluid_c.ravel()[cells]
            if out:
                in_out = _in_stretches(s, out)
                self._set_side(side, open_u, open_v, in_out & reach)
                for b in out:
                    if not _fluid_intervals(S, side, b.lo, b.hi, self.W, self.H, self.spacing):
                        raise ValueError(f"outlet {_name(b)} is completely blocked by solid")
            vals = np.zeros(len(s))
            for b in inl:
                ivs = _fluid_intervals(S, side, b.lo, b.hi, self.W, self.H, self.spacing)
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
            vals *= reach * self.speed * _SIDE_DIR[side][1]
            inlet_flux_total += abs(vals).sum()
            self._set_side(side, ub, vb, vals)
        if inlet_flux_total == 0.0 and self.speed != 0.0:
            raise ValueError("no inlet reaches the fluid: the inlets are blocked by solid")

        # ---- connectivity: cells reachable from an outlet ---------------------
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
        active = (label[:ncell] == label[ncell]).reshape(nx, ny) & fluid_c
        if len(out_cells) == 0:
            active[:] = False
        fed = np.zeros((nx, ny), dtype=bool)
        fed[0] |= ub[0] != 0
        fed[-1] |= ub[-1] != 0
        fed[:, 0] |= vb[:, 0] != 0
        fed[:, -1] |= vb[:, -1] != 0
        if (fed & ~active).any():
            raise ValueError("an inlet is not connected to any outlet through the fluid "
                             "(walls or obstacles close the way)")
        # close the faces of stagnant pockets
        act_pad_x = np.zeros((nx + 2, ny), dtype=bool)
        act_pad_x[1:-1] = active
        open_u &= act_pad_x[:-1] | act_pad_x[1:]
        open_u[1:-1] &= active[:-1] & active[1:]
        act_pad_y = np.zeros((nx, ny + 2), dtype=bool)
        act_pad_y[:, 1:-1] = active
        open_v &= act_pad_y[:, :-1] | act_pad_y[:, 1:]
        open_v[:, 1:-1] &= active[:, :-1] & active[:, 1:]

        # ---- numbering ---------------------------------------------------------
        nu, nv, npr = int(open_u.sum()), int(open_v.sum()), int(active.sum())
        iu = np.full((nx + 1, ny), -1)
        iu[open_u] = np.arange(nu)
        iv = np.full((nx, ny + 1), -1)
        iv[open_v] = nu + np.arange(nv)
        ip = np.full((nx, ny), -1)
        ip[active] = nu + nv + np.arange(npr)
        N = nu + nv + npr

        R: list[np.ndarray] = []
        C: list[np.ndarray] = []
        V: list[np.ndarray] = []
        rhs = np.zeros(N)
        ghosts = {}
        near_u = act_pad_x[:-1] | act_pad_x[1:]  # u nodes touching an active cell
        near_v = act_pad_y[:, :-1] | act_pad_y[:, 1:]
        for fam, idx, known, near in (("u", iu, ub, near_u), ("v", iv, vb, near_v)):
            ghosts[fam] = self._momentum(fam, idx, known, near, R, C, V, rhs)
        scale = hx * hy
        # pressure gradient (rows scaled by hx*hy like the viscous part)
        for fam, idx in (("u", iu), ("v", iv)):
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
                R.append(row[ok])
                C.append(pi[ok])
                V.append(np.full(ok.sum(), sign * scale / h))
        # continuity: net outflow of each active cell (rows scaled by h)
        ai, aj = np.nonzero(active)
        prow = ip[ai, aj]
        hs = math.sqrt(hx * hy)
        for fam, idx, known, h in (("u", iu, ub, hx), ("v", iv, vb, hy)):
            for shift, sign in ((1, 1.0), (0, -1.0)):
                fi = ai + shift if fam == "u" else ai
                fj = aj + shift if fam == "v" else aj
                col = idx[fi, fj]
                unk = col >= 0
                R.append(prow[unk])
                C.append(col[unk])
                V.append(np.full(unk.sum(), sign * hs / h))
                np.add.at(rhs, prow[~unk], -sign * hs / h * known[fi[~unk], fj[~unk]])
        A = sp.csc_matrix((np.concatenate(V), (np.concatenate(R), np.concatenate(C))),
                          shape=(N, N))
        sol = spsolve(A, rhs) if N else np.zeros(0)
        if not np.all(np.isfinite(sol)):
            raise ValueError("the flow solve failed (singular system): check the geometry")

        u = ub.copy()
        u[open_u] = sol[:nu]
        v = vb.copy()
        v[open_v] = sol[nu:nu + nv]
        p = np.full((nx, ny), np.nan)
        p[active] = sol[nu + nv:]
        u_pad = self._pad("u", self._extend("u", u, iu, near_u), ghosts["u"], sol)
        v_pad = self._pad("v", self._extend("v", v, iv, near_v), ghosts["v"], sol)
        phi_map = self._phi_map()
        return cls(width=self.W, height=self.H, spacing=self.spacing, nx=nx, ny=ny, u_faces=u,
                   v_faces=v, pressure=p, active=active, solid_cells=~fluid_c, u_pad=u_pad,
                   v_pad=v_pad, phi_map=phi_map, key=geometry_key(self.scene, self.spacing),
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
                  R: list, C: list, V: list, rhs: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Viscous rows ``-lap(u) * hx*hy`` of one velocity family (Shortley-Weller).

        Returns the interpolation ghosts it determines (rows beyond the window's
        sides, stagnant nodes across a wall) as (padded flat index, row of the
        fluid node, factor): ghost = factor * u_P.
        """
        S = self.solid
        NX, NY = idx.shape
        ii, jj = np.nonzero(idx >= 0)
        row = idx[ii, jj]
        n = len(row)
        P = self._pos(fam, ii, jj)
        phiP = S.phi(P)
        normal_axis = 0 if fam == "u" else 1
        g_pad, g_row, g_fac = [], [], []
        diag = np.zeros(n)
        scale = self.hx * self.hy
        for axis in (0, 1):
            h = self.hx if axis == 0 else self.hy
            kinds, thetas, cols, vals = [], [], [], []
            for step in (-1, +1):
                qi, qj = (ii + step, jj) if axis == 0 else (ii, jj + step)
                Q = P.copy()
                Q[:, axis] += step * h
                kind = np.full(n, _DIRICHLET)
                theta = np.ones(n)
                col = np.full(n, -1)
                val = np.zeros(n)
                lim = NX if axis == 0 else NY
                qa = qi if axis == 0 else qj
                beyond = (qa < 0) | (qa >= lim)
                inside = ~beyond
                # neighbour beyond the window
                if beyond.any():
                    b = np.flatnonzero(beyond)
                    if axis == normal_axis:
                        # only outlet face nodes have their normal neighbour outside
                        kind[b] = _NEUMANN
                    else:
                        side = ("left" if step < 0 else "right") if axis == 0 else (
                            "bottom" if step < 0 else "top")
                        s = P[b, 1 - axis]
                        outl = _in_stretches(s, [o for o in self.flow.outlets if o.side == side])
                        kind[b[outl]] = _NEUMANN
                        d = b[~outl]
                        t = S.first_crossing(P[d], Q[d], 0.5, phiP[d])
                        theta[d] = np.minimum(t, 0.5)
                        gi, gj = self._pad_index(fam, qi[b], qj[b])
                        fac = np.where(outl, 1.0, -(1 - np.maximum(theta[b], _THETA_GHOST))
                                       / np.maximum(theta[b], _THETA_GHOST))
                        g_pad.append(self._pad_flat(fam, gi, gj))
                        g_row.append(np.flatnonzero(beyond))
                        g_fac.append(fac)
                if inside.any():
                    d = np.flatnonzero(inside)
                    t = S.first_crossing(P[d], Q[d], 1.0, phiP[d])
                    cross = t < 1.0
                    qidx = idx[qi[d], qj[d]]
                    # node beyond a surface: no-slip at the surface
                    dc = d[cross]
                    theta[dc] = t[cross]
                    # interpolation ghost for a stagnant fluid node across a wall: the
                    # linear extension of this side's field through the surface (solid
                    # and closed nodes get theirs from _extend)
                    q_i, q_j = qi[d], qj[d]
                    lim_n = NX - 1 if fam == "u" else NY - 1
                    qn = q_i if fam == "u" else q_j
                    ok = (idx[q_i, q_j] < 0) & (qn > 0) & (qn < lim_n) & cross
                    ok &= ~near[q_i, q_j] & (S.phi(Q[d]) > 0)
                    th = np.maximum(np.where(cross, t, 1.0), _THETA_GHOST)
                    gi, gj = self._pad_index(fam, q_i[ok], q_j[ok])
                    g_pad.append(self._pad_flat(fam, gi, gj))
                    g_row.append(d[ok])
                    g_fac.append((-(1 - th) / th)[ok])
                    # regular neighbour: unknown or prescribed
                    dr = d[~cross]
                    qr = qidx[~cross]
                    unk = qr >= 0
                    kind[dr[unk]] = _COUPLE
                    col[dr[unk]] = qr[unk]
                    val[dr[~unk]] = known[qi[dr[~unk]], qj[dr[~unk]]]
                kinds.append(kind)
                thetas.append(np.maximum(theta, _THETA_MIN))
                cols.append(col)
                vals.append(val)
            # Shortley-Weller second difference along this axis
            tm, tp = thetas
            nm, np_ = kinds[0] == _NEUMANN, kinds[1] == _NEUMANN
            tm = np.where(nm, 1.0, tm)
            tp = np.where(np_, 1.0, tp)
            cm = 2.0 / (h * h * tm * (tm + tp)) * scale
            cp = 2.0 / (h * h * tp * (tm + tp)) * scale
            cP = 2.0 / (h * h * tm * tp) * scale
            both_neumann = nm & np_
            cm[both_neumann] = cp[both_neumann] = cP[both_neumann] = 0.0
            diag += cP
            for kind, coef, col, val in ((kinds[0], cm, cols[0], vals[0]),
                                         (kinds[1], cp, cols[1], vals[1])):
                neu = kind == _NEUMANN
                diag[neu] -= coef[neu]  # ghost = u_P
                cpl = kind == _COUPLE
                R.append(row[cpl])
                C.append(col[cpl])
                V.append(-coef[cpl])
                dir_ = kind == _DIRICHLET
                np.add.at(rhs, row[dir_], coef[dir_] * val[dir_])
        R.append(row)
        C.append(row)
        V.append(diag)
        if g_pad:
            return (np.concatenate(g_pad), row[np.concatenate(g_row)], np.concatenate(g_fac))
        return (np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp), np.zeros(0))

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
