"""Exact capsule areas (conjugation_env.validation.capsules): known overlaps of two cells,
clipped cells, ties on shared boundaries, and agreement with a fine rotated grid."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conjugation_env.sim.params import rod_area
from conjugation_env.validation.capsules import (
    capsule_box_areas,
    capsule_pair_areas,
    segment_distances,
)

W = 5.0
H = 5.0  # half-length of the axis: a cell 20 long


def lens(s: float, r: float = W) -> float:
    """Area shared by two discs of radius r whose centres are s apart."""
    if s >= 2 * r:
        return 0.0
    return 2 * r * r * math.acos(s / (2 * r)) - 0.5 * s * math.sqrt(4 * r * r - s * s)


def pair(pa, qa, pb, qb) -> float:
    return float(capsule_pair_areas(np.array([pa]), np.array([qa]), np.array([pb]),
                                    np.array([qb]), W)[0])


def raster(shapes, box=None, h=0.02, angle=0.37):
    """Area (grid count) of the intersection of capsules (p, q), and of box if given,
    on a grid turned by ``angle`` (no edge runs along the grid)."""
    pts = np.array([c for s in shapes for c in s])
    lo, hi = pts.min(0) - W - 1, pts.max(0) + W + 1
    span = float(np.max(hi - lo)) * 1.5
    c0 = 0.5 * (lo + hi)
    g = np.arange(-span / 2, span / 2, h) + h / 2
    u, v = np.meshgrid(g, g, indexing="ij")
    x = c0[0] + u * math.cos(angle) - v * math.sin(angle)
    y = c0[1] + u * math.sin(angle) + v * math.cos(angle)
    inside = np.ones_like(x, dtype=bool)
    for p, q in shapes:
        p, q = np.asarray(p, float), np.asarray(q, float)
        d = q - p
        t = np.clip(((x - p[0]) * d[0] + (y - p[1]) * d[1]) / (d @ d), 0, 1)
        inside &= (x - p[0] - t * d[0]) ** 2 + (y - p[1] - t * d[1]) ** 2 <= W * W
    if box is not None:
        inside &= (x >= box[0]) & (x <= box[2]) & (y >= box[1]) & (y <= box[3])
    return inside.sum() * h * h


@pytest.mark.parametrize("s", [0.05, 0.1, 1.0, 5.0, 9.9])
def test_side_by_side_cells_share_a_strip_and_a_lens(s):
    got = pair((-H, 0), (H, 0), (-H, s), (H, s))
    assert got == pytest.approx((2 * W - s) * 2 * H + lens(s), rel=1e-12)


@pytest.mark.parametrize("shift", [1.0, 9.0, 10.5, 15.0, 19.9])
def test_cells_in_one_line_overlap_as_a_shorter_capsule_or_a_lens(shift):
    """Both straight edges run together: the tie rule counts them once."""
    got = pair((-H, 0), (H, 0), (-H + shift, 0), (H + shift, 0))
    if shift < 2 * H:
        expected = 2 * W * (2 * H - shift) + math.pi * W * W
    else:
        expected = lens(shift - 2 * H)
    assert got == pytest.approx(expected, rel=1e-12)


def test_identical_disjoint_and_touching_cells():
    assert pair((0, 0), (10, 0), (0, 0), (10, 0)) == pytest.approx(
        float(rod_area(W, 20.0)), rel=1e-12)
    assert pair((0, 0), (10, 0), (0, 30), (10, 30)) == 0.0
    # touching along their straight edges from outside: no shared area
    assert pair((0, 0), (10, 0), (0, 2 * W), (10, 2 * W)) == pytest.approx(0.0, abs=1e-9)
    # a short cell inside a long one's outline (same axis): its own area
    assert pair((-20, 0), (20, 0), (-2, 0), (2, 0)) == pytest.approx(
        float(rod_area(W, 14.0)), rel=1e-12)


def test_pairs_are_symmetric_and_invariant_under_moves():
    rng = np.random.default_rng(1)
    pa = rng.uniform(-8, 8, (40, 2))
    qa = pa + rng.uniform(-10, 10, (40, 2))
    pb = rng.uniform(-8, 8, (40, 2))
    qb = pb + rng.uniform(-10, 10, (40, 2))
    a = capsule_pair_areas(pa, qa, pb, qb, W)
    np.testing.assert_allclose(capsule_pair_areas(pb, qb, pa, qa, W), a, atol=1e-9)
    np.testing.assert_allclose(capsule_pair_areas(qa, pa, qb, pb, W), a, atol=1e-9)
    c, s = math.cos(1.1), math.sin(1.1)
    turn = np.array([[c, -s], [s, c]])
    moved = [v @ turn.T + [300.0, 75.0] for v in (pa, qa, pb, qb)]
    np.testing.assert_allclose(capsule_pair_areas(*moved, W), a, atol=1e-8)
    assert (a >= 0).all() and (a > 0).sum() > 10


@pytest.mark.parametrize("seed", range(4))
def test_random_pairs_agree_with_a_fine_grid(seed):
    rng = np.random.default_rng(seed)
    centre = rng.uniform(-6, 6, 2)
    angle = rng.uniform(0, 2 * math.pi)
    half = rng.uniform(0.5, 8)
    u = np.array([math.cos(angle), math.sin(angle)]) * half
    a, b = ((-H, 0.0), (H, 0.0)), (tuple(centre - u), tuple(centre + u))
    assert pair(*a, *b) == pytest.approx(raster([a, b]), abs=0.02)


def test_capsules_in_a_box():
    box = (150.0, 42.5, 450.0, 107.5)
    p = np.array([[200.0, 75.0], [145.0, 75.0], [0.0, 75.0], [150.0, 75.0], [300.0, 47.5]])
    q = np.array([[210.0, 75.0], [155.0, 75.0], [10.0, 75.0], [160.0, 75.0], [310.0, 47.5]])
    got = capsule_box_areas(p, q, W, box)
    whole = float(rod_area(W, 20.0))
    assert got[0] == pytest.approx(whole, rel=1e-12)            # inside
    assert got[1] == pytest.approx(whole / 2, rel=1e-12)        # cut through its middle
    assert got[2] == 0.0                                        # outside
    # cut at the start of its straight part: the straight part and one half disc
    assert got[3] == pytest.approx(2 * W * 10 + math.pi * W * W / 2, rel=1e-12)
    # lying along the box's bottom edge, its own edge on it (tie rule): all of it
    assert got[4] == pytest.approx(whole, rel=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_clipped_capsules_agree_with_a_fine_grid(seed):
    rng = np.random.default_rng(10 + seed)
    box = (150.0, 42.5, 450.0, 107.5)
    centre = np.array([rng.uniform(140, 160), rng.uniform(38, 47)])
    angle = rng.uniform(0, 2 * math.pi)
    u = np.array([math.cos(angle), math.sin(angle)]) * rng.uniform(1, 7)
    p, q = centre - u, centre + u
    got = float(capsule_box_areas(p[None], q[None], W, box)[0])
    assert got == pytest.approx(raster([(p, q)], box=box), abs=0.02)


def test_segment_distances():
    d = segment_distances(np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]),
                          np.array([[10.0, 0.0], [10.0, 0.0], [10.0, 0.0], [10.0, 0.0]]),
                          np.array([[0.0, 3.0], [5.0, -5.0], [13.0, 4.0], [5.0, 2.0]]),
                          np.array([[10.0, 3.0], [5.0, 5.0], [20.0, 4.0], [5.0, 2.0]]))
    np.testing.assert_allclose(d, [3.0, 0.0, 5.0, 2.0], atol=1e-12)


def test_round_cells_are_discs():
    """A cell round at birth (length 2 w: p = q) is a disc."""
    for s in (0.5, 4.0, 9.0):
        assert pair((0, 0), (0, 0), (s, 0), (s, 0)) == pytest.approx(lens(s), rel=1e-12)
    # a disc on the end of a rod, on its axis: the lens of the rod's end circle and the disc
    assert pair((0, 0), (0, 0), (6, 0), (16, 0)) == pytest.approx(lens(6), rel=1e-12)
    half = capsule_box_areas(np.array([[150.0, 75.0]]), np.array([[150.0, 75.0]]), W,
                             (150.0, 42.5, 450.0, 107.5))
    assert half[0] == pytest.approx(math.pi * W * W / 2, rel=1e-12)
