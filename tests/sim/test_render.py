"""Rendering: RGB frames, the colony PNG, GIF movies, GFP colouring and flow arrows."""

from __future__ import annotations

import sys

import imageio.v3 as iio
import matplotlib
import numpy as np
import pytest

from conjugation_env.sim import DONOR, RECIPIENT, Simulator, load_scene, scene_from_mapping
from conjugation_env.sim.render import (
    MovieWriter,
    draw_colony,
    draw_flow_arrows,
    render_rgb,
    resolve_gfp_scale,
    save_colony_png,
)

from .helpers import make_sim, row_of, scene_mapping

matplotlib.use("Agg")


def _red(img):
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (r > 150) & (g < 90) & (b < 80)


def _yellow(img):
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (r > 200) & (g > 160) & (b < 80)


def _bright_green(img):
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (g > 200) & (r < 120) & (b < 150)


@pytest.fixture(scope="module")
def plain():
    return Simulator(load_scene("plain"), seed=0)


def _program_sim(program="oscillator", **kw):
    """Two donors and a recipient side by side in a 200 x 100 scene with a program."""
    sim = make_sim(["program"], program=program, width=200, height=100, **kw)
    a = sim.add_cell(50, 50, 0.0, DONOR)
    b = sim.add_cell(100, 50, 0.0, DONOR)
    c = sim.add_cell(150, 50, 0.0, RECIPIENT)
    return sim, (a, b, c)


class Shear:
    """A fake flow field: unit-strength velocity (y/100, 0), recording its calls."""

    def __init__(self):
        self.calls = []

    def velocity(self, xy):
        xy = np.asarray(xy, dtype=float)
        self.calls.append(xy.shape)
        return np.column_stack([xy[:, 1] / 100.0, np.zeros(len(xy))])


# --- render_rgb -------------------------------------------------------------------
def test_render_rgb_shape_dtype_and_roles(plain):
    img = render_rgb(plain, 240, 180)
    assert img.shape == (180, 240, 3) and img.dtype == np.uint8
    assert _red(img).sum() > 50 and _yellow(img).sum() > 50  # donors and recipients
    # donors sit left of the recipients in the plain scene
    assert np.nonzero(_red(img))[1].mean() < np.nonzero(_yellow(img))[1].mean()
    # the missing side follows the domain's aspect (600 x 600); odd sizes are exact
    assert render_rgb(plain, 150).shape == (150, 150, 3)
    assert render_rgb(plain, None, 90).shape == (90, 90, 3)
    assert render_rgb(plain, 333, 217).shape == (217, 333, 3)


def test_render_rgb_bounds_huge_frames_and_checks_sizes(plain):
    img = render_rgb(plain, 4000, 4000, max_pixels=200 * 200)
    assert img.shape[0] * img.shape[1] <= 200 * 200 and img.shape[0] == img.shape[1]
    with pytest.raises(ValueError, match="width_px"):
        render_rgb(plain, 3)


def test_label_is_drawn(plain):
    bare = render_rgb(plain, 200)
    labelled = render_rgb(plain, 200, label=True)
    assert not np.array_equal(bare[:20], labelled[:20])  # text in the top strip


# --- GFP --------------------------------------------------------------------------
def test_gfp_is_green_intensity_on_a_fixed_scale_with_role_outline():
    sim, (a, b, c) = _program_sim()
    assert resolve_gfp_scale(sim) == sim.program.display_scale == 75.0
    assert resolve_gfp_scale(sim, 10.0) == 10.0
    with pytest.raises(ValueError, match="gfp_scale"):
        resolve_gfp_scale(sim, 0.0)
    dark = render_rgb(sim, 200)  # all zero: no green fill anywhere
    assert _bright_green(dark).sum() == 0
    assert _red(dark).sum() > 0 and _yellow(dark).sum() > 0  # role outlines
    sim.cells.program[row_of(sim, a), 0] = 75.0  # full scale
    sim.cells.program[row_of(sim, b), 0] = 7.5  # a tenth: dim
    img = render_rgb(sim, 200)
    green = _bright_green(img)
    assert green.sum() > 50
    cols = np.nonzero(green)[1]
    assert cols.min() > 20 and cols.max() < 80  # only the first donor is bright
    # same state, same picture: the scale does not follow the frame's maximum
    sim.cells.program[row_of(sim, a), 0] = 0.0
    img2 = render_rgb(sim, 200)
    assert _bright_green(img2).sum() == 0  # 7.5 stays dim (it would be bright if rescaled)


def test_gfp_scale_falls_back_to_the_frame_maximum():
    from dataclasses import dataclass

    from conjugation_env.sim import Program

    @dataclass(frozen=True)
    class Reporter(Program):
        species: tuple[str, ...] = ("gfp",)

        def rhs(self, state):
            return np.zeros_like(state)

    scene = scene_from_mapping(scene_mapping(["program"], program="oscillator"))
    sim = Simulator(scene, seed=0, program=Reporter())
    assert resolve_gfp_scale(sim) == 1.0  # no cells
    d = sim.add_cell(100, 100, 0.0, DONOR)
    sim.cells.program[row_of(sim, d), 0] = 4.0
    assert resolve_gfp_scale(sim) == 4.0


# --- PNG and movies ---------------------------------------------------------------
def test_colony_png_writes(plain, tmp_path):
    out = save_colony_png(plain, tmp_path / "sub" / "colony.png", flow_arrows=True)
    img = iio.imread(out)
    assert img.ndim == 3 and img.shape[0] > 100
    assert [p.name for p in out.parent.iterdir()] == ["colony.png"]  # no temp left


def test_gif_with_three_frames(tmp_path):
    sim = make_sim(["growth"], width=120, height=80, seed=2)
    sim.add_cell(40, 40, 0.3, DONOR)
    sim.add_cell(80, 40, 1.2, RECIPIENT)
    path = tmp_path / "run.gif"
    with MovieWriter(path, sim, fps=12, width_px=120) as movie:
        shapes = []
        for _ in range(3):
            sim.run(5)  # 1.1 min: the label changes (Pillow merges identical frames)
            shapes.append(movie.add_frame(sim).shape)
        assert not path.exists()  # written only when the block ends
    assert shapes == [(80, 120, 3)] * 3 and movie.frames == 3
    frames = iio.imread(path, index=None)
    assert frames.shape[:3] == (3, 80, 120)
    assert iio.immeta(path)["duration"] == pytest.approx(1000 / 12, abs=10)
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]


def test_movie_is_atomic_and_validates(plain, tmp_path):
    path = tmp_path / "run.gif"
    path.write_bytes(b"old")
    with pytest.raises(RuntimeError, match="boom"), MovieWriter(path, plain,
                                                                width_px=64) as movie:
        movie.add_frame(plain)
        raise RuntimeError("boom")
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]
    with pytest.raises(ValueError, match="no frames"), MovieWriter(tmp_path / "e.gif"):
        pass
    assert not (tmp_path / "e.gif").exists()
    with pytest.raises(ValueError, match="gif"):
        MovieWriter(tmp_path / "x.avi")
    with pytest.raises(ValueError, match="fps"):
        MovieWriter(tmp_path / "x.gif", fps=0)
    with pytest.raises(RuntimeError, match="not open"):
        MovieWriter(tmp_path / "x.gif").add_frame(plain)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]


def test_mp4_without_imageio_ffmpeg_says_so(plain, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    with pytest.raises(ImportError, match="imageio-ffmpeg"), MovieWriter(tmp_path / "a.mp4"):
        pass
    assert list(tmp_path.iterdir()) == []


def test_mp4_writes_when_available(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    sim = make_sim(width=120, height=80)
    sim.add_cell(60, 40, 0.0, DONOR)
    with MovieWriter(tmp_path / "a.mp4", sim, width_px=121) as movie:
        for _ in range(3):
            assert movie.add_frame(sim).shape == (80, 120, 3)  # even sides for yuv420p
    assert (tmp_path / "a.mp4").stat().st_size > 0


# --- flow arrows ------------------------------------------------------------------
def test_flow_arrows_follow_the_field_times_strength():
    from matplotlib.figure import Figure
    from matplotlib.quiver import Quiver

    sim, _ = _program_sim()
    sim.physics.flow_field, sim.physics.flow_strength = Shear(), 3.0
    ax = Figure().add_subplot()
    assert draw_flow_arrows(sim, ax, grid=8)
    assert sim.flow_field.calls == [(8 * 4, 2)]  # 8 x 4 grid on the 200 x 100 domain
    (quiver,) = [c for c in ax.collections if isinstance(c, Quiver)]
    assert np.allclose(quiver.U, 3.0 * quiver.Y / 100.0) and np.allclose(quiver.V, 0.0)
    # through draw_colony and render_rgb
    ax = Figure().add_subplot()
    draw_colony(sim, ax, flow_arrows=True)
    assert any(isinstance(c, Quiver) for c in ax.collections)
    assert not np.array_equal(render_rgb(sim, 160, flow_arrows=True), render_rgb(sim, 160))


def test_flow_arrows_skip_without_a_usable_field(plain):
    from matplotlib.figure import Figure

    ax = Figure().add_subplot()
    assert not draw_flow_arrows(plain, ax)  # no attribute at all
    sim, _ = _program_sim()
    sim.physics.flow_field = None
    assert not draw_flow_arrows(sim, ax)
    sim.physics.flow_field, sim.physics.flow_strength = Shear(), 0.0
    assert not draw_flow_arrows(sim, ax)  # still water: nothing to draw

    class Wrong:
        def velocity(self, xy):
            return np.zeros(3)

    sim.physics.flow_field, sim.physics.flow_strength = Wrong(), 1.0
    with pytest.warns(RuntimeWarning, match="shape"):
        assert not draw_flow_arrows(sim, ax)
    assert len(ax.collections) == 0
    # flow_arrows=False never asks the field
    sim.physics.flow_field = Shear()
    render_rgb(sim, 64)
    assert sim.flow_field.calls == []


# --- timeseries.png ------------------------------------------------------------------
def _series(n=31):
    """A metrics table whose donor and recipient counts are equal (as on ``plain``)."""
    t = np.arange(n, dtype=float)
    grow = 20 * 2 ** (t // 10)
    table = {k: np.linspace(0, 1, n) for k in ("Y", "density", "order_cos", "order_nematic",
                                               "velocity_gradient", "overlap_mean",
                                               "overlap_max")}
    return {"minutes": t, "donor": grow, "recipient": grow.copy(),
            "transconjugant": np.zeros(n), **table}


def test_timeseries_labels_time_axes_and_legends_in_words():
    from conjugation_env.sim.render import timeseries_figure

    fig = timeseries_figure(_series(), "plain, seed 0")
    axes = fig.axes
    assert len(axes) == 6
    assert [ax.get_xlabel() for ax in axes] == ["time (min)"] * 6  # the top row too
    ylabels = [ax.get_ylabel() for ax in axes]
    assert ylabels[0] == "living cells"
    assert "cell area / monitored area" in ylabels[2]  # not a bare "area fraction"
    assert "cell widths" in ylabels[5]
    legends = [t.get_text() for ax in axes if ax.get_legend()
               for t in ax.get_legend().get_texts()]
    assert legends == ["donors", "recipients", "transconjugants", "mean |cos θ|",
                       "nematic ⟨cos 2θ⟩", "mean over contacts", "deepest contact"]
    for raw in ("overlap_max", "overlap_mean", "order_cos", "order_nematic", "donor"):
        assert raw not in legends


def test_timeseries_equal_counts_stay_visible_and_legends_cover_no_data():
    """Donors equal to recipients: the donor line is wider and drawn in another style, so
    it shows on both sides of the recipient line; every legend lies above its panel."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from conjugation_env.sim.render import timeseries_figure

    fig = timeseries_figure(_series())
    donor, recipient, trans = fig.axes[0].get_lines()
    assert np.array_equal(donor.get_ydata(), recipient.get_ydata())
    assert donor.get_linewidth() > recipient.get_linewidth() + 1
    assert len({donor.get_linestyle(), recipient.get_linestyle(), trans.get_linestyle()}) == 3
    FigureCanvasAgg(fig).draw()
    for ax in fig.axes:
        if ax.get_legend() is not None:
            assert ax.get_legend().get_window_extent().y0 >= ax.get_window_extent().y1 - 1


def test_timeseries_png_is_written(tmp_path):
    from conjugation_env.sim.render import save_timeseries_png

    path = save_timeseries_png(_series(), tmp_path / "timeseries.png", "t")
    assert iio.imread(path).shape[:2] == (700, 1200)
    assert not list(tmp_path.glob("*.tmp"))


# --- strain colours ------------------------------------------------------------------
def _two_strains():
    """A donor of strain 0 (left) and a recipient of strain 1 (right), with conjugation."""
    sim = make_sim(["conjugation"], width=200, height=100, populations=[
        {"strain": "a", "role": "donor", "count": 0, "region": [0, 0, 200, 100]},
        {"strain": "b", "role": "recipient", "count": 0, "region": [0, 0, 200, 100]}])
    sim.add_cell(50, 50, 0.0, DONOR, strain=0)
    sim.add_cell(150, 50, 0.0, RECIPIENT, strain=1)
    return sim


def _white(img):
    return (img.astype(int).min(axis=-1) > 220)


def test_strain_colours_fill_by_strain_and_outline_carriers():
    sim = _two_strains()
    roles = render_rgb(sim, 400)
    strains = render_rgb(sim, 400, colours="strain")
    left, right = slice(0, 200), slice(200, 400)
    assert _red(roles[:, left]).sum() > 100 and _yellow(roles[:, right]).sum() > 100
    purple = (strains[..., 0] > 120) & (strains[..., 1] < 90) & (strains[..., 2] > 150)
    assert purple[:, left].sum() > 100 and not _red(strains).any()  # strain 0: purple
    assert _white(strains[:, left]).sum() > 20  # the donor (a carrier) is outlined white
    assert not _white(strains[:, right]).any() and not _white(roles).any()


def test_unknown_colours_mode_is_refused():
    with pytest.raises(ValueError, match=r"colours='rainbow': expected one of 'auto', 'role', "
                                         r"'strain'"):
        render_rgb(_two_strains(), 64, colours="rainbow")
