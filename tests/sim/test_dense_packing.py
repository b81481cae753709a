"""A hard case: a dense lattice of 400 growing, dividing cells in a closed box of walls."""

from __future__ import annotations

import numpy as np

from conjugation_env.sim import Simulator, scene_from_mapping
from conjugation_env.sim.metrics import sample_metrics

from .helpers import scene_mapping

LATTICE = (20.0, 20.0, 330.0, 230.0)  # room for 20 x 20 cells of length 15 in rows
WALL = 5.0


def _boxed_lattice(pad: float, growth_speed: int, seed: int = 0):
    x0, y0, x1, y1 = LATTICE
    bx0, by0, bx1, by1 = x0 - pad, y0 - pad, x1 + pad, y1 + pad
    shift = pad + WALL + 5  # keep the whole box inside the domain
    box = (bx0 + shift, by0 + shift, bx1 + shift, by1 + shift)
    r = WALL
    ring = [[box[0] - r, box[1] - r], [box[2] + r, box[1] - r], [box[2] + r, box[3] + r],
            [box[0] - r, box[3] + r], [box[0] - r, box[1] - r]]
    data = scene_mapping(
        ["growth", "division"], width=box[2] + r + 10, height=box[3] + r + 10,
        walls=[{"points": ring, "radius": r}],
        populations=[{"role": "recipient", "count": 400, "placement": "lattice",
                      "orientation": 0, "region": [x0 + shift, y0 + shift, x1 + shift,
                                                   y1 + shift]}],
        parameters={"growth_speed": growth_speed})
    return Simulator(scene_from_mapping(data), seed=seed), box


def _run_and_check(sim, box, iterations):
    worst_overlap, escaped = 0.0, 0
    for _ in range(iterations):
        sim.step()
        xy, vel = sim.world.positions(), sim.world.velocities()
        assert np.isfinite(xy).all() and np.isfinite(vel).all()
        assert np.isfinite(sim.world.angles()).all()
        inside = ((xy[:, 0] > box[0]) & (xy[:, 0] < box[2])
                  & (xy[:, 1] > box[1]) & (xy[:, 1] < box[3]))
        escaped = max(escaped, int(np.count_nonzero(~inside)))
        worst_overlap = max(worst_overlap, sample_metrics(sim)["overlap_max"])
    return worst_overlap, escaped


def test_dense_lattice_with_room_to_grow_stays_sound():
    """Divisions inside a crowd stay sound.  The first growth tick overfills every
    row of the packed lattice (20 cells gain 20 units against 5 units of gaps), and
    the compression guard holds the squeezed rows until the lattice has spread into
    its room, so only part of the cells divide in 300 iterations (measured 140; the
    former guard on each cell's own deepest contact let all 400 divide, squeezing
    the rows to overlap 0.41 cell widths)."""
    sim, box = _boxed_lattice(pad=150.0, growth_speed=10)
    assert sim.cells.n == 400
    worst, escaped = _run_and_check(sim, box, 300)
    sim.check_invariants()
    assert sim.ledger.counts()["divided"] >= 100      # division inside the crowd
    assert escaped == 0, f"{escaped} cell centres left the closed box"
    assert worst < 0.5, f"overlap_max reached {worst:.2f} cell widths"


def test_dense_lattice_filling_a_closed_box_stays_inside_without_deep_overlap():
    """The lattice fills its box: in aligned rows each cell touches only its two end
    neighbours, so the touching-shapes count alone never stops growth; the box must
    still hold every cell, without deep overlaps."""
    sim, box = _boxed_lattice(pad=1.0, growth_speed=30)
    worst, escaped = _run_and_check(sim, box, 300)
    assert escaped == 0, f"{escaped} cell centres left the closed box"
    assert worst < 0.5, f"overlap_max reached {worst:.2f} cell widths"
