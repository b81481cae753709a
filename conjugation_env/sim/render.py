"""Pictures and movies of a colony, and plots of its time series (matplotlib, Agg).

Colours follow the paper: donors red, recipients yellow, transconjugants
green; walls grey; pili as thin blue lines; in multi-strain scenes without
conjugation, cells take their strain colour (``STRAIN_COLOURS``).  ``colours``
picks this explicitly (:data:`COLOUR_MODES`): ``"auto"`` as just said,
``"role"`` always the role colours, ``"strain"`` always the strain colours,
plasmid carriers then outlined in white in scenes with conjugation (so six
strains, donors among them, can be told apart).  In a scene
with an intracellular program, the fill of a cell shows program species 0 as green intensity (the
paper's GFP reporter) and the role colour becomes the outline; plasmid-free
cells are dark grey.  The GFP intensity is relative to a fixed scale so that
frames of a movie are comparable: an explicit ``gfp_scale``, else the
program's ``display_scale`` (the oscillator's: x = 75, its limit-cycle peak),
else the largest level in the picture (a movie latches that at its first
frame with any expression).  Fluid velocity, when the simulator has a flow
field, can be drawn as arrows on a coarse grid.

:func:`render_rgb` draws one frame into an ``(H, W, 3)`` uint8 array (for
``rgb_array`` rendering); :class:`MovieWriter` collects such frames into a GIF
(imageio + Pillow) or MP4 (needs ``imageio-ffmpeg``).  Every file is written
atomically (:func:`~conjugation_env.sim.io.atomic_path`).
"""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..checks import choice
from .io import atomic_path

if TYPE_CHECKING:
    from .simulator import Simulator

__all__ = ["ROLE_COLOURS", "STRAIN_COLOURS", "COLOUR_MODES", "BACKGROUND", "capsule_polygons",
           "rounded_rect_polygons",
           "resolve_gfp_scale", "check_colours", "draw_colony", "draw_flow_arrows", "render_rgb",
           "MovieWriter", "save_colony_png", "save_timeseries_png", "timeseries_figure",
           "TIMESERIES_PANELS"]

ROLE_COLOURS = ("#c0392b", "#f1c40f", "#27ae60")  # donor, recipient, transconjugant
#: Strain colours, by strain index (repeating after ten): the paper's Fig. 4 (purple,
#: yellow, blue, ...), then four of matplotlib's tab10 palette.
STRAIN_COLOURS = ("#8e44ad", "#f1c40f", "#3498db", "#e67e22", "#1abc9c", "#e84393",
                  "#d62728", "#2ca02c", "#8c564b", "#bcbd22")
#: Accepted ``colours`` modes of :func:`draw_colony` and :func:`render_rgb`.
COLOUR_MODES = ("auto", "role", "strain")
#: Outline of a plasmid carrier in strain colours.
CARRIER_EDGE = "#ffffff"
BACKGROUND = "#101418"
WALL_COLOUR = "#9aa0a6"
PILUS_COLOUR = "#3498db"
FLOW_COLOUR = "#7fdbff"
#: Fill of a plasmid carrier with no reporter (GFP level 0) and at full scale.
GFP_DARK = np.array([0.06, 0.10, 0.06])
GFP_BRIGHT = np.array([0.20, 1.00, 0.30])
#: Fill of a plasmid-free cell in a program scene.
NO_PLASMID_FACE = np.array([0.17, 0.18, 0.19])
#: Largest frame :func:`render_rgb` draws (pixels); bigger requests are scaled down.
MAX_PIXELS = 4_000_000
_DPI = 100


def capsule_polygons(xy: np.ndarray, angle: np.ndarray, half_core: np.ndarray,
                     radius: float, arc_points: int = 8) -> np.ndarray:
    """Outlines of rounded rods, shape ``(n, 2*arc_points, 2)``, all at once."""
    t = np.linspace(-np.pi / 2, np.pi / 2, arc_points)
    # cap at +x end then cap at -x end, in the body frame
    cap = np.stack([np.cos(t), np.sin(t)], axis=-1) * radius
    right = cap[None, :, :] + np.stack([half_core, np.zeros_like(half_core)], -1)[:, None, :]
    left = -cap[None, :, :] - np.stack([half_core, np.zeros_like(half_core)], -1)[:, None, :]
    local = np.concatenate([right, left], axis=1)
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    x = local[..., 0] * c - local[..., 1] * s + xy[:, 0:1]
    y = local[..., 0] * s + local[..., 1] * c + xy[:, 1:2]
    return np.stack([x, y], axis=-1)


def rounded_rect_polygons(xy: np.ndarray, angle: np.ndarray, length: np.ndarray,
                          half_width: float, corner: float, arc_points: int = 4
                          ) -> np.ndarray:
    """Outlines of rods of tip-to-tip ``length`` and half-width ``half_width`` whose
    corners are rounded with radius ``corner`` (lattice units; the cells of
    ``end_rounding`` < 1), shape ``(n, 4*arc_points, 2)``, all at once."""
    t = np.linspace(0.0, np.pi / 2, arc_points)
    quarter = np.stack([np.cos(t), np.sin(t)], axis=-1) * corner       # (k, 2)
    hx = 0.5 * np.asarray(length, dtype=float) - corner               # core half-length
    hy = half_width - corner
    parts = []
    for turn, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
        c, s = np.cos(turn * np.pi / 2), np.sin(turn * np.pi / 2)      # quarter ``turn``
        arc = quarter @ np.array([[c, s], [-s, c]])
        parts.append(arc[None, :, :] + np.stack([sx * hx, np.full_like(hx, sy * hy)],
                                                -1)[:, None, :])
    local = np.concatenate(parts, axis=1)
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    x = local[..., 0] * c - local[..., 1] * s + xy[:, 0:1]
    y = local[..., 0] * s + local[..., 1] * c + xy[:, 1:2]
    return np.stack([x, y], axis=-1)


def resolve_gfp_scale(sim: Simulator, scale: float | None = None) -> float:
    """Program species 0 level drawn at full green: ``scale`` if given, else the
    program's ``display_scale``, else the largest level among the carriers (1 if none)."""
    if scale is None:
        scale = getattr(sim.program, "display_scale", None)
    if scale is None:
        carriers = sim.cells.plasmid
        scale = float(sim.cells.program[carriers, 0].max()) if carriers.any() else 0.0
        scale = scale if math.isfinite(scale) and scale > 0 else 1.0
    scale = float(scale)
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"gfp_scale={scale!r}: expected a finite number > 0")
    return scale


def _faces(sim: Simulator, scale: float | None) -> np.ndarray:
    """RGB fills ``(n, 3)`` of a program scene: GFP level of carriers, dark otherwise."""
    cells = sim.cells
    level = np.clip(np.nan_to_num(cells.program[:, 0] / resolve_gfp_scale(sim, scale)), 0.0, 1.0)
    face = GFP_DARK + level[:, None] * (GFP_BRIGHT - GFP_DARK)
    face[~cells.plasmid] = NO_PLASMID_FACE
    return face


def draw_flow_arrows(sim: Simulator, ax, grid: int = 16) -> bool:
    """Quiver of the fluid velocity on a coarse grid (``grid`` arrows along x).

    Drawn only if ``sim`` has a ``flow_field`` (not ``None``) with a method
    ``velocity(xy) -> (n, 2)`` (unit strength); it is multiplied by
    ``sim.flow_strength`` (1 if absent).  Arrows are scaled so the fastest
    spans one grid cell; points of zero velocity draw none.  Returns whether
    arrows were drawn.
    """
    field = getattr(sim, "flow_field", None)
    velocity = getattr(field, "velocity", None)
    if field is None or not callable(velocity):
        return False
    strength = getattr(sim, "flow_strength", None)
    strength = 1.0 if strength is None else float(strength)
    w, h = float(sim.scene.width), float(sim.scene.height)
    nx = max(2, int(grid))
    ny = max(2, round(nx * h / w))
    xs = (np.arange(nx) + 0.5) * (w / nx)
    ys = (np.arange(ny) + 0.5) * (h / ny)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    v = np.asarray(velocity(pts), dtype=float)
    if v.shape != pts.shape:
        warnings.warn(f"flow_field.velocity returned shape {v.shape}, expected {pts.shape}; "
                      "no flow arrows drawn", RuntimeWarning, stacklevel=2)
        return False
    v = np.nan_to_num(v * strength, nan=0.0, posinf=0.0, neginf=0.0)
    speed = np.hypot(v[:, 0], v[:, 1])
    top = float(speed.max()) if len(speed) else 0.0
    moving = speed > 1e-9 * max(top, 1e-300)
    if top <= 0 or not moving.any():
        return False
    spacing = min(w / nx, h / ny)
    ax.quiver(pts[moving, 0], pts[moving, 1], v[moving, 0], v[moving, 1],
              angles="xy", scale_units="xy", scale=top / (0.9 * spacing), color=FLOW_COLOUR,
              alpha=0.7, width=0.004, zorder=4)
    return True


def check_colours(colours: str, name: str = "colours") -> str:
    """``colours`` if it is one of :data:`COLOUR_MODES`, else a ValueError naming
    ``name`` and the modes."""
    return choice(name, colours, COLOUR_MODES)


def _cell_colours(sim: Simulator, colours: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Each cell's colour (role or strain, by ``colours``) and, for strain colours in a
    scene with conjugation, whether it carries the plasmid (else None)."""
    cells, scene = sim.cells, sim.scene
    conjugation = "conjugation" in sim.effects
    by_strain = colours == "strain" or (colours == "auto" and not conjugation
                                        and len(scene.strains) > 1)
    if not by_strain:
        return np.array(ROLE_COLOURS)[cells.role], None
    palette = np.array(STRAIN_COLOURS)
    return palette[cells.strain % len(palette)], (cells.plasmid if conjugation else None)


def draw_colony(sim: Simulator, ax, flow_arrows: bool = False,
                gfp_scale: float | None = None, colours: str = "auto") -> None:
    """Draw the walls, cells and pili of ``sim`` on a matplotlib axis.

    ``flow_arrows``: also draw the fluid velocity (see :func:`draw_flow_arrows`).
    ``gfp_scale``: program species 0 level shown at full green (see :func:`resolve_gfp_scale`).
    ``colours``: ``"auto"``, ``"role"`` or ``"strain"`` (see the module docstring).
    """
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.patches import Circle

    check_colours(colours)
    scene, p, cells = sim.scene, sim.params, sim.cells
    ax.set_facecolor(BACKGROUND)
    if scene.walls:  # walls as the rounded segments the physics sees, in data units
        a = np.array([w.a for w in scene.walls], dtype=float)
        b = np.array([w.b for w in scene.walls], dtype=float)
        d = b - a
        for radius in sorted({w.radius for w in scene.walls}):
            sel = np.array([w.radius == radius for w in scene.walls])
            walls = capsule_polygons(0.5 * (a + b)[sel], np.arctan2(d[sel, 1], d[sel, 0]),
                                     0.5 * np.hypot(d[sel, 0], d[sel, 1]), radius)
            ax.add_collection(PolyCollection(walls, facecolors=WALL_COLOUR,
                                             edgecolors="none"))
    for o in scene.obstacles:
        ax.add_patch(Circle(o.center, o.radius, color=WALL_COLOUR))
    if cells.n:
        xy = sim.world.positions()
        if p.end_rounding < 1.0:  # flat-ended cells, as the physics sees them
            polys = rounded_rect_polygons(xy, sim.world.angles(),
                                          (p.length + cells.elongation).astype(float),
                                          p.width, p.end_rounding * p.width)
        else:
            half = 0.5 * (p.length + cells.elongation) - p.width
            polys = capsule_polygons(xy, sim.world.angles(), half.astype(float), p.width)
        fill, carrier = _cell_colours(sim, colours)
        if sim.program is not None and cells.n_species:  # species 0 as GFP, role as outline
            ax.add_collection(PolyCollection(polys, facecolors=_faces(sim, gfp_scale),
                                             edgecolors=fill, linewidths=0.8))
        elif carrier is not None:  # strain fill, carriers outlined
            ax.add_collection(PolyCollection(
                polys, facecolors=fill, edgecolors=np.where(carrier, CARRIER_EDGE, "#202020"),
                linewidths=np.where(carrier, 1.0, 0.3)))
        else:
            ax.add_collection(PolyCollection(polys, facecolors=fill,
                                             edgecolors="#202020", linewidths=0.3))
        if len(sim.spring_cells):
            rows = sim.row_of_id[sim.spring_cells]
            segs = xy[rows]
            ax.add_collection(LineCollection(segs, colors=PILUS_COLOUR, linewidths=1.2,
                                             zorder=3))
    if flow_arrows:
        draw_flow_arrows(sim, ax)
    ax.set_xlim(0, scene.width)
    ax.set_ylim(0, scene.height)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def _label(sim: Simulator) -> str:
    c = sim.counts()
    return (f"{sim.scene.name}  t={sim.minutes:.0f} min  D={c['donor']} R={c['recipient']} "
            f"T={c['transconjugant']}  Y={sim.Y:.3f}")


def _frame_size(sim: Simulator, width_px: int | None, height_px: int | None,
                max_pixels: int = MAX_PIXELS, even: bool = False) -> tuple[int, int]:
    """Pixel size of a frame: missing sides follow the domain's aspect; at most
    ``max_pixels`` (scaled down, aspect kept); ``even``: both sides even (video)."""
    aspect = float(sim.scene.height) / float(sim.scene.width)
    for name, v in (("width_px", width_px), ("height_px", height_px)):
        if v is not None and (isinstance(v, bool) or int(v) != v or v < 8):
            raise ValueError(f"{name}={v!r}: expected an integer >= 8")
    if width_px is None and height_px is None:
        width_px = 640
    if width_px is None:
        width_px = round(height_px / aspect)
    if height_px is None:
        height_px = round(width_px * aspect)
    w, h = max(8, int(width_px)), max(8, int(height_px))
    if w * h > max_pixels:
        f = math.sqrt(max_pixels / (w * h))
        w, h = max(8, int(w * f)), max(8, int(h * f))
    if even:
        w, h = w - w % 2, h - h % 2
    return w, h


def render_rgb(sim: Simulator, width_px: int | None = 640, height_px: int | None = None, *,
               flow_arrows: bool = False, gfp_scale: float | None = None,
               label: bool | str = False, max_pixels: int = MAX_PIXELS,
               colours: str = "auto") -> np.ndarray:
    """The colony as an ``(H, W, 3)`` uint8 RGB array (e.g. a gym ``rgb_array`` frame).

    ``height_px`` ``None``: from ``width_px`` and the domain's aspect (and vice
    versa).  The domain is fitted inside the frame, letterboxed on the dark
    background.  ``label``: ``True`` writes time and counts in the top-left
    corner, a string writes that.  Frames above ``max_pixels`` pixels are drawn
    smaller (aspect kept), so the returned shape may then be smaller than asked.
    ``colours``: ``"auto"``, ``"role"`` or ``"strain"`` (see the module docstring).
    Uses a private Agg canvas (no pyplot state, nothing left open).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    w, h = _frame_size(sim, width_px, height_px, max_pixels)
    fig = Figure(figsize=(w / _DPI, h / _DPI), dpi=_DPI, facecolor=BACKGROUND)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    draw_colony(sim, ax, flow_arrows=flow_arrows, gfp_scale=gfp_scale, colours=colours)
    for spine in ax.spines.values():
        spine.set_visible(False)
    if label:
        fig.text(0.01, 0.99, _label(sim) if label is True else str(label), color="white",
                 fontsize=max(5.0, min(9.0, w / 80)), ha="left", va="top", family="monospace")
    canvas.draw()
    rgb = np.asarray(canvas.buffer_rgba())[..., :3]
    out = np.empty((h, w, 3), dtype=np.uint8)  # float rounding of the size may cost a pixel
    out[:] = rgb[:1, :1]
    hh, ww = min(h, rgb.shape[0]), min(w, rgb.shape[1])
    out[:hh, :ww] = rgb[:hh, :ww]
    return out


class MovieWriter:
    """Frames of a run, written as a GIF or an MP4 (by the suffix of ``path``).

    Use as a context manager::

        with MovieWriter("run.gif", sim, fps=12) as movie:
            for _ in range(100):
                sim.run(10)
                movie.add_frame(sim)

    Every frame has the same size (``width_px`` x ``height_px``, fixed at the
    start from ``sim``'s domain or the first frame's), is drawn with
    :func:`render_rgb` and kept as uint8.  The GFP colour scale is fixed
    for the whole movie: ``gfp_scale``, else the program's ``display_scale``,
    else the largest level in the first frame that has any.  Frames are passed
    to the encoder as they come (imageio): an MP4 (``imageio-ffmpeg``) streams
    to disk; Pillow keeps a GIF's frames until the end, about W*H*3 bytes each
    (use a smaller size or MP4 for long runs), and merges identical consecutive
    frames into one longer one.  The file is written atomically on a clean
    exit; if the block raises, ``path`` is left as it was.
    """

    FORMATS = (".gif", ".mp4")

    def __init__(self, path: str | Path, sim: Simulator | None = None, fps: float = 12.0,
                 width_px: int | None = 640, height_px: int | None = None, *,
                 flow_arrows: bool = False, gfp_scale: float | None = None,
                 label: bool = True, max_pixels: int = MAX_PIXELS, loop: int = 0,
                 colours: str = "auto") -> None:
        self.path = Path(path)
        self.format = self.path.suffix.lower()
        if self.format not in self.FORMATS:
            raise ValueError(f"path={str(path)!r}: expected a {' or '.join(self.FORMATS)} file")
        try:
            rate = float(fps)
        except (TypeError, ValueError):
            rate = math.nan
        if isinstance(fps, bool) or not (math.isfinite(rate) and 0 < rate <= 120):
            raise ValueError(f"fps={fps!r}: expected a number in (0, 120]")
        self.fps = rate
        self.flow_arrows = flow_arrows
        self.colours = check_colours(colours)
        self.gfp_scale = gfp_scale
        self.label = label
        self.max_pixels = int(max_pixels)
        self.loop = int(loop)
        self._request = (width_px, height_px)
        self.size: tuple[int, int] | None = None  # (width, height) in pixels
        if sim is not None:
            self.size = _frame_size(sim, width_px, height_px, self.max_pixels,
                                    even=self.format == ".mp4")
        self.frames = 0
        self._stack: contextlib.ExitStack | None = None
        self._writer = None
        self._tmp: str | None = None

    # --- lifecycle ----------------------------------------------------------
    def open(self) -> MovieWriter:
        """Start the temporary file (``with`` does this)."""
        if self._stack is not None:
            raise RuntimeError(f"MovieWriter({str(self.path)!r}) is already open")
        stack = contextlib.ExitStack()
        self._tmp = stack.enter_context(atomic_path(self.path))
        self._stack = stack
        try:
            self._writer = self._open_writer(self._tmp)
        except BaseException:
            self._abort()
            raise
        return self

    def _open_writer(self, tmp: str):
        if self.format == ".gif":
            import imageio.v3 as iio

            return iio.imopen(tmp, "w", extension=".gif", plugin="pillow")
        try:
            import imageio_ffmpeg
        except ImportError as exc:
            raise ImportError("MP4 movies need imageio-ffmpeg (pip install imageio-ffmpeg); "
                              "GIF needs only imageio and Pillow") from exc
        return _FfmpegWriter(imageio_ffmpeg, tmp, self.fps)

    def add_frame(self, sim: Simulator) -> np.ndarray:
        """Render ``sim`` now and append the frame; returns it (``(H, W, 3)`` uint8)."""
        if self._writer is None:
            raise RuntimeError("MovieWriter is not open: use it in a 'with' block or call open()")
        if self.size is None:
            self.size = _frame_size(sim, *self._request, self.max_pixels,
                                    even=self.format == ".mp4")
        if self.gfp_scale is None and sim.program is not None:
            if getattr(sim.program, "display_scale", None) is not None:
                self.gfp_scale = float(sim.program.display_scale)
            elif sim.cells.plasmid.any() and float(
                    sim.cells.program[sim.cells.plasmid, 0].max()) > 0:
                self.gfp_scale = resolve_gfp_scale(sim)  # latched: later frames compare to this one
        w, h = self.size
        frame = render_rgb(sim, w, h, flow_arrows=self.flow_arrows, gfp_scale=self.gfp_scale,
                           label=self.label, max_pixels=max(self.max_pixels, w * h),
                           colours=self.colours)
        if self.format == ".gif":
            self._writer.write(frame, is_batch=False, duration=round(1000.0 / self.fps),
                               loop=self.loop)
        else:
            self._writer.append(frame)
        self.frames += 1
        return frame

    def close(self) -> Path:
        """Finish the file and move it into place; returns the path."""
        if self._stack is None:
            raise RuntimeError("MovieWriter is not open")
        if self.frames == 0:
            self._abort()
            raise ValueError(f"MovieWriter({str(self.path)!r}): no frames were added")
        try:
            self._writer.close()
        except BaseException:
            self._abort()
            raise
        stack, self._stack, self._writer = self._stack, None, None
        stack.close()  # atomic_path: fsync and move into place
        return self.path

    def _abort(self) -> None:
        """Drop the temporary file; ``path`` keeps its old content."""
        stack, writer = self._stack, self._writer
        self._stack = self._writer = None
        if writer is not None:
            with contextlib.suppress(Exception):
                writer.close()
        if stack is not None:
            stack.__exit__(RuntimeError, RuntimeError("movie aborted"), None)

    def __enter__(self) -> MovieWriter:
        return self.open()

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self._abort()


def _figure(width: float, height: float, inches: float = 7.0):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    aspect = height / width
    return plt, plt.figure(figsize=(inches, max(1.5, inches * aspect) + 0.5))


class _FfmpegWriter:
    """Frames streamed to an H.264 MP4 through imageio-ffmpeg (the temporary file
    has no .mp4 suffix, so the container is named explicitly)."""

    def __init__(self, imageio_ffmpeg, path: str, fps: float) -> None:
        self._module, self._path, self._fps = imageio_ffmpeg, path, fps
        self._gen = None

    def append(self, frame: np.ndarray) -> None:
        if self._gen is None:
            h, w = frame.shape[:2]
            self._gen = self._module.write_frames(
                self._path, (w, h), fps=self._fps, codec="libx264", pix_fmt_out="yuv420p",
                macro_block_size=2, output_params=["-f", "mp4"])
            self._gen.send(None)
        self._gen.send(np.ascontiguousarray(frame))

    def close(self) -> None:
        if self._gen is not None:
            self._gen.close()
            self._gen = None


def save_colony_png(sim: Simulator, path: str | Path, title: str | None = None, *,
                    flow_arrows: bool = False, gfp_scale: float | None = None,
                    colours: str = "auto") -> Path:
    """Write a PNG of the colony (donors red, recipients yellow, transconjugants green;
    ``colours`` as in :func:`draw_colony`)."""
    plt, fig = _figure(sim.scene.width, sim.scene.height)
    ax = fig.add_subplot(1, 1, 1)
    draw_colony(sim, ax, flow_arrows=flow_arrows, gfp_scale=gfp_scale, colours=colours)
    ax.set_title(title or _label(sim), fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return Path(path)


#: The panels of :func:`timeseries_figure` after the counts: (y label, lines), each line
#: (column, legend text or None, colour, line style).  Labels follow the definitions in
#: :mod:`conjugation_env.sim.metrics`.
TIMESERIES_PANELS = (
    ("conjugation frequency Y = T/(R+T)", (("Y", None, "#2c3e50", "-"),)),
    ("density: cell area / monitored area", (("density", None, "#2c3e50", "-"),)),
    ("alignment with the scene axis", (("order_cos", "mean |cos θ|", "#2c3e50", "-"),
                                       ("order_nematic", "nematic ⟨cos 2θ⟩", "#8e44ad", "--"))),
    ("velocity gradient (1/min)", (("velocity_gradient", None, "#2c3e50", "-"),)),
    ("contact depth (cell widths 2·width)", (("overlap_mean", "mean over contacts", "#2c3e50",
                                              "-"),
                                             ("overlap_max", "deepest contact", "#e67e22",
                                              "--"))),
)
#: The counts panel: column, legend text, line style, width.  Donors are drawn widest and
#: underneath, so a recipient curve equal to theirs leaves a red rim on each side.
_COUNT_LINES = (("donor", "donors", "-", 3.0), ("recipient", "recipients", "--", 1.6),
                ("transconjugant", "transconjugants", ":", 2.0))


def timeseries_figure(table: Mapping[str, np.ndarray], title: str = ""):
    """The metrics time series (``MetricsRecorder.table()``) as a matplotlib Figure
    of six panels against ``table["minutes"]``: living cells by role, Y, density,
    alignment, velocity gradient and contact depth.  Legends sit above their panel,
    outside the data.  No pyplot state is touched."""
    from matplotlib.figure import Figure

    t = table["minutes"]
    fig = Figure(figsize=(12, 7), layout="constrained")
    axes = fig.subplots(2, 3)
    ax = axes[0, 0]
    for (key, label, style, width), colour in zip(_COUNT_LINES, ROLE_COLOURS, strict=True):
        ax.plot(t, table[key], color=colour, linestyle=style, linewidth=width, label=label)
    ax.set_ylabel("living cells")
    _legend_above(ax)
    for ax, (ylabel, lines) in zip(axes.flat[1:], TIMESERIES_PANELS, strict=True):
        for key, label, colour, style in lines:
            ax.plot(t, table[key], color=colour, linestyle=style, label=label)
        if len(lines) > 1:
            _legend_above(ax)
        ax.set_ylabel(ylabel)
    for ax in axes.flat:
        ax.set_xlabel("time (min)")
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def _legend_above(ax) -> None:
    """A frameless one-row legend just above the axes (it covers no data)."""
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, fontsize=8, frameon=False,
              borderaxespad=0.2, handlelength=2.6)


def save_timeseries_png(table: Mapping[str, np.ndarray], path: str | Path,
                        title: str = "") -> Path:
    """Write :func:`timeseries_figure` to a PNG, atomically."""
    fig = timeseries_figure(table, title)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    return Path(path)
