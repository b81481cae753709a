"""Pictures of a colony and plots of its time series (matplotlib, Agg backend).

Colours follow the paper: donors red, recipients yellow, transconjugants
green; walls grey; pili as thin blue lines.  Images are written atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .io import atomic_path

if TYPE_CHECKING:
    from .simulator import Simulator

__all__ = ["ROLE_COLOURS", "capsule_polygons", "draw_colony", "save_colony_png",
           "save_timeseries_png"]

ROLE_COLOURS = ("#c0392b", "#f1c40f", "#27ae60")  # donor, recipient, transconjugant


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


def draw_colony(sim: Simulator, ax) -> None:
    """Draw the walls, cells and pili of ``sim`` on a matplotlib axis."""
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.patches import Circle

    scene, p, cells = sim.scene, sim.params, sim.cells
    ax.set_facecolor("#101418")
    for w in scene.walls:
        ax.plot([w.a[0], w.b[0]], [w.a[1], w.b[1]], color="#9aa0a6",
                lw=max(1.0, w.radius), solid_capstyle="round")
    for o in scene.obstacles:
        ax.add_patch(Circle(o.center, o.radius, color="#9aa0a6"))
    if cells.n:
        xy = sim.world.positions()
        half = 0.5 * (p.length + cells.elongation) - p.width
        polys = capsule_polygons(xy, sim.world.angles(), half.astype(float), p.width)
        colours = np.array(ROLE_COLOURS)[cells.role]
        if sim.program is not None:  # program species 0 as green intensity (GFP)
            x = cells.program[:, 0]
            level = np.clip(x / max(float(x.max()), 1e-12), 0, 1)
            face = np.stack([0.1 + 0 * level, 0.2 + 0.8 * level, 0.1 + 0 * level], -1)
            edge = colours
            ax.add_collection(PolyCollection(polys, facecolors=face, edgecolors=edge,
                                             linewidths=0.6))
        else:
            ax.add_collection(PolyCollection(polys, facecolors=colours,
                                             edgecolors="#202020", linewidths=0.3))
        if len(sim.spring_cells):
            rows = sim.row_of_id[sim.spring_cells]
            segs = xy[rows]
            ax.add_collection(LineCollection(segs, colors="#3498db", linewidths=1.2))
    ax.set_xlim(0, scene.width)
    ax.set_ylim(0, scene.height)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def _figure(width: float, height: float, inches: float = 7.0):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    aspect = height / width
    return plt, plt.figure(figsize=(inches, max(1.5, inches * aspect) + 0.5))


def save_colony_png(sim: Simulator, path: str | Path, title: str | None = None) -> Path:
    """Write a PNG of the colony (donors red, recipients yellow, transconjugants green)."""
    plt, fig = _figure(sim.scene.width, sim.scene.height)
    ax = fig.add_subplot(1, 1, 1)
    draw_colony(sim, ax)
    c = sim.counts()
    ax.set_title(title or (f"{sim.scene.name}  t={sim.minutes:.0f} min  D={c['donor']} "
                           f"R={c['recipient']} T={c['transconjugant']}  Y={sim.Y:.3f}"),
                 fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return Path(path)


def save_timeseries_png(table: dict[str, np.ndarray], path: str | Path,
                        title: str = "") -> Path:
    """Plot the metrics time series (counts, Y, density, ordering, overlap) to a PNG."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    t = table["minutes"]
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    ax = axes[0, 0]
    for role, colour in zip(("donor", "recipient", "transconjugant"), ROLE_COLOURS,
                            strict=True):
        ax.plot(t, table[role], color=colour, label=role)
    ax.set_ylabel("cells")
    ax.legend(fontsize=8)
    panels = [(axes[0, 1], "Y", "Y = T/(R+T)"), (axes[0, 2], "density", "area fraction"),
              (axes[1, 0], "order_cos", "mean |cos| to axis"),
              (axes[1, 1], "velocity_gradient", "velocity gradient (1/min)"),
              (axes[1, 2], "overlap_mean", "overlap / cell width")]
    for ax, key, label in panels:
        ax.plot(t, table[key], color="#2c3e50", label=key)
        if key == "order_cos":
            ax.plot(t, table["order_nematic"], color="#8e44ad", label="<cos 2θ>")
            ax.legend(fontsize=8)
        if key == "overlap_mean":
            ax.plot(t, table["overlap_max"], color="#e67e22", label="max")
            ax.legend(fontsize=8)
        ax.set_ylabel(label)
    for ax in axes[1]:
        ax.set_xlabel("minutes")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
    return Path(path)
