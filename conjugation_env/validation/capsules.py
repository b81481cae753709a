"""Exact areas of the project's cells: capsules clipped by a box, and overlaps of two capsules.

A cell is a capsule (a rounded rod): the points within ``w`` (its half-width) of
its axis segment ``p``-``q``.  Its boundary, counter-clockwise, is four pieces:
the straight edge from ``p - w n`` to ``q - w n``, the half circle around ``q``,
the straight edge from ``q + w n`` to ``p + w n`` and the half circle around
``p`` (``n`` the left normal of the axis from ``p`` to ``q``).

Areas follow from Green's theorem, ``area = 1/2 * integral of (x dy - y dx)``
around the boundary: the boundary of the intersection of two convex shapes A
and B is the part of A's boundary inside B and the part of B's boundary inside
A.  Each boundary piece (a segment or a half circle) is cut at every point where
it meets a supporting line or circle of the other shape (every true crossing is
among them; the others only cut it finer), each sub-piece is kept when its
midpoint lies inside the other shape, and the kept sub-pieces' integrals are
summed in closed form.  Where both boundaries run together (two cells in one
line, a cell along a box edge), a tie rule (:func:`_inside_capsule`) counts the
shared stretch once when the shapes lie on the same side of it and never when
they only touch.  The result is exact up to floating-point rounding (no polygon
or grid approximation); coordinates are taken relative to a point of each pair,
and no trigonometric function is evaluated (points on circles are unit vectors).
Everything is vectorised over cells or pairs of cells: no Python loop per cell.

* :func:`capsule_box_areas`: the area of each capsule inside an axis-aligned box;
* :func:`capsule_pair_areas`: the overlap area of each pair of capsules;
* :func:`segment_distances`: the distance between pairs of segments (which pairs
  of capsules can overlap, and how deep a cell reaches into a wall);

Areas are in lattice units squared.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..sim.params import rod_area

__all__ = ["capsule_box_areas", "capsule_pair_areas", "segment_distances", "EPS"]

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
    x0, y0, x1, y1 = box
    lo, hi = np.minimum(p, q) - w, np.maximum(p, q) + w
    out = np.zeros(len(p))
    whole = (lo[:, 0] >= x0) & (hi[:, 0] <= x1) & (lo[:, 1] >= y0) & (hi[:, 1] <= y1)
    out[whole] = rod_area(w, np.linalg.norm(q[whole] - p[whole], axis=1) + 2.0 * w)
    cut = ~whole & (hi[:, 0] > x0) & (lo[:, 0] < x1) & (hi[:, 1] > y0) & (lo[:, 1] < y1)
    if not cut.any():
        return out
    o = 0.5 * (p[cut] + q[cut])
    pc, qc = p[cut] - o, q[cut] - o
    m = len(pc)
    bx0, by0, bx1, by1 = x0 - o[:, 0], y0 - o[:, 1], x1 - o[:, 0], y1 - o[:, 1]
    shape = (m, 1, 1)

    def inside_box(x: np.ndarray, y: np.ndarray, nx: np.ndarray, ny: np.ndarray
                   ) -> np.ndarray:
        x, y = x + EPS * nx, y + EPS * ny  # the capsule's pieces: _inside_capsule's tie rule
        return ((x >= bx0.reshape(shape)) & (x <= bx1.reshape(shape))
                & (y >= by0.reshape(shape)) & (y <= by1.reshape(shape)))

    ex, ey = np.broadcast_to([1.0, 0.0], (m, 2)), np.broadcast_to([0.0, 1.0], (m, 2))
    box_cut = _Cutter(np.stack([ex, ex, ey, ey], axis=1), np.stack([bx0, bx1, by0, by1], axis=1),
                      np.zeros((m, 0, 2)), inside_box)
    area = _capsule_boundary_inside(pc, qc, w, box_cut)
    corners = np.stack([np.stack([bx0, by0], 1), np.stack([bx1, by0], 1),
                        np.stack([bx1, by1], 1), np.stack([bx0, by1], 1)], axis=1)
    edges = np.roll(corners, -1, axis=1) - corners
    cell = _capsule_cutter(pc, qc, w, np.ones(m, dtype=bool))
    area += _segments_inside(corners, edges, _segment_cuts(corners, edges, cell, w),
                             cell.inside)
    out[cut] = np.maximum(area, 0.0)
    return out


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
