"""Tests of the steady Stokes flow solver (:mod:`conjugation_env.sim.flow`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conjugation_env.sim import scene_from_mapping
from conjugation_env.sim.flow import CACHE_ENV, FlowField
from conjugation_env.sim.scene import Scene


def flow_scene(width: float, height: float, inlets: list, outlets: list, *,
               walls: list | None = None, obstacles: list | None = None) -> Scene:
    """A scene with the flow effect, one empty population and the given geometry."""
    return scene_from_mapping({
        "name": "flowtest", "effects": ["flow"],
        "domain": {"width": width, "height": height},
        "walls": walls or [], "obstacles": obstacles or [],
        "populations": [{"role": "recipient", "count": 0, "region": [0, 0, width, height]}],
        "flow": {"inlets": inlets, "outlets": outlets}})


def channel(length: float = 200, height: float = 60, h0: float = 10, h1: float = 50,
            r: float = 1.0) -> Scene:
    """Straight channel between walls along y = h0 and y = h1 (radius r), left -> right.

    The fluid channel is [h0 + r, h1 - r]; the space beyond the walls is a
    closed stagnant pocket.
    """
    span = {"from": h0, "to": h1}
    return flow_scene(length, height, [{"side": "left", **span}], [{"side": "right", **span}],
                      walls=[{"a": [-5, h0], "b": [length + 5, h0], "radius": r},
                             {"a": [-5, h1], "b": [length + 5, h1], "radius": r}])


def traps(length: float = 300, y0: float = 120, y1: float = 180, height: float = 185,
          cavities: tuple = ((90, 210),), r: float = 1.0) -> Scene:
    """Main channel [y0, y1] along x with square side traps (x ranges) open to it below."""
    pts: list = [[-5, y0]]
    for a, b in cavities:
        pts += [[a, y0], [a, 0], [b, 0], [b, y0]]
    pts += [[length + 5, y0]]
    span = {"from": y0, "to": y1}
    return flow_scene(length, height, [{"side": "left", **span}], [{"side": "right", **span}],
                      walls=[{"points": pts, "radius": r},
                             {"a": [-5, y1], "b": [length + 5, y1], "radius": r}])


COLUMNS = [{"center": [80, 28], "radius": 7}, {"center": [80, 52], "radius": 7},
           {"center": [140, 40], "radius": 9}, {"center": [200, 30], "radius": 6}]


def columns() -> Scene:
    """A pipe (walls along y = 10 and 70, radius 2) with four disconnected round columns."""
    return flow_scene(300, 80, [{"side": "left", "from": 10, "to": 70}],
                      [{"side": "right", "from": 10, "to": 70}],
                      walls=[{"a": [-5, 10], "b": [305, 10], "radius": 2},
                             {"a": [-5, 70], "b": [305, 70], "radius": 2}],
                      obstacles=COLUMNS)


def parabola(s: np.ndarray, a: float, b: float) -> np.ndarray:
    """Poiseuille profile across [a, b] with mean speed 1."""
    return 6.0 * (s - a) * (b - s) / (b - a) ** 2


@pytest.fixture(autouse=True)
def _fresh_cache(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(CACHE_ENV, raising=False)
    FlowField.clear_cache()


# --------------------------------------------------------------------------
def test_poiseuille_profile_converges_at_second_order() -> None:
    """Fully developed channel flow against the analytic parabola of mean speed 1.

    The channel's edges are the walls' surfaces, y = 11 and 49, which fall at
    different fractions of a cell at each spacing (0.3, 0.1, 0.7).

    * Grid nodes: the Shortley-Weller stencil puts the no-slip value at the
      true surface and is exact for quadratics, so the discrete solution at
      mid-length is the analytic parabola to round-off (a staircase wall
      would give an O(h) error here).
    * ``velocity()`` between the nodes (what the simulator sees), including
      the near-wall band: bilinear interpolation with ghost values beyond
      the wall.  Measured max errors 2.60e-2, 6.49e-3, 1.62e-3 at spacings
      5, 2.5, 1.25: observed order 2.00 (asserted >= 1.8).
    """
    sc = channel()
    a, b = 11.0, 49.0
    ys = np.linspace(a, b, 153)
    xy = np.stack([np.full_like(ys, 100.0), ys], axis=1)
    errors = []
    for h in (5.0, 2.5, 1.25):
        f = FlowField.solve(sc, h)
        vel = f.velocity(xy)
        errors.append(np.abs(vel[:, 0] - parabola(ys, a, b)).max())
        assert np.abs(vel[:, 1]).max() < 1e-10
        i = f.nx // 2
        inside = (f.y > a) & (f.y < b)
        nodal = f.u_faces[i][inside] - parabola(f.y[inside], a, b)
        assert np.abs(nodal).max() < 1e-10
        assert np.abs(f.v_faces[i]).max() < 1e-10
    errors = np.array(errors)
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all(np.diff(errors) < 0), errors
    assert np.all(orders >= 1.8), (errors, orders)
    assert errors[-1] < 2e-3


@pytest.mark.parametrize("direction", ["left_to_right", "right_to_left", "bottom_to_top",
                                       "top_to_bottom"])
def test_poiseuille_any_side(direction: str) -> None:
    """Inlets and outlets work on every side: the profile is the parabola, pointing inward."""
    src, dst = direction.split("_to_")
    span = {"from": 10, "to": 50}
    if src in ("left", "right"):
        walls = [{"a": [-5, 10], "b": [125, 10]}, {"a": [-5, 50], "b": [125, 50]}]
        sc = flow_scene(120, 60, [{"side": src, **span}], [{"side": dst, **span}], walls=walls)
    else:
        walls = [{"a": [10, -5], "b": [10, 125]}, {"a": [50, -5], "b": [50, 125]}]
        sc = flow_scene(60, 120, [{"side": src, **span}], [{"side": dst, **span}], walls=walls)
    f = FlowField.solve(sc, 2.5)
    s = np.linspace(11, 49, 39)
    sign = 1.0 if src in ("left", "bottom") else -1.0
    if src in ("left", "right"):
        vel = f.velocity(np.stack([np.full_like(s, 60.0), s], axis=1))
        along, across = vel[:, 0], vel[:, 1]
    else:
        vel = f.velocity(np.stack([s, np.full_like(s, 60.0)], axis=1))
        along, across = vel[:, 1], vel[:, 0]
    np.testing.assert_allclose(along, sign * parabola(s, 11, 49), atol=0.01)
    assert np.abs(across).max() < 1e-10
    assert f.inflow(sc.flow.inlets[0]) == pytest.approx(38.0, rel=0.01)
    assert f.inflow(sc.flow.inlets[0]) == pytest.approx(-f.inflow(sc.flow.outlets[0]),
                                                        rel=1e-10)


# --------------------------------------------------------------------------
@pytest.mark.parametrize("make", [columns, traps], ids=["columns", "traps"])
def test_mass_conservation(make) -> None:
    """Zero discrete divergence; the same flux through the inlet, the outlet and every
    cross-section of the channel (columns included); mean inlet speed 1."""
    sc = make()
    f = FlowField.solve(sc, 2.5)
    div = f.divergence()
    assert np.isnan(div[~f.fluid]).all()
    assert np.nanmax(np.abs(div)) < 1e-9 * f.max_speed / f.hx
    q_in = f.inflow(sc.flow.inlets[0])
    q_out = f.inflow(sc.flow.outlets[0])
    assert q_in == pytest.approx(-q_out, rel=1e-10)
    # the inlet's fluid stretch is the channel between the walls' surfaces
    width = (sc.flow.inlets[0].hi - sc.flow.inlets[0].lo) - 2 * sc.walls[0].radius
    assert q_in / width == pytest.approx(1.0, rel=0.01)
    # every vertical cross-section carries the same flux (exact, discrete)
    sections = f.u_faces.sum(axis=1) * f.hy
    np.testing.assert_allclose(sections, q_in, rtol=1e-9)


def test_several_inlets_mean_speed_is_one() -> None:
    """With two inlets of different widths the mean inflow speed over both is 1."""
    sc = flow_scene(100, 60, [{"side": "right", "from": 0, "to": 20},
                              {"side": "right", "from": 30, "to": 60}],
                    ["left", {"side": "top", "from": 10, "to": 30}])
    f = FlowField.solve(sc, 1.0)
    q_in = sum(f.inflow(b) for b in sc.flow.inlets)
    q_out = sum(f.inflow(b) for b in sc.flow.outlets)
    assert q_in / 50.0 == pytest.approx(1.0, rel=0.01)
    assert q_in == pytest.approx(-q_out, rel=1e-10)
    assert f.inflow(sc.flow.outlets[1]) < 0  # fluid also leaves through the top outlet


# --------------------------------------------------------------------------
def test_trap_recirculation_and_linearity() -> None:
    """A square side trap (120 x 120) open to the main channel holds a closed vortex.

    Along the trap's vertical centre line the velocity parallel to the
    channel is downstream near the mouth and upstream near the floor; along
    a horizontal line through the vortex the fluid rises at the upstream wall
    and sinks at the downstream one (clockwise).  The field scales linearly
    with the strength, as the simulator relies on.
    """
    sc = traps()
    f = FlowField.solve(sc, 2.5)
    ys = np.linspace(2, 118, 59)
    u = f.velocity(np.stack([np.full_like(ys, 150.0), ys], axis=1))[:, 0]
    assert u[ys > 100].min() > 0.1  # the channel flow dips into the mouth
    assert u[(ys > 10) & (ys < 40)].max() < -0.005  # return flow along the floor
    assert np.count_nonzero(np.diff(np.sign(u[(ys > 5) & (ys < 115)]))) == 1
    xs = np.linspace(92, 208, 59)
    v = f.velocity(np.stack([xs, np.full_like(xs, 60.0)], axis=1))[:, 1]
    assert v[xs < 110].max() > 0.005 and v[xs > 190].min() < -0.005
    # stream function along the centre line (psi = 0 on the floor): an interior
    # extremum, i.e. closed streamlines around the vortex centre
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (u[1:] + u[:-1]) * np.diff(ys))])
    k = int(np.argmin(psi))
    assert 5 < k < len(ys) - 5 and psi[k] < -0.05

    # linearity: a solve at strength s is s times the unit field...
    s = 3.7
    fs = FlowField.solve(sc, 2.5, mean_inlet_speed=s)
    scale = s * f.max_speed
    np.testing.assert_allclose(fs.u_faces, s * f.u_faces, rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(fs.v_faces, s * f.v_faces, rtol=0, atol=1e-11 * scale)
    rng = np.random.default_rng(1)
    xy = rng.uniform([0, 0], [sc.width, sc.height], size=(2000, 2))
    np.testing.assert_allclose(fs.velocity(xy), f.velocity(xy) * s, rtol=0,
                               atol=1e-11 * scale)
    # ...and the simulator-facing scaling is exact
    assert np.array_equal(f.velocity(xy, s), f.velocity(xy) * s)
    assert np.array_equal(f.velocity(xy, 0.0), np.zeros_like(xy))


# --------------------------------------------------------------------------
def test_four_columns() -> None:
    """Four disconnected columns in a pipe: zero velocity inside, flow goes around."""
    sc = columns()
    f = FlowField.solve(sc, 2.5)
    rng = np.random.default_rng(2)
    for c in COLUMNS:
        cx, cy = c["center"]
        ang = rng.uniform(0, 2 * math.pi, 200)
        # (the solid test interpolates the distance on a raster of spacing / 4:
        # exact for straight walls, within ~0.02 of a curved surface here)
        rad = (c["radius"] - 0.05) * np.sqrt(rng.uniform(0, 1, 200))
        pts = np.stack([cx + rad * np.cos(ang), cy + rad * np.sin(ang)], axis=1)
        assert np.array_equal(f.velocity(pts), np.zeros_like(pts))
        # just outside the column, above and below: fluid passes by, downstream
        beside = np.array([[cx, cy + c["radius"] + 2.0], [cx, cy - c["radius"] - 2.0]])
        assert (f.velocity(beside)[:, 0] > 0.05).all()
        # no flow through the column: nodal face velocities in it are zero
        i = int(round(cx / f.hx))
        inside = np.abs(f.y - cy) < c["radius"] - 0.1
        assert np.array_equal(f.u_faces[i][inside], np.zeros(int(inside.sum())))
    # the flow speeds up in the gaps: faster beside the pair than on the axis far upstream
    gap = f.velocity(np.array([[80.0, 40.0]]))[0, 0]
    assert gap > 1.2 * f.velocity(np.array([[20.0, 40.0]]))[0, 0]
    # closed sides and walls: nothing crosses the window's top and bottom
    assert np.array_equal(f.v_faces[:, 0], np.zeros(f.nx))
    assert np.array_equal(f.v_faces[:, -1], np.zeros(f.nx))
    assert f.max_speed > 1.5


def test_curved_bodies_self_convergence() -> None:
    """Around round columns the solution converges under refinement (Richardson check).

    Differences between successive spacings 2, 1, 0.5 at probe points in the
    fluid: rms 1.94e-2 then 5.38e-3 (observed order 1.85).  Curved surfaces
    are resolved to a fraction of a cell for the tangential velocity but the
    normal velocity uses a staircase, so the order is between 1 and 2 and not
    monotone under refinement; asserted >= 1.
    """
    sc = flow_scene(120, 40, ["left"], ["right"],
                    obstacles=[{"center": [50, 17], "radius": 7.3},
                               {"center": [75, 25], "radius": 5.1}])
    rng = np.random.default_rng(0)
    pts = np.stack([rng.uniform(30, 100, 400), rng.uniform(1, 39, 400)], axis=1)
    pts = pts[(np.hypot(pts[:, 0] - 50, pts[:, 1] - 17) > 8.5)
              & (np.hypot(pts[:, 0] - 75, pts[:, 1] - 25) > 6.5)]
    vel = [FlowField.solve(sc, h).velocity(pts) for h in (2.0, 1.0, 0.5)]
    d1 = np.sqrt(((vel[0] - vel[1]) ** 2).mean())
    d2 = np.sqrt(((vel[1] - vel[2]) ** 2).mean())
    assert math.log2(d1 / d2) >= 1.0, (d1, d2)
    assert d2 < 0.01


# --------------------------------------------------------------------------
def test_velocity_api() -> None:
    """Shapes, zero outside the window, cell-centre accessors for streamplot."""
    sc = channel(length=100, r=2.0)  # fluid between y = 12 and 48
    f = FlowField.solve(sc, 2.5)
    assert f.velocity(np.array([50.0, 30.0])).shape == (2,)
    assert f.velocity(np.zeros((0, 2))).shape == (0, 2)
    out = np.array([[-1.0, 30.0], [101.0, 30.0], [50.0, -0.5], [50.0, 60.5]])
    assert np.array_equal(f.velocity(out), np.zeros((4, 2)))
    # on the inlet: the prescribed parabola (up to interpolation between nodes)
    assert f.velocity(np.array([[0.0, 30.0]]))[0, 0] == pytest.approx(parabola(30.0, 12, 48),
                                                                     abs=0.01)
    assert f.u.shape == f.v.shape == f.solid.shape == (f.ny, f.nx)
    assert f.x.shape == (f.nx,) and f.y.shape == (f.ny,)
    assert f.solid[np.argmin(np.abs(f.y - 10)), 5]  # the wall
    assert not f.fluid[np.argmin(np.abs(f.y - 5)), 5]  # the stagnant pocket beyond it
    assert np.array_equal(f.u[~f.fluid], np.zeros(int((~f.fluid).sum())))
    assert f.max_speed == pytest.approx(1.5, rel=0.01)
    with pytest.raises(ValueError):
        f.u[0, 0] = 1.0  # read-only: the cached field is shared


# --------------------------------------------------------------------------
@pytest.mark.parametrize("spacing", [0, -1.0, float("nan"), float("inf"), True])
def test_bad_spacing_refused(spacing: float) -> None:
    with pytest.raises(ValueError, match="spacing"):
        FlowField.solve(channel(), spacing)
    with pytest.raises(ValueError, match="spacing"):
        FlowField.for_scene(channel(), spacing)


def test_bad_geometry_refused() -> None:
    # the inlet stretch lies entirely inside a thick wall along the left side
    blocked = flow_scene(100, 60, [{"side": "left", "from": 20, "to": 40}], ["right"],
                         walls=[{"a": [0, -5], "b": [0, 65], "radius": 4}])
    with pytest.raises(ValueError, match="inlet .*blocked"):
        FlowField.solve(blocked, 2.5)
    # a column covering the whole inlet
    covered = flow_scene(100, 60, [{"side": "left", "from": 20, "to": 40}], ["right"],
                         obstacles=[{"center": [0, 30], "radius": 15}])
    with pytest.raises(ValueError, match="blocked"):
        FlowField.solve(covered, 2.5)
    # an 8-wide channel at spacing 4: two cells across
    narrow = channel(h0=10, h1=20)
    with pytest.raises(ValueError, match="too coarse"):
        FlowField.solve(narrow, 4.0)
    FlowField.solve(narrow, 1.0)  # fine enough
    # a wall across the channel: the inlet cannot reach the outlet
    dammed = flow_scene(100, 60, [{"side": "left", "from": 10, "to": 50}],
                        [{"side": "right", "from": 10, "to": 50}],
                        walls=[{"a": [-5, 10], "b": [105, 10]}, {"a": [-5, 50], "b": [105, 50]},
                               {"a": [50, 5], "b": [50, 55]}])
    with pytest.raises(ValueError, match="not connected"):
        FlowField.solve(dammed, 2.5)
    # the same with a dam thinner than a cell, between grid nodes: still tight
    thin = flow_scene(100, 60, [{"side": "left", "from": 10, "to": 50}],
                      [{"side": "right", "from": 10, "to": 50}],
                      walls=[{"a": [-5, 10], "b": [105, 10]}, {"a": [-5, 50], "b": [105, 50]},
                             {"a": [52.0, 5], "b": [52.0, 55], "radius": 0.4}])
    with pytest.raises(ValueError, match="not connected"):
        FlowField.solve(thin, 2.5)
    # overlapping inlet and outlet
    with pytest.raises(ValueError, match="overlaps"):
        FlowField.solve(flow_scene(100, 60, [{"side": "left", "from": 0, "to": 40}],
                                   [{"side": "left", "from": 30, "to": 60}]), 2.5)
    # no flow spec at all
    plain = scene_from_mapping({"populations": [
        {"role": "recipient", "count": 0, "region": [0, 0, 10, 10]}]})
    with pytest.raises(ValueError, match="no flow"):
        FlowField.solve(plain, 2.5)


def test_thin_wall_does_not_leak() -> None:
    """A baffle thinner than a cell (0.8 thick at spacing 2.5), lying between the grid
    nodes (cell centres at y = 31.25, 33.75, faces at 30, 32.5), splits the channel:
    no flux crosses it."""
    sc = flow_scene(100, 60, [{"side": "left", "from": 10, "to": 32}],
                    [{"side": "right", "from": 10, "to": 32},
                     {"side": "right", "from": 32, "to": 50}],
                    walls=[{"a": [-5, 10], "b": [105, 10]}, {"a": [-5, 50], "b": [105, 50]},
                           {"a": [-5, 32.0], "b": [105, 32.0], "radius": 0.4}])
    f = FlowField.solve(sc, 2.5)
    assert f.inflow(sc.flow.outlets[0]) == pytest.approx(-f.inflow(sc.flow.inlets[0]),
                                                         rel=1e-10)
    assert f.inflow(sc.flow.outlets[1]) == pytest.approx(0.0, abs=1e-10)
    upper = np.stack([np.linspace(5, 95, 19), np.full(19, 40.0)], axis=1)
    assert np.abs(f.velocity(upper)).max() < 1e-10


# --------------------------------------------------------------------------
def test_memory_cache() -> None:
    sc = channel(length=100)
    a = FlowField.for_scene(sc, 2.5)
    assert FlowField.for_scene(sc, 2.5) is a
    # the key is the geometry: another scene with the same geometry shares the field
    same = flow_scene(100, 60, [{"side": "left", "from": 10, "to": 50}],
                      [{"side": "right", "from": 10, "to": 50}],
                      walls=[{"a": [-5, 10], "b": [105, 10]}, {"a": [-5, 50], "b": [105, 50]}])
    assert FlowField.for_scene(same, 2.5) is a
    assert FlowField.for_scene(sc, 2.0) is not a
    assert FlowField.for_scene(channel(length=100, r=1.5), 2.5) is not a


def test_disk_cache(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    sc = traps(length=200, cavities=((60, 140),))
    a = FlowField.for_scene(sc, 2.5)
    assert a.source == "solved"
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1
    with np.load(files[0], allow_pickle=False) as z:  # numeric arrays only, no pickle
        assert all(z[k].dtype != object for k in z.files)
    assert not list(tmp_path.glob("*.tmp"))  # written atomically

    # a fresh process: nothing in memory; it must load from disk, not solve
    FlowField.clear_cache()

    def refuse(*args, **kw):
        raise AssertionError("solved again instead of loading the disk cache")

    with monkeypatch.context() as m:
        m.setattr(FlowField, "solve", classmethod(refuse))
        b = FlowField.for_scene(sc, 2.5)
    assert b is not a and b.source == "disk"
    for name in ("u_faces", "v_faces", "u", "v", "x", "y", "solid", "fluid"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(a.pressure, b.pressure, equal_nan=True)
    xy = np.random.default_rng(3).uniform([0, 0], [sc.width, sc.height], size=(500, 2))
    assert np.array_equal(a.velocity(xy), b.velocity(xy))
    assert a.max_speed == b.max_speed
    assert FlowField.for_scene(sc, 2.5) is b

    # a corrupt cache file is ignored and rewritten
    files[0].write_bytes(b"not an npz file")
    FlowField.clear_cache()
    c = FlowField.for_scene(sc, 2.5)
    assert c.source == "solved"
    assert np.array_equal(c.u_faces, a.u_faces)
    with np.load(files[0], allow_pickle=False) as z:
        assert np.array_equal(z["u_faces"], a.u_faces)
