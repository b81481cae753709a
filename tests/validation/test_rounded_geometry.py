"""Exact areas of rounded-rectangle cells (conjugation_env.validation.capsules): overlaps
of two cells and cells clipped by a box against closed forms and a fine rotated grid,
ties on shared boundaries (also turned and moved, off the lattice's axes), agreement
with the capsule functions at r = w, the distance of a cell's core to a wall and the
reach of its outline from its axis."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conjugation_env.sim.params import rod_area
from conjugation_env.validation.capsules import (
    capsule_box_areas,
    capsule_pair_areas,
    rounded_box_areas,
    rounded_pair_areas,
    rounded_reach,
    rounded_wall_distances,
    segment_distances,
)

W = 5.0
H = 5.0  # half-length of the axis p-q: a cell 20 long tip to tip
L = 2 * H + 2 * W
ROUNDINGS = [0.5 * W, 0.6 * W, 0.8 * W]
BOX = (150.0, 42.5, 450.0, 107.5)


def frame(p, q):
    """Centre, unit axis and left normal of the cell p-q (along x when p = q)."""
    p, q = np.asarray(p, float), np.asarray(q, float)
    d = q - p
    size = float(np.hypot(*d))
    u = d / size if size > 0 else np.array([1.0, 0.0])
    return 0.5 * (p + q), u, np.array([-u[1], u[0]]), size


def inside_outline(x, y, p, q, r, w=W):
    """Grid points inside the rounded rectangle p-q: within its bounding rectangle
    (tip to tip |q - p| + 2 w, width 2 w) and not in a corner's cut-off square beyond the
    corner circle."""
    c, u, n, size = frame(p, q)
    s = np.abs((x - c[0]) * u[0] + (y - c[1]) * u[1])
    t = np.abs((x - c[0]) * n[0] + (y - c[1]) * n[1])
    a, b = 0.5 * size + w - r, w - r
    corner = (s > a) & (t > b)
    return ((s <= a + r) & (t <= w)
            & ~(corner & ((s - a) ** 2 + (t - b) ** 2 > r * r)))


def raster(first, others, r, box=None, h=0.025, angle=0.37):
    """Area (grid count) of the rounded rectangle ``first`` = (p, q) intersected with
    ``others`` and the box if given, on a grid turned by ``angle`` (no edge along it)
    covering ``first``."""
    c, _, _, size = frame(*first)
    span = 2 * math.hypot(0.5 * size + W, W) + 2 * h
    g = np.arange(-span / 2, span / 2, h) + h / 2
    gu, gv = np.meshgrid(g, g, indexing="ij")
    x = c[0] + gu * math.cos(angle) - gv * math.sin(angle)
    y = c[1] + gu * math.sin(angle) + gv * math.cos(angle)
    inside = inside_outline(x, y, *first, r)
    for p, q in others:
        inside &= inside_outline(x, y, p, q, r)
    if box is not None:
        inside &= (x >= box[0]) & (x <= box[2]) & (y >= box[1]) & (y <= box[3])
    return inside.sum() * h * h


def pair(pa, qa, pb, qb, r) -> float:
    return float(rounded_pair_areas(np.array([pa], float), np.array([qa], float),
                                    np.array([pb], float), np.array([qb], float), W, r)[0])


def turned(angle, *points):
    """Points turned by ``angle`` about the origin and moved to (300, 75): off the axes."""
    c, s = math.cos(angle), math.sin(angle)
    turn = np.array([[c, -s], [s, c]])
    return [np.asarray(v, float) @ turn.T + [300.0, 75.0] for v in points]


def outline_points(p, q, r, k=400, w=W):
    """Points on the outline of the rounded rectangle p-q: its 4 edges and 4 corner arcs."""
    c, u, n, size = frame(p, q)
    a, b = 0.5 * size + w - r, w - r
    s = np.linspace(-1.0, 1.0, k)
    local = [np.stack([a * s, np.full(k, -w)], 1), np.stack([a * s, np.full(k, w)], 1),
             np.stack([np.full(k, a + r), b * s], 1), np.stack([np.full(k, -a - r), b * s], 1)]
    th = np.linspace(0.0, 0.5 * math.pi, k)
    for sa, sb in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
        local.append(np.stack([sa * (a + r * np.cos(th)), sb * (b + r * np.sin(th))], 1))
    local = np.concatenate(local)
    return c + local[:, :1] * u + local[:, 1:] * n


# --------------------------------------------------------------------------
# pairs
# --------------------------------------------------------------------------
def pair_cases(rng):
    """(name, cell b) against cell a = (-H, 0)-(H, 0): flat ends in contact, side by side,
    crossing at angles, a T, one inside the other, a round cell."""
    cases = [("ends", ((-H + 17.0, 0.3), (H + 17.0, 0.3))),       # flat ends overlapping 3
             ("corner", ((-H + 16.5, 7.5), (H + 16.5, 7.5))),      # near the corners
             ("side", ((-H + 4.0, 7.0), (H + 4.0, 7.0))),          # side by side, shifted
             ("tee", ((H + 6.0, -8.0), (H + 6.0, 4.0))),           # across the end
             ("inside", ((-2.0, 0.5), (1.0, 0.5))),                # shorter, within the outline
             ("round", ((8.0, 3.0), (8.0, 3.0)))]                  # p = q: a rounded square
    for i in range(3):
        centre = rng.uniform(-6, 6, 2)
        angle = rng.uniform(0, 2 * math.pi)
        u = np.array([math.cos(angle), math.sin(angle)]) * rng.uniform(0.5, 8)
        cases.append((f"cross{i}", (tuple(centre - u), tuple(centre + u))))
    return cases


@pytest.mark.parametrize("r", ROUNDINGS)
def test_pairs_agree_with_a_fine_grid(r):
    rng = np.random.default_rng(int(r * 10))
    a = ((-H, 0.0), (H, 0.0))
    h = 0.03
    for name, b in pair_cases(rng):
        got = pair(*a, *b, r)
        # the grid's error: seen below 0.3 h here; a corner missed would cost ~1
        assert got == pytest.approx(raster(a, [b], r, h=h), abs=h), name
        assert got > 0, name


@pytest.mark.parametrize("r", ROUNDINGS)
def test_pairs_in_closed_form_also_turned_and_moved(r):
    """Cells in one line overlap as a shorter rounded rectangle (their flat ends in
    contact), side by side as a thinner one; identical cells share their area; a short
    cell (or a round one) within a long one's outline is wholly shared; touching cells
    (flat end to flat end, side to side, corner to corner) share nothing.  Turned to
    many angles and moved, the shared stretches no longer lie on exact numbers."""
    z = np.zeros(2)
    ex, ey = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    pa, qa = -H * ex, H * ex
    corner = np.array([2 * (H + W - r) + math.sqrt(2) * r, 2 * (W - r) + math.sqrt(2) * r])
    cases = []   # (p b, q b, expected)
    for s in (0.5, 3.0, 9.0, L - 2 * r):
        cases.append((pa + s * ex, qa + s * ex, rod_area(W, L - s, r / W)))
    for s in (0.5, 2.0, 2 * (W - r)):
        wp = W - s / 2
        cases.append((pa + s * ey, qa + s * ey, 2 * wp * L - (4 - math.pi) * r * r))
    cases += [(pa, qa, rod_area(W, L, r / W)),                      # identical
              (qa, pa, rod_area(W, L, r / W)),                      # identical, p and q swapped
              (-2.0 * ex, 1.0 * ex, rod_area(W, 13.0, r / W)),     # shorter, same axis
              (z + 2.0 * ex, z + 2.0 * ex, 4 * W * W - (4 - math.pi) * r * r),  # round
              (pa + L * ex, qa + L * ex, 0.0),                      # flat ends touch
              (pa + 2 * W * ey, qa + 2 * W * ey, 0.0),              # sides touch
              (pa + corner, qa + corner, 0.0),                      # corners touch
              (pa + 30 * ey, qa + 30 * ey, 0.0)]                    # apart
    pb = np.array([c[0] for c in cases])
    qb = np.array([c[1] for c in cases])
    expected = np.array([c[2] for c in cases])
    m = len(cases)
    got = rounded_pair_areas(np.tile(pa, (m, 1)), np.tile(qa, (m, 1)), pb, qb, W, r)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)
    # (not the round cell: p = q carries no direction, its square stays along x)
    keep = np.any(pb != qb, axis=1)
    for angle in np.linspace(0.1, 2 * math.pi, 23):
        moved = turned(angle, np.tile(pa, (m, 1)), np.tile(qa, (m, 1)), pb, qb)
        np.testing.assert_allclose(rounded_pair_areas(*moved, W, r)[keep], expected[keep],
                                   atol=1e-8, err_msg=f"turned by {angle}")


def test_pairs_are_symmetric_and_invariant_under_moves():
    rng = np.random.default_rng(1)
    pa = rng.uniform(-8, 8, (60, 2))
    qa = pa + rng.uniform(-10, 10, (60, 2))
    pb = rng.uniform(-8, 8, (60, 2))
    qb = pb + rng.uniform(-10, 10, (60, 2))
    for r in ROUNDINGS:
        a = rounded_pair_areas(pa, qa, pb, qb, W, r)
        np.testing.assert_allclose(rounded_pair_areas(pb, qb, pa, qa, W, r), a, atol=1e-9)
        np.testing.assert_allclose(rounded_pair_areas(qa, pa, qb, pb, W, r), a, atol=1e-9)
        moved = turned(1.1, pa, qa, pb, qb)
        np.testing.assert_allclose(rounded_pair_areas(*moved, W, r), a, atol=1e-8)
        assert (a >= 0).all() and (a > 0).sum() > 20
        # a rounder cell holds more: the overlap is monotone in the corners cut away
        assert (rounded_pair_areas(pa, qa, pb, qb, W, 0.3 * W) >= a - 1e-9).all()


def test_capsules_at_full_rounding():
    """r = w is the capsule: the same areas as capsule_pair_areas / capsule_box_areas.
    (Where a capsule cut lies next to a true crossing the capsule code can be off by
    ~1e-7; the rounded code drops such cuts, hence the 99% at 1e-9.)"""
    rng = np.random.default_rng(2)
    m = 2000
    pa = rng.uniform(-8, 8, (m, 2))
    qa = pa + rng.uniform(-10, 10, (m, 2))
    pb = rng.uniform(-8, 8, (m, 2))
    qb = pb + rng.uniform(-10, 10, (m, 2))
    pb[:100] = qb[:100] = pb[:100, :1] * [1.0, 0.0]   # round cells on a's line
    diff = np.abs(rounded_pair_areas(pa, qa, pb, qb, W, W) - capsule_pair_areas(pa, qa, pb, qb, W))
    assert diff.max() < 1e-6
    assert np.mean(diff < 1e-9) >= 0.99
    p = np.stack([rng.uniform(140, 460, m), rng.uniform(35, 115, m)], 1)
    q = p + rng.uniform(-10, 10, (m, 2))
    np.testing.assert_allclose(rounded_box_areas(p, q, W, W, BOX), capsule_box_areas(p, q, W, BOX),
                               atol=1e-9)
    a, b = np.array([0.0, 20.0]), np.array([400.0, 20.0])
    np.testing.assert_allclose(rounded_wall_distances(p, q, W, W, a, b),
                               segment_distances(p, q, a, b), atol=1e-12)
    assert rounded_reach(W, W) == W


# --------------------------------------------------------------------------
# boxes
# --------------------------------------------------------------------------
@pytest.mark.parametrize("r", ROUNDINGS)
def test_rounded_cells_in_a_box(r):
    p = np.array([[200.0, 75.0], [145.0, 75.0], [0.0, 75.0], [300.0, 47.5], [300.0, 52.5],
                  [150.0, 75.0], [449.0, 75.0]])
    q = np.array([[210.0, 75.0], [155.0, 75.0], [10.0, 75.0], [310.0, 47.5], [310.0, 52.5],
                  [150.0, 75.0], [449.0, 85.0]])
    got = rounded_box_areas(p, q, W, r, BOX)
    whole = rod_area(W, L, r / W)
    assert got[0] == pytest.approx(whole, rel=1e-12)       # inside
    assert got[1] == pytest.approx(whole / 2, rel=1e-12)   # cut through its middle
    assert got[2] == 0.0                                   # outside
    assert got[3] == pytest.approx(whole, rel=1e-12)       # its edge on the box's edge
    assert got[4] == pytest.approx(whole, rel=1e-12)       # inside, 5 from the edge
    # a round cell (a rounded square) cut through its middle; a standing one cut along
    assert got[5] == pytest.approx((4 * W * W - (4 - math.pi) * r * r) / 2, rel=1e-12)
    # a standing cell cut 1 from its axis (within its flat end edges, 2 (w - r) long):
    # half of it and a strip 1 wide along its length
    assert got[6] == pytest.approx(whole / 2 + 1.0 * L, rel=1e-12)
    # the same cells, each alone: rows do not interact
    for i in range(len(p)):
        assert rounded_box_areas(p[i:i + 1], q[i:i + 1], W, r, BOX)[0] == got[i]


@pytest.mark.parametrize("r", ROUNDINGS)
def test_clipped_cells_agree_with_a_fine_grid(r):
    rng = np.random.default_rng(int(100 * r))
    h = 0.025
    for _ in range(3):
        centre = np.array([rng.uniform(146, 156), rng.uniform(39, 48)])  # at the corner
        angle = rng.uniform(0, 2 * math.pi)
        u = np.array([math.cos(angle), math.sin(angle)]) * rng.uniform(0, 7)
        p, q = centre - u, centre + u
        got = float(rounded_box_areas(p[None], q[None], W, r, BOX)[0])
        assert got == pytest.approx(raster((p, q), [], r, box=BOX, h=h), abs=h)
        assert 0 < got < rod_area(W, float(np.hypot(*(q - p))) + 2 * W, r / W)


# --------------------------------------------------------------------------
# walls and reach
# --------------------------------------------------------------------------
def test_wall_distances_by_hand():
    r = 2.0
    a, b = np.array([-100.0, 0.0]), np.array([100.0, 0.0])    # a wall along y = 0
    s45 = math.sqrt(0.5)
    p = np.array([[0.0, 10.0], [0.0, 10.0], [-3.0, 1.0], [0.0, 0.0], [150.0, 4.0]])
    q = np.array([[10.0, 10.0], [10 * s45, 10 + 10 * s45], [3.0, 1.0], [1.0, 0.0], [160.0, 4.0]])
    got = rounded_wall_distances(p, q, W, r, a, b)
    ha, hb = 5.0 + W - r, W - r    # the core's half-length and half-width (axis 10 long)
    expected = [10.0 - hb,                       # parallel: the core's lower edge
                10.0 + 5 * s45 - (ha + hb) * s45,  # tilted 45 degrees: its lowest corner
                0.0,                             # the wall crosses the core
                0.0,                             # the wall crosses the core
                math.hypot(150.0 - ha + 5.0 - 100.0, 4.0 - hb)]  # beyond the wall's end
    np.testing.assert_allclose(got, expected, atol=1e-12)
    # a short wall wholly inside a core; rows broadcast against one wall or one cell
    inner = rounded_wall_distances(p[:1], q[:1], W, r, np.array([4.0, 10.5]),
                                   np.array([6.0, 10.5]))
    assert inner[0] == 0.0
    np.testing.assert_allclose(rounded_wall_distances(p[0], q[0], W, r, np.array([a, a]),
                                                      np.array([b, b])), [10.0 - hb] * 2)


@pytest.mark.parametrize("r", ROUNDINGS)
def test_wall_distances_are_the_outline_gap_plus_r(r):
    """The outline's nearest point to a wall (sampled) lies ``distance - r`` from it."""
    rng = np.random.default_rng(int(r * 7))
    a, b = np.array([-50.0, -3.0]), np.array([60.0, 4.0])
    for _ in range(6):
        centre = rng.uniform(-20, 20, 2) + [0.0, 20.0]
        angle = rng.uniform(0, 2 * math.pi)
        u = np.array([math.cos(angle), math.sin(angle)]) * rng.uniform(0, 6)
        p, q = centre - u, centre + u
        d = float(rounded_wall_distances(p[None], q[None], W, r, a, b)[0])
        pts = outline_points(p, q, r, k=2000)
        gap = segment_distances(pts, pts, a, b).min()
        if d > r:
            assert gap == pytest.approx(d - r, abs=1e-5)


@pytest.mark.parametrize("r", ROUNDINGS + [W])
def test_reach_bounds_the_outline(r):
    rng = np.random.default_rng(3)
    for _ in range(4):
        p = rng.uniform(-5, 5, 2)
        q = p + rng.uniform(-8, 8, 2)
        pts = outline_points(p, q, r, k=4000)
        far = segment_distances(pts, pts, p, q).max()
        assert far <= rounded_reach(W, r) + 1e-12
        assert far == pytest.approx(rounded_reach(W, r), abs=1e-6)   # tight: the corners


def test_corner_radius_must_lie_in_its_range():
    p = np.zeros((1, 2))
    for r in (0.0, -1.0, 1.01 * W):
        with pytest.raises(ValueError):
            rounded_pair_areas(p, p, p, p, W, r)
        with pytest.raises(ValueError):
            rounded_box_areas(p, p, W, r, BOX)
