"""Exact areas of the project's cells: cells clipped by a box, and overlaps of two cells.

A cell is a capsule (a rounded rod): the points within ``w`` (its half-width) of
its axis segment ``p``-``q``.  Its boundary, counter-clockwise, is four pieces:
the straight edge from ``p - w n`` to ``q - w n``, the half circle around ``q``,
the straight edge from ``q + w n`` to ``p + w n`` and the half circle around
``p`` (``n`` the left normal of the axis from ``p`` to ``q``).

A cell may instead be a rounded rectangle: its four corners rounded with a radius
``r`` (``0 < r <= w``; ``r = w`` is the capsule), the points within ``r`` of a
core rectangle centred at ``(p + q) / 2`` with half-length ``a = |q - p| / 2 + w - r``
along the axis (unit ``u``) and half-width ``b = w - r`` across it.  The axis
endpoints keep the capsule convention, so the tip-to-tip length is ``|q - p| + 2 w``
for every ``r`` and the area is ``2 w L - (4 - pi) r^2``
(:func:`~..sim.params.rod_area`).  Its boundary, counter-clockwise, is eight
pieces: the straight edge ``y = -w`` (in the cell's frame ``x u + y n`` about the
centre), the quarter circle around the core corner ``(a, -b)``, the end edge
``x = a + r`` (length ``2 b``, zero for a capsule), the quarter circle around
``(a, b)``, the edge ``y = w``, the quarter circle around ``(-a, b)``, the end edge
``x = -a - r`` and the quarter circle around ``(-a, -b)``.  As the other shape it
offers four supporting lines (``y = +-w``, ``x = +-(a + r)``) and four supporting
circles of radius ``r`` (around the core corners).  A cell with ``p = q`` is a rounded
square whose axis is taken along x (``p``, ``q`` carry no direction then).

The rounded-rectangle code keeps only the cut points that lie on the other shape's
boundary (its edges' stretches of the lines, its quarters of the circles) and takes a
line and a circle, or two circles, within :data:`SNAP` of touching to touch: cells in
one line or side by side, turned off the lattice's axes, then meet where their edges
end, however the rounding falls (the capsule functions keep every cut, as they were).

Areas follow from Green's theorem, ``area = 1/2 * integral of (x dy - y dx)``
around the boundary: the boundary of the intersection of two convex shapes A
and B is the part of A's boundary inside B and the part of B's boundary inside
A.  Each boundary piece (a segment, a half or a quarter circle) is cut at every
point where it meets a supporting line or circle of the other shape (every true
crossing is among them; the others only cut it finer), each sub-piece is kept
when its midpoint lies inside the other shape, and the kept sub-pieces' integrals
are summed in closed form.  Where both boundaries run together (two cells in one
line, a cell along a box edge), a tie rule (:func:`_inside_capsule`,
:func:`_inside_rounded`) counts the shared stretch once when the shapes lie on the
same side of it and never when they only touch.  The result is exact up to
floating-point rounding (no polygon or grid approximation); coordinates are taken
relative to a point of each pair, and no trigonometric function is evaluated
(points on circles are unit vectors).  Everything is vectorised over cells or
pairs of cells: no Python loop per cell.

* :func:`capsule_box_areas`: the area of each capsule inside an axis-aligned box;
* :func:`capsule_pair_areas`: the overlap area of each pair of capsules;
* :func:`segment_distances`: the distance between pairs of segments (which pairs
  of capsules can overlap, and how deep a cell reaches into a wall);
* :func:`rounded_box_areas`, :func:`rounded_pair_areas`: the same areas for
  rounded rectangles (one ``w`` and ``r`` for all cells);
* :func:`rounded_wall_distances`: the distance from each rounded rectangle's core
  rectangle to a segment (a wall): the outline reaches ``r - distance`` beyond it;
* :func:`rounded_reach`: how far a rounded rectangle's outline reaches from its axis
  segment ``p``-``q`` (which pairs can overlap).

Lengths are in lattice units, areas in lattice units squared.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..sim.params import rod_area

__all__ = ["capsule_box_areas", "capsule_pair_areas", "segment_distances", "rounded_box_areas",
           "rounded_pair_areas", "rounded_reach", "rounded_wall_distances", "EPS", "SNAP"]

#: Distance (lattice units) by which the inside tests break ties on a shared boundary.
EPS = 1e-7
#: Inside test of sub-piece midpoints ``(x, y, inward normal x, inward normal y) -> bool``
#: (arrays of one shape, rows: the shapes of the pairs).
Inside = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


class _Cutter(NamedTuple):
    """The other shape of each row: its supporting lines ``x . normals = offsets``
    (normals (m, j, 2), offsets (m, j)), its supporting circles of radius ``w``
    (centres (m, i, 2)) and its inside test."""

    normals: np.ndarray
    offsets: np.ndarray
    centres: np.ndarray
    inside: Inside


def _axes(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Unit axes from ``p`` to ``q`` ((m, 2)); along x for a round cell (``p = q``)."""
    d = q - p
    size = np.linalg.norm(d, axis=1)[:, None]
    return np.where(size > 0, d / np.where(size > 0, size, 1.0), [1.0, 0.0])


def _left(v: np.ndarray) -> np.ndarray:
    """``v`` turned by +90 degrees (last axis: x, y)."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


# --------------------------------------------------------------------------
# where a piece meets the other shape's supporting lines and circles
# --------------------------------------------------------------------------
def _segment_cuts(a: np.ndarray, d: np.ndarray, cut: _Cutter, w: float) -> np.ndarray:
    """Parameters t of the segments ``a + t d`` ((m, k, 2)) on the cutter's lines and
    circles: (m, k, j + 2 i), NaN where a segment's line misses one."""
    an = np.einsum("mkx,mjx->mkj", a, cut.normals)
    dn = np.einsum("mkx,mjx->mkj", d, cut.normals)
    with np.errstate(divide="ignore", invalid="ignore"):
        on_lines = np.where(dn != 0.0, (cut.offsets[:, None, :] - an) / dn, np.nan)
    rel = a[:, :, None, :] - cut.centres[:, None, :, :]           # (m, k, i, 2)
    dd = np.einsum("mkx,mkx->mk", d, d)[..., None]
    dd = np.where(dd > 0, dd, np.nan)  # a zero-length edge (a round cell) has no cuts
    b = np.einsum("mkix,mkx->mki", rel, d)
    c = np.einsum("mkix,mkix->mki", rel, rel) - w * w
    disc = b * b - dd * c
    root = np.sqrt(np.where(disc >= 0.0, disc, np.nan))
    return np.concatenate([on_lines, (-b - root) / dd, (-b + root) / dd], axis=2)


def _arc_cuts(c: np.ndarray, cut: _Cutter, w: float) -> np.ndarray:
    """Unit vectors from the centres ``c`` ((m, k, 2)) of circles of radius ``w`` to
    the points where they meet the cutter's lines and circles: (m, k, 2 (j + i), 2),
    NaN where they miss."""
    k = (cut.offsets[:, None, :] - np.einsum("mkx,mjx->mkj", c, cut.normals)) / w
    cos = np.where(np.abs(k) <= 1.0, k, np.nan)[..., None]
    sin = np.sqrt(1.0 - cos * cos)
    n = cut.normals[:, None, :, :]
    rel = cut.centres[:, None, :, :] - c[:, :, None, :]           # (m, k, i, 2)
    dist = np.linalg.norm(rel, axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = rel / dist
    half = dist / (2.0 * w)
    cos2 = np.where((half <= 1.0) & (dist > 0.0), half, np.nan)
    sin2 = np.sqrt(1.0 - cos2 * cos2)
    return np.concatenate([cos * n - sin * _left(n), cos * n + sin * _left(n),
                           cos2 * rho - sin2 * _left(rho), cos2 * rho + sin2 * _left(rho)],
                          axis=2)


# --------------------------------------------------------------------------
# Green's integrals of the sub-pieces inside the other shape
# --------------------------------------------------------------------------
def _segments_inside(a: np.ndarray, d: np.ndarray, cuts: np.ndarray, inside: Inside
                     ) -> np.ndarray:
    """Sum over the segments ``a + t d`` (t in [0, 1]; (m, k, 2)) of 1/2 (x dy - y dx)
    over their parts inside the other shape; ``cuts``: (m, k, j) parameters (NaN:
    none).  Returns (m,)."""
    m, k = a.shape[:2]
    t = np.fmax(np.fmin(cuts, 1.0), 0.0)  # NaN (no cut) -> 1
    t = np.sort(np.concatenate([np.zeros((m, k, 1)), t, np.ones((m, k, 1))], axis=2), axis=2)
    ax, ay = a[..., 0, None], a[..., 1, None]
    dx, dy = d[..., 0, None], d[..., 1, None]
    x, y = ax + t * dx, ay + t * dy                              # (m, k, j + 2)
    norm = np.hypot(dx, dy)
    norm = np.where(norm > 0, norm, 1.0)  # the zero-length edges of a round cell add nothing
    keep = inside(0.5 * (x[..., 1:] + x[..., :-1]), 0.5 * (y[..., 1:] + y[..., :-1]),
                  -dy / norm, dx / norm)
    g = x[..., :-1] * y[..., 1:] - y[..., :-1] * x[..., 1:]
    return 0.5 * np.where(keep, g, 0.0).sum(axis=(1, 2))


def _arcs_inside(c: np.ndarray, e0: np.ndarray, w: float, cuts: np.ndarray, inside: Inside
                 ) -> np.ndarray:
    """Sum over the half circles (centres ``c`` (m, k, 2), radius ``w``, from the
    direction ``e0`` (m, k, 2) over pi counter-clockwise) of 1/2 (x dy - y dx) over
    their parts inside the other shape; ``cuts``: (m, k, j, 2) unit vectors of the
    cut points (NaN: none).  Returns (m,)."""
    m, k = c.shape[:2]
    n0 = _left(e0)
    rc = np.einsum("mkjx,mkx->mkj", cuts, e0)   # cosine and sine relative to e0
    rs = np.einsum("mkjx,mkx->mkj", cuts, n0)
    off = ~(rs >= 0.0)                          # off this half circle, or no cut: the end
    rc, rs = np.where(off, -1.0, rc), np.where(off, 0.0, rs)
    rc = np.concatenate([np.ones((m, k, 1)), rc, np.full((m, k, 1), -1.0)], axis=2)
    rs = np.concatenate([np.zeros((m, k, 1)), rs, np.zeros((m, k, 1))], axis=2)
    order = np.argsort(-rc, axis=2, kind="stable")  # along the arc: cosine falls
    rc, rs = np.take_along_axis(rc, order, 2), np.take_along_axis(rs, order, 2)
    ux = rc * e0[..., 0, None] + rs * n0[..., 0, None]   # absolute unit vectors
    uy = rc * e0[..., 1, None] + rs * n0[..., 1, None]
    ca, sa, cb, sb = ux[..., :-1], uy[..., :-1], ux[..., 1:], uy[..., 1:]
    step = np.arctan2(np.maximum(ca * sb - sa * cb, 0.0), ca * cb + sa * sb)  # in [0, pi]
    mx, my = ca + cb, sa + sb
    size = np.hypot(mx, my)
    flat = size < 1e-12                          # a whole half circle: its middle is n0
    size = np.where(flat, 1.0, size)
    mx, my = np.where(flat, -sa, mx / size), np.where(flat, ca, my / size)
    cx, cy = c[..., 0, None], c[..., 1, None]
    keep = inside(cx + w * mx, cy + w * my, -mx, -my)
    g = w * step + cx * (sb - sa) - cy * (cb - ca)
    return 0.5 * w * np.where(keep, g, 0.0).sum(axis=(1, 2))


def _inside_capsule(p: np.ndarray, q: np.ndarray, w: float, strict: np.ndarray) -> Inside:
    """The inside test of a piece's sub-pieces against capsules ``p``-``q`` (row m).

    Where ``strict`` (a bool per row), the midpoint must lie inside by more than
    :data:`EPS`; elsewhere the midpoint moved :data:`EPS` toward the piece's own
    inside must lie in the closed capsule.  Applied to A's boundary against B with
    the second rule and B's against A with the first, a stretch where both
    boundaries run together counts once when the shapes lie on the same side of
    it and never when they only touch."""
    px, py = p[:, 0, None, None], p[:, 1, None, None]
    dx, dy = (q[:, 0] - p[:, 0])[:, None, None], (q[:, 1] - p[:, 1])[:, None, None]
    dd = dx * dx + dy * dy
    dd = np.where(dd > 0, dd, 1.0)  # a round cell (p = q): t = 0, the distance to p
    strict = np.asarray(strict, dtype=bool)[:, None, None]
    shift = np.where(strict, 0.0, EPS)
    limit = np.where(strict, (w - EPS) ** 2, w * w)

    def test(x: np.ndarray, y: np.ndarray, nx: np.ndarray, ny: np.ndarray) -> np.ndarray:
        rx, ry = x + shift * nx - px, y + shift * ny - py
        t = np.clip((rx * dx + ry * dy) / dd, 0.0, 1.0)
        ox, oy = rx - t * dx, ry - t * dy
        dist2 = ox * ox + oy * oy
        return (dist2 < limit) | (~strict & (dist2 == limit))
    return test


def _capsule_cutter(p: np.ndarray, q: np.ndarray, w: float, strict: np.ndarray) -> _Cutter:
    """Capsules ``p``-``q`` as the other shape (see :class:`_Cutter`)."""
    u = _axes(p, q)
    n = _left(u)
    pn = (p * n).sum(1)
    return _Cutter(np.stack([n, n], axis=1), np.stack([pn - w, pn + w], axis=1),
                   np.stack([p, q], axis=1), _inside_capsule(p, q, w, strict))


def _capsule_boundary_inside(p: np.ndarray, q: np.ndarray, w: float, cut: _Cutter
                             ) -> np.ndarray:
    """Green's sum (m,) over the boundary of capsules ``p``-``q`` inside the cutter."""
    u = _axes(p, q)
    n = _left(u)
    a = np.stack([p - w * n, q + w * n], axis=1)   # the straight edges
    d = np.stack([q - p, p - q], axis=1)
    c = np.stack([q, p], axis=1)                   # the half circles, from -n and from n
    e0 = np.stack([-n, n], axis=1)
    return (_segments_inside(a, d, _segment_cuts(a, d, cut, w), cut.inside)
            + _arcs_inside(c, e0, w, _arc_cuts(c, cut, w), cut.inside))


# --------------------------------------------------------------------------
# public functions
# --------------------------------------------------------------------------
def capsule_pair_areas(pa: np.ndarray, qa: np.ndarray, pb: np.ndarray, qb: np.ndarray,
                       w: float) -> np.ndarray:
    """Overlap area of capsule ``pa``-``qa`` with capsule ``pb``-``qb`` for each row
    (axis endpoints (m, 2); ``p = q``: a round cell; half-width ``w``).  Exact (see the module
    docstring); 0 for pairs that do not overlap."""
    pa, qa, pb, qb = (np.asarray(v, dtype=float).reshape(-1, 2) for v in (pa, qa, pb, qb))
    m = len(pa)
    if m == 0:
        return np.zeros(0)
    o = 0.5 * (pa + qa)  # a local origin per pair: small coordinates, small rounding
    pa, qa, pb, qb = pa - o, qa - o, pb - o, qb - o
    # one pass over 2 m rows: A's boundary inside B, then B's boundary inside A
    p1, q1 = np.concatenate([pa, pb]), np.concatenate([qa, qb])
    p2, q2 = np.concatenate([pb, pa]), np.concatenate([qb, qa])
    both = _capsule_boundary_inside(p1, q1, w,
                                    _capsule_cutter(p2, q2, w, np.arange(2 * m) >= m))
    return np.maximum(both[:m] + both[m:], 0.0)


def capsule_box_areas(p: np.ndarray, q: np.ndarray, w: float,
                      box: tuple[float, float, float, float]) -> np.ndarray:
    """Area of each capsule ``p``-``q`` ((m, 2) axis endpoints, half-width ``w``)
    inside the axis-aligned ``box = (x0, y0, x1, y1)``.  Exact; capsules wholly
    inside or outside the box cost no geometry."""
    p, q = (np.asarray(v, dtype=float).reshape(-1, 2) for v in (p, q))
    whole, cut = _against_box(np.minimum(p, q) - w, np.maximum(p, q) + w, box)
    out = np.zeros(len(p))
    out[whole] = rod_area(w, np.linalg.norm(q[whole] - p[whole], axis=1) + 2.0 * w)
    if not cut.any():
        return out
    o = 0.5 * (p[cut] + q[cut])
    pc, qc = p[cut] - o, q[cut] - o
    m = len(pc)
    b = _local_box(box, o)
    ex, ey = np.broadcast_to([1.0, 0.0], (m, 2)), np.broadcast_to([0.0, 1.0], (m, 2))
    box_cut = _Cutter(np.stack([ex, ex, ey, ey], axis=1),
                      np.stack([b.x0, b.x1, b.y0, b.y1], axis=1), np.zeros((m, 0, 2)),
                      b.inside)
    area = _capsule_boundary_inside(pc, qc, w, box_cut)
    cell = _capsule_cutter(pc, qc, w, np.ones(m, dtype=bool))
    area += _segments_inside(b.corners, b.edges, _segment_cuts(b.corners, b.edges, cell, w),
                             cell.inside)
    out[cut] = np.maximum(area, 0.0)
    return out


def _against_box(lo: np.ndarray, hi: np.ndarray, box: tuple[float, float, float, float]
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``(whole, cut)``: which bounding boxes ``lo``-``hi`` ((m, 2)) lie wholly inside
    ``box = (x0, y0, x1, y1)`` and which cross its boundary (the rest lie outside)."""
    x0, y0, x1, y1 = box
    whole = (lo[:, 0] >= x0) & (hi[:, 0] <= x1) & (lo[:, 1] >= y0) & (hi[:, 1] <= y1)
    cut = ~whole & (hi[:, 0] > x0) & (lo[:, 0] < x1) & (hi[:, 1] > y0) & (lo[:, 1] < y1)
    return whole, cut


class _Box(NamedTuple):
    """The clipping box seen from each cell's local origin (row m): its sides
    ``x0, y0, x1, y1`` ((m,) each), its corners (m, 4, 2) counter-clockwise from
    ``(x0, y0)`` with the edges from each to the next (m, 4, 2), and the inside test
    of a cell's pieces against it (the midpoint moved :data:`EPS` toward the piece's
    own inside, the tie rule of :func:`_inside_capsule` and :func:`_inside_rounded`)."""

    x0: np.ndarray
    y0: np.ndarray
    x1: np.ndarray
    y1: np.ndarray
    corners: np.ndarray
    edges: np.ndarray
    inside: Inside


def _local_box(box: tuple[float, float, float, float], o: np.ndarray) -> _Box:
    """``box = (x0, y0, x1, y1)`` relative to the origins ``o`` ((m, 2))."""
    x0, y0, x1, y1 = box
    bx0, by0, bx1, by1 = x0 - o[:, 0], y0 - o[:, 1], x1 - o[:, 0], y1 - o[:, 1]
    shape = (len(o), 1, 1)

    def inside(x: np.ndarray, y: np.ndarray, nx: np.ndarray, ny: np.ndarray) -> np.ndarray:
        x, y = x + EPS * nx, y + EPS * ny
        return ((x >= bx0.reshape(shape)) & (x <= bx1.reshape(shape))
                & (y >= by0.reshape(shape)) & (y <= by1.reshape(shape)))

    corners = np.stack([np.stack([bx0, by0], 1), np.stack([bx1, by0], 1),
                        np.stack([bx1, by1], 1), np.stack([bx0, by1], 1)], axis=1)
    return _Box(bx0, by0, bx1, by1, corners, np.roll(corners, -1, axis=1) - corners, inside)


def segment_distances(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray
                      ) -> np.ndarray:
    """Shortest distance between segment ``p1``-``q1`` and segment ``p2``-``q2`` for
    each row ((m, 2) each, or broadcastable), lattice units."""
    p1, q1, p2, q2 = (np.asarray(v, dtype=float) for v in (p1, q1, p2, q2))
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e = (d1 * d1).sum(-1), (d2 * d2).sum(-1)
    b, c, f = (d1 * d2).sum(-1), (d1 * r).sum(-1), (d2 * r).sum(-1)
    den = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(den > 1e-12 * a * e, np.clip((b * f - c * e) / den, 0.0, 1.0), 0.0)
        t = np.where(e > 0, (b * s + f) / e, 0.0)
        t_c = np.clip(t, 0.0, 1.0)  # t clamped (or the second a point): s again for it
        s = np.where((t != t_c) | (e <= 0), np.where(a > 0, np.clip((b * t_c - c) / a, 0.0, 1.0),
                                                     0.0), s)
    gap = p1 + s[..., None] * d1 - (p2 + t_c[..., None] * d2)
    return np.sqrt((gap * gap).sum(-1))


# --------------------------------------------------------------------------
# rounded rectangles (corner radius r <= w; r = w is the capsule)
# --------------------------------------------------------------------------
def _quarter_arcs_inside(c: np.ndarray, e0: np.ndarray, r: float, cuts: np.ndarray,
                         inside: Inside) -> np.ndarray:
    """Sum over the quarter circles (centres ``c`` (m, k, 2), radius ``r``, from the
    direction ``e0`` (m, k, 2) over pi / 2 counter-clockwise) of 1/2 (x dy - y dx) over
    their parts inside the other shape; ``cuts``: (m, k, j, 2) unit vectors of the
    cut points (NaN: none).  Returns (m,) (lattice units squared)."""
    m, k = c.shape[:2]
    n0 = _left(e0)
    rc = np.einsum("mkjx,mkx->mkj", cuts, e0)   # cosine and sine relative to e0
    rs = np.einsum("mkjx,mkx->mkj", cuts, n0)
    off = ~((rc >= 0.0) & (rs >= 0.0))          # off this quarter circle, or no cut: the end
    rc, rs = np.where(off, 0.0, rc), np.where(off, 1.0, rs)
    rc = np.concatenate([np.ones((m, k, 1)), rc, np.zeros((m, k, 1))], axis=2)
    rs = np.concatenate([np.zeros((m, k, 1)), rs, np.ones((m, k, 1))], axis=2)
    # along the arc sin - cos rises (its slope cos + sin > 0 on [0, pi / 2]), and is
    # well conditioned at both ends, unlike the cosine alone
    order = np.argsort(rs - rc, axis=2, kind="stable")
    rc, rs = np.take_along_axis(rc, order, 2), np.take_along_axis(rs, order, 2)
    ux = rc * e0[..., 0, None] + rs * n0[..., 0, None]   # absolute unit vectors
    uy = rc * e0[..., 1, None] + rs * n0[..., 1, None]
    ca, sa, cb, sb = ux[..., :-1], uy[..., :-1], ux[..., 1:], uy[..., 1:]
    step = np.arctan2(np.maximum(ca * sb - sa * cb, 0.0), ca * cb + sa * sb)  # in [0, pi/2]
    mx, my = ca + cb, sa + sb                    # at most pi / 2 apart: |ca + cb| >= sqrt 2
    size = np.sqrt(mx * mx + my * my)
    mx, my = mx / size, my / size
    cx, cy = c[..., 0, None], c[..., 1, None]
    keep = inside(cx + r * mx, cy + r * my, -mx, -my)
    g = r * step + cx * (sb - sa) - cy * (cb - ca)
    return 0.5 * r * np.where(keep, g, 0.0).sum(axis=(1, 2))


class _Frame(NamedTuple):
    """Rounded rectangles in their own frame: centres (m, 2), unit axes ``u`` and left
    normals ``n`` (m, 2), core half-lengths ``a`` (m,) and core half-width ``b``
    (lattice units)."""

    c: np.ndarray
    u: np.ndarray
    n: np.ndarray
    a: np.ndarray
    b: float


def _rounded_frame(p: np.ndarray, q: np.ndarray, w: float, r: float) -> _Frame:
    """The frame of rounded rectangles with axis endpoints ``p``-``q`` ((m, 2), the
    capsule convention), half-width ``w`` and corner radius ``r``."""
    u = _axes(p, q)
    a = 0.5 * np.linalg.norm(q - p, axis=1) + (w - r)
    return _Frame(0.5 * (p + q), u, _left(u), a, w - r)


def _core_corners(f: _Frame) -> np.ndarray:
    """The core rectangles' corners (m, 4, 2), counter-clockwise from ``(a, -b)``:
    ``(a, -b), (a, b), (-a, b), (-a, -b)`` in the frame."""
    au, bn = f.a[:, None] * f.u, f.b * f.n
    return np.stack([f.c + au - bn, f.c + au + bn, f.c - au + bn, f.c - au - bn], axis=1)


def _inside_rounded(f: _Frame, r: float, strict: np.ndarray) -> Inside:
    """The inside test of a piece's sub-pieces against rounded rectangles ``f`` (row m):
    the distance from the midpoint to the core rectangle at most ``r``, with the tie
    rule of :func:`_inside_capsule`.

    Where ``strict`` (a bool per row), the midpoint must lie inside by more than
    :data:`EPS`; elsewhere the midpoint moved :data:`EPS` toward the piece's own
    inside must lie in the closed rounded rectangle.  The test uses the signed
    distance to the outline (core distance minus ``r``, negative inside the core), so
    "inside by more than EPS" holds for any ``r``."""
    cx, cy = f.c[:, 0, None, None], f.c[:, 1, None, None]
    ux, uy = f.u[:, 0, None, None], f.u[:, 1, None, None]
    vx, vy = f.n[:, 0, None, None], f.n[:, 1, None, None]
    half_a, half_b = f.a[:, None, None], f.b
    strict = np.asarray(strict, dtype=bool)[:, None, None]
    shift = np.where(strict, 0.0, EPS)

    def test(x: np.ndarray, y: np.ndarray, nx: np.ndarray, ny: np.ndarray) -> np.ndarray:
        rx, ry = x + shift * nx - cx, y + shift * ny - cy
        da = np.abs(rx * ux + ry * uy) - half_a   # > 0 beyond the core's ends
        db = np.abs(rx * vx + ry * vy) - half_b   # > 0 beyond the core's sides
        oa, ob = np.maximum(da, 0.0), np.maximum(db, 0.0)
        signed = np.sqrt(oa * oa + ob * ob) + np.minimum(np.maximum(da, db), 0.0) - r
        return np.where(strict, signed < -EPS, signed <= 0.0)
    return test


class _Outline(NamedTuple):
    """The other shape of each row, for the rounded-rectangle code: its supporting
    lines ``x . normals = offsets`` (normals (m, j, 2), offsets (m, j)) with the stretch
    ``lo <= x . left(normal) <= hi`` ((m, j)) of each that is its boundary, its
    supporting circles of radius ``r`` (centres (m, i, 2)) with the quarter of each
    that is its boundary (from the direction ``starts`` (m, i, 2) over pi / 2
    counter-clockwise) and its inside test.  Cut points off the boundary (by more than
    :data:`SNAP`) are dropped: next to a true crossing near a corner they would leave
    a sub-piece too short for its midpoint to be tested."""

    normals: np.ndarray
    offsets: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    centres: np.ndarray
    starts: np.ndarray
    inside: Inside


#: Distance (lattice units) within which the rounded-rectangle code takes a line and a
#: circle, or two circles, to touch (one cut point, not two a hair apart), and by which
#: a cut point may lie off the other shape's boundary and still count as on it.  Both
#: shapes' boundaries are cut by the same rule, so the kept pieces still close up.
SNAP = 1e-9


def _on_quarters(x: np.ndarray, cut: _Outline) -> np.ndarray:
    """Whether points ``x`` ((m, k, i, 2), point i on the cutter's circle i) lie on the
    cutter's quarter circles (within :data:`SNAP`)."""
    rel = x - cut.centres[:, None, :, :]
    e0 = cut.starts[:, None, :, :]
    return ((rel * e0).sum(-1) >= -SNAP) & ((rel * _left(e0)).sum(-1) >= -SNAP)


def _on_edges(x: np.ndarray, cut: _Outline) -> np.ndarray:
    """Whether points ``x`` ((m, k, j, 2), point j on the cutter's line j) lie on the
    cutter's straight edges (within :data:`SNAP`)."""
    s = np.einsum("mkjx,mjx->mkj", x, _left(cut.normals))
    return (s >= cut.lo[:, None, :] - SNAP) & (s <= cut.hi[:, None, :] + SNAP)


def _outline_segment_cuts(a: np.ndarray, d: np.ndarray, cut: _Outline, r: float
                          ) -> np.ndarray:
    """Parameters t of the segments ``a + t d`` ((m, k, 2)) where they meet the
    cutter's boundary (its edges and quarter circles of radius ``r``): (m, k, j + 2 i),
    NaN for no cut.  A line within :data:`SNAP` of touching a circle touches it (at
    the foot of the perpendicular); a line parallel to an edge does not cut it."""
    an = np.einsum("mkx,mjx->mkj", a, cut.normals)
    dn = np.einsum("mkx,mjx->mkj", d, cut.normals)
    size = np.hypot(d[..., 0], d[..., 1])[..., None]               # (m, k, 1)
    cross = np.abs(dn) > 1e-12 * size   # not parallel (nor a zero-length edge)
    t_line = np.where(cross, (cut.offsets[:, None, :] - an) / np.where(cross, dn, 1.0), np.nan)
    x = a[:, :, None, :] + t_line[..., None] * d[:, :, None, :]
    t_line = np.where(_on_edges(x, cut), t_line, np.nan)
    rel = a[:, :, None, :] - cut.centres[:, None, :, :]           # (m, k, i, 2)
    dd = (size * size)
    ok = dd > 0
    dd = np.where(ok, dd, 1.0)
    foot = -np.einsum("mkix,mkx->mki", rel, d) / dd               # (m, k, i)
    perp = np.abs(rel[..., 0] * d[:, :, None, 1] - rel[..., 1] * d[:, :, None, 0]) / np.sqrt(dd)
    gap = r - perp                                                # > 0: the line cuts the circle
    half = np.where(np.abs(gap) <= SNAP, 0.0,
                    np.sqrt(np.maximum(gap, 0.0) * (r + perp)) / np.sqrt(dd))
    half = np.where(ok & (gap >= -SNAP), half, np.nan)
    t_circ = np.concatenate([foot - half, foot + half], axis=2)
    x = a[:, :, None, :] + t_circ[..., None] * d[:, :, None, :]
    on = np.concatenate([_on_quarters(x[:, :, :half.shape[2]], cut),
                         _on_quarters(x[:, :, half.shape[2]:], cut)], axis=2)
    return np.concatenate([t_line, np.where(on, t_circ, np.nan)], axis=2)


def _outline_arc_cuts(c: np.ndarray, cut: _Outline, r: float) -> np.ndarray:
    """Unit vectors from the centres ``c`` ((m, k, 2)) of circles of radius ``r`` to
    the points where they meet the cutter's boundary (its edges and quarter circles of
    radius ``r``): (m, k, 2 (j + i), 2), NaN for no cut.  Within :data:`SNAP` of
    touching, a circle touches a line or another circle (one point, twice); circles
    within :data:`SNAP` of each other coincide (no cut)."""
    n = cut.normals[:, None, :, :]
    dist = cut.offsets[:, None, :] - np.einsum("mkx,mjx->mkj", c, cut.normals)  # signed
    gap = r - np.abs(dist)
    cos = np.where(np.abs(gap) <= SNAP, np.sign(dist), np.where(gap > 0, dist / r, np.nan))
    cos = cos[..., None]
    sin = np.sqrt(np.maximum(1.0 - cos * cos, 0.0))
    lines = [cos * n - sin * _left(n), cos * n + sin * _left(n)]
    rel = cut.centres[:, None, :, :] - c[:, :, None, :]           # (m, k, i, 2)
    far = np.hypot(rel[..., 0], rel[..., 1])[..., None]
    gap2 = 2.0 * r - far
    apart = far > SNAP
    rho = rel / np.where(apart, far, 1.0)
    cos2 = np.where(np.abs(gap2) <= SNAP, 1.0, far / (2.0 * r))
    cos2 = np.where(apart & (gap2 >= -SNAP), cos2, np.nan)
    sin2 = np.sqrt(np.maximum(1.0 - cos2 * cos2, 0.0))
    circles = [cos2 * rho - sin2 * _left(rho), cos2 * rho + sin2 * _left(rho)]
    cc = c[:, :, None, :]
    lines = [np.where(_on_edges(cc + r * v, cut)[..., None], v, np.nan) for v in lines]
    circles = [np.where(_on_quarters(cc + r * v, cut)[..., None], v, np.nan)
               for v in circles]
    return np.concatenate(lines + circles, axis=2)


def _rounded_outline(p: np.ndarray, q: np.ndarray, w: float, r: float, strict: np.ndarray
                     ) -> _Outline:
    """Rounded rectangles ``p``-``q`` as the other shape (see :class:`_Outline`): the
    edges ``y = -w, y = w`` (normal ``n``) and ``x = -a - r, x = a + r`` (normal
    ``u``), the quarter circles around the core corners."""
    f = _rounded_frame(p, q, w, r)
    cn, cu = (f.c * f.n).sum(1), (f.c * f.u).sum(1)
    along = np.stack([-cu - f.a, -cu - f.a, cn - f.b, cn - f.b], axis=1)  # x . left(normal)
    span = np.stack([2.0 * f.a, 2.0 * f.a, np.full_like(f.a, 2.0 * f.b),
                     np.full_like(f.a, 2.0 * f.b)], axis=1)
    return _Outline(np.stack([f.n, f.n, f.u, f.u], axis=1),
                    np.stack([cn - w, cn + w, cu - (f.a + r), cu + (f.a + r)], axis=1),
                    along, along + span, _core_corners(f),
                    np.stack([-f.n, f.u, f.n, -f.u], axis=1), _inside_rounded(f, r, strict))


def _rounded_boundary_inside(p: np.ndarray, q: np.ndarray, w: float, r: float,
                             cut: _Outline) -> np.ndarray:
    """Green's sum (m,) over the boundary of rounded rectangles ``p``-``q`` inside the
    cutter (whose circles have radius ``r``)."""
    f = _rounded_frame(p, q, w, r)
    k = _core_corners(f)
    ru, rn = r * f.u, r * f.n
    # the straight edges y = -w, x = a + r, y = w, x = -a - r (counter-clockwise)
    start = np.stack([k[:, 3] - rn, k[:, 0] + ru, k[:, 1] + rn, k[:, 2] - ru], axis=1)
    end = np.stack([k[:, 0] - rn, k[:, 1] + ru, k[:, 2] + rn, k[:, 3] - ru], axis=1)
    d = end - start
    e0 = np.stack([-f.n, f.u, f.n, -f.u], axis=1)  # where each corner's quarter circle starts
    return (_segments_inside(start, d, _outline_segment_cuts(start, d, cut, r), cut.inside)
            + _quarter_arcs_inside(k, e0, r, _outline_arc_cuts(k, cut, r), cut.inside))


def _check_rounding(w: float, r: float) -> None:
    if not 0.0 < r <= w:
        raise ValueError(f"corner radius r must lie in (0, w] = (0, {w}], got {r}")


def rounded_reach(w: float, r: float) -> float:
    """How far (lattice units) the outline of a rounded rectangle of half-width ``w``
    and corner radius ``r`` reaches from its axis segment ``p``-``q``: every outline
    point lies within ``hypot(w - r, w - r) + r`` of it (tight: the corners' diagonal
    points; ``w`` for a capsule).  Two cells can overlap only where their axis
    segments lie within twice this of each other."""
    return math.hypot(w - r, w - r) + r


def rounded_pair_areas(pa: np.ndarray, qa: np.ndarray, pb: np.ndarray, qb: np.ndarray,
                       w: float, r: float) -> np.ndarray:
    """Overlap area (lattice units squared) of rounded rectangle ``pa``-``qa`` with
    rounded rectangle ``pb``-``qb`` for each row (axis endpoints (m, 2) in the capsule
    convention, half-width ``w``, corner radius ``r`` in (0, w], lattice units; ``r =
    w``: :func:`capsule_pair_areas`).  Exact (see the module docstring); 0 for pairs
    that do not overlap."""
    _check_rounding(w, r)
    pa, qa, pb, qb = (np.asarray(v, dtype=float).reshape(-1, 2) for v in (pa, qa, pb, qb))
    m = len(pa)
    if m == 0:
        return np.zeros(0)
    o = 0.5 * (pa + qa)  # a local origin per pair: small coordinates, small rounding
    pa, qa, pb, qb = pa - o, qa - o, pb - o, qb - o
    # one pass over 2 m rows: A's boundary inside B, then B's boundary inside A
    p1, q1 = np.concatenate([pa, pb]), np.concatenate([qa, qb])
    p2, q2 = np.concatenate([pb, pa]), np.concatenate([qb, qa])
    both = _rounded_boundary_inside(p1, q1, w, r,
                                    _rounded_outline(p2, q2, w, r, np.arange(2 * m) >= m))
    return np.maximum(both[:m] + both[m:], 0.0)


def rounded_box_areas(p: np.ndarray, q: np.ndarray, w: float, r: float,
                      box: tuple[float, float, float, float]) -> np.ndarray:
    """Area (lattice units squared) of each rounded rectangle ``p``-``q`` ((m, 2) axis
    endpoints in the capsule convention, half-width ``w``, corner radius ``r`` in
    (0, w], lattice units) inside the axis-aligned ``box = (x0, y0, x1, y1)``.  Exact;
    cells wholly inside (their area from :func:`~..sim.params.rod_area`) or outside
    the box cost no geometry."""
    _check_rounding(w, r)
    p, q = (np.asarray(v, dtype=float).reshape(-1, 2) for v in (p, q))
    f = _rounded_frame(p, q, w, r)
    reach = f.a[:, None] * np.abs(f.u) + f.b * np.abs(f.n) + r  # the bounding boxes
    whole, cut = _against_box(f.c - reach, f.c + reach, box)
    out = np.zeros(len(p))
    out[whole] = rod_area(w, np.linalg.norm(q[whole] - p[whole], axis=1) + 2.0 * w, r / w)
    if not cut.any():
        return out
    o = f.c[cut]
    pc, qc = p[cut] - o, q[cut] - o
    m = len(pc)
    b = _local_box(box, o)
    ex, ey = np.broadcast_to([1.0, 0.0], (m, 2)), np.broadcast_to([0.0, 1.0], (m, 2))
    # the box's edges x = x0, x = x1 (along y) and y = y0, y = y1 (along -x)
    box_cut = _Outline(np.stack([ex, ex, ey, ey], axis=1),
                       np.stack([b.x0, b.x1, b.y0, b.y1], axis=1),
                       np.stack([b.y0, b.y0, -b.x1, -b.x1], axis=1),
                       np.stack([b.y1, b.y1, -b.x0, -b.x0], axis=1),
                       np.zeros((m, 0, 2)), np.zeros((m, 0, 2)), b.inside)
    area = _rounded_boundary_inside(pc, qc, w, r, box_cut)
    cell = _rounded_outline(pc, qc, w, r, np.ones(m, dtype=bool))
    area += _segments_inside(b.corners, b.edges,
                             _outline_segment_cuts(b.corners, b.edges, cell, r), cell.inside)
    out[cut] = np.maximum(area, 0.0)
    return out


def rounded_wall_distances(p: np.ndarray, q: np.ndarray, w: float, r: float,
                           a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Shortest distance (lattice units) from the core rectangle of each rounded
    rectangle ``p``-``q`` (axis endpoints in the capsule convention, half-width ``w``,
    corner radius ``r``) to the segment ``a``-``b``; rows ((..., 2) each) broadcast
    like :func:`segment_distances`.  0 where the segment meets the core (crosses an
    edge or lies inside it).  The outline reaches ``r - distance`` beyond the segment
    (for a wall of radius ``radius_wall``: ``radius_wall + r - distance`` beyond its
    surface); ``r = w`` gives the distance from the axis segment ``p``-``q``."""
    _check_rounding(w, r)
    p, q, a, b = (np.asarray(v, dtype=float) for v in (p, q, a, b))
    d = q - p
    size = np.linalg.norm(d, axis=-1, keepdims=True)
    u = np.where(size > 0, d / np.where(size > 0, size, 1.0), [1.0, 0.0])
    n = _left(u)
    c = 0.5 * (p + q)
    au, bn = (0.5 * size + (w - r)) * u, (w - r) * n
    corners = np.stack([c + au - bn, c + au + bn, c - au + bn, c - au - bn], axis=-2)
    edge = segment_distances(corners, np.roll(corners, -1, axis=-2), a[..., None, :],
                             b[..., None, :]).min(axis=-1)
    rel = a - c  # a segment wholly inside the core crosses no edge: its end a is inside
    inside = ((np.abs((rel * u).sum(-1)) <= 0.5 * size[..., 0] + (w - r))
              & (np.abs((rel * n).sum(-1)) <= w - r))
    return np.where(inside, 0.0, edge)
