"""Make the README gallery: one real picture per shipped scene, the trap flow
field with streamlines, and a short movie.

    python docs/make_gallery.py            # writes docs/gallery/
"""

from __future__ import annotations

import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from conjugation_env.runs import Observer, RunSpec, run  # noqa: E402
from conjugation_env.sim import Simulator, load_scene  # noqa: E402
from conjugation_env.sim.render import MovieWriter, draw_colony, save_colony_png  # noqa: E402

OUT = Path(__file__).resolve().parent / "gallery"
SCENES = ["plain", "channel:test1", "pipe", "pipe_columns", "pipe_zigzag", "cross",
          "traps:strong", "mixing:1x3"]


def scene_pictures(seed: int = 0, scenes: list[str] | None = None) -> None:
    """Each scene (default :data:`SCENES`) run for its own duration (the run service),
    pictured at the end."""
    for name in scenes or SCENES:
        spec = RunSpec(name, seed=seed)
        sim = spec.simulator()
        t0 = time.perf_counter()
        run(sim, until=spec.end_iteration(sim))
        wall = time.perf_counter() - t0
        c = sim.counts()
        save_colony_png(sim, OUT / f"{name.replace(':', '_')}.png",
                        flow_arrows=sim.flow_field is not None)
        print(f"{name:14s} {sim.scene.minutes:6.0f} min  {c['total']:4d} cells  "
              f"T={c['transconjugant']:3d}  Y={sim.Y:.3f}  {wall:5.1f} s")


def trap_streamlines() -> None:
    sim = Simulator(load_scene("traps:strong"), seed=0)
    field = sim.flow_field
    speed = np.hypot(field.u, field.v)
    fig, ax = plt.subplots(figsize=(9, 3.4))
    draw_colony(sim, ax)
    ax.streamplot(field.x, field.y, np.where(field.fluid, field.u, np.nan),
                  np.where(field.fluid, field.v, np.nan), density=(3.5, 1.6),
                  color=np.log10(speed + 1e-6), cmap="viridis", linewidth=0.7,
                  arrowsize=0.6)
    inside = (field.x[None, :] > 120) & (field.x[None, :] < 240) & (field.y[:, None] > 70)
    ax.set_title(f"traps: Stokes flow (colour: log10 speed); trap speed / channel peak = "
                 f"{speed[inside & field.fluid].max() / speed.max():.3f}", fontsize=9)
    fig.tight_layout()
    fig.savefig(OUT / "traps_flow.png", dpi=110)
    plt.close(fig)


def movie(frames: int = 50, every_minutes: float = 20.0) -> None:
    """``cross.gif``: the cross scene, a frame every ``every_minutes`` simulated
    minutes (whole iterations) from the start, ``frames`` frames after the first."""
    sim = RunSpec("cross", seed=0).simulator()
    every = sim.params.minutes_to_iterations(every_minutes)
    with MovieWriter(OUT / "cross.gif", sim, fps=8, width_px=300) as film:
        run(sim, [Observer(film.add_frame, iterations=every)], until=frames * every)


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    scene_pictures()
    trap_streamlines()
    movie()
