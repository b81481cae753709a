"""Shared builders and comparisons for the simulator-core tests."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import pymunk

from conjugation_env.sim import Simulator, scene_from_mapping
from conjugation_env.sim.cells import ALIVE, DIVIDED, WASHED_OUT

W = 5.0  # default half-width
L = 15.0  # default birth length


def scene_mapping(effects: Iterable[str] = (), *, width: float = 200, height: float = 200,
                  open_sides: list | None = None, walls: list | None = None,
                  obstacles: list | None = None, populations: list | None = None,
                  parameters: Mapping[str, Any] | None = None, **extra: Any) -> dict:
    """A small scene mapping; by default one empty population (cells added by hand)."""
    data: dict[str, Any] = {
        "name": "test",
        "effects": list(effects),
        "domain": {"width": width, "height": height, "open": list(open_sides or [])},
        "walls": list(walls or []),
        "obstacles": list(obstacles or []),
        "populations": populations if populations is not None else [
            {"role": "recipient", "count": 0, "region": [0, 0, width, height]}],
        "parameters": dict(parameters or {}),
    }
    data.update(extra)
    return data


def make_sim(effects: Iterable[str] = (), *, seed: int = 0, **kw: Any) -> Simulator:
    """A simulator of :func:`scene_mapping` (no cells unless populations are given)."""
    return Simulator(scene_from_mapping(scene_mapping(effects, **kw)), seed=seed)


def tube_walls(x0: float, x1: float, y: float, squeeze: float = 0.3, radius: float = 1.0
               ) -> list[dict]:
    """Two walls along x that press ``squeeze`` into a horizontal rod centred at ``y``."""
    off = W + radius - squeeze
    return [{"a": [x0, y - off], "b": [x1, y - off], "radius": radius},
            {"a": [x0, y + off], "b": [x1, y + off], "radius": radius}]


def tip_to_tip(shape: pymunk.Shape) -> float:
    """Tip-to-tip length of a cell's shape: a capsule (``Segment``) or a rounded
    rectangle (``Poly`` of the inner rectangle plus its corner radius)."""
    if isinstance(shape, pymunk.Segment):
        return math.dist(shape.a, shape.b) + 2 * shape.radius
    xs = [v.x for v in shape.get_vertices()]
    return max(xs) - min(xs) + 2 * shape.radius


def outline_moment(mass: float, shape: pymunk.Shape) -> float:
    """pymunk's moment of inertia of ``shape`` with ``mass`` about its centre (for a
    rounded rectangle, pymunk's: that of the inner rectangle, the radius ignored)."""
    if isinstance(shape, pymunk.Segment):
        return pymunk.moment_for_segment(mass, shape.a, shape.b, shape.radius)
    return pymunk.moment_for_poly(mass, shape.get_vertices(), radius=shape.radius)


def row_of(sim: Simulator, cid: int) -> int:
    """Row of the living cell ``cid`` (checked against the id column)."""
    row = int(sim.row_of_id[cid])
    assert row >= 0 and sim.cells.id[row] == cid, f"cell {cid} is not alive"
    return row


def core_segment(sim: Simulator, row: int) -> tuple[np.ndarray, np.ndarray]:
    """End points of the rod core (the segment of radius ``width``) of ``row``."""
    p = sim.params
    total = p.length + float(sim.cells.elongation[row])
    half = 0.5 * total - p.width
    centre = sim.world.positions()[row].copy()
    a = float(sim.world.angles()[row])
    axis = np.array([math.cos(a), math.sin(a)])
    return centre - half * axis, centre + half * axis


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = 0.0 if not ab.any() else float(np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def segment_distance(a0, a1, b0, b1) -> float:
    """Smallest distance between segments ``a0-a1`` and ``b0-b1`` in the plane."""
    a0, a1, b0, b1 = (np.asarray(v, dtype=float) for v in (a0, a1, b0, b1))

    def cross(u, v):
        return u[0] * v[1] - u[1] * v[0]

    r, s = a1 - a0, b1 - b0
    den = cross(r, s)
    if den != 0:
        t = cross(b0 - a0, s) / den
        u = cross(b0 - a0, r) / den
        if 0 <= t <= 1 and 0 <= u <= 1:
            return 0.0  # they cross
    return min(_point_segment(a0, b0, b1), _point_segment(a1, b0, b1),
               _point_segment(b0, a0, a1), _point_segment(b1, a0, a1))


def full_state(sim: Simulator) -> dict[str, Any]:
    """Everything that defines the simulation's future, as comparable values."""
    w = sim.world
    out: dict[str, Any] = {
        "position": w.positions().copy(), "angle": w.angles().copy(),
        "velocity": w.velocities().copy(), "angular_velocity": w.angular_velocities().copy(),
        "spring_cells": sim.spring_cells.copy(), "spring_remaining": sim.spring_remaining.copy(),
        "iteration": sim.iteration, "conjugations": sim.conjugations,
        "rng": repr(sim.rng.bit_generator.state),
        "n_constraints": len(w.space.constraints),
        "substeps_taken": sim.substeps_taken, "last_substeps": sim.last_substeps,
    }
    out.update(sim.cells.to_arrays("cell_"))
    out.update(sim.ledger.to_arrays("ledger_"))
    return out


def assert_same_state(a: Simulator, b: Simulator) -> None:
    """Bit-identical states (floats compared with ``np.array_equal``)."""
    sa, sb = full_state(a), full_state(b)
    assert sa.keys() == sb.keys()
    for k in sa:
        va, vb = sa[k], sb[k]
        if isinstance(va, np.ndarray):
            assert va.shape == vb.shape, f"{k}: shapes {va.shape} != {vb.shape}"
            assert np.array_equal(va, vb), f"{k} differs"
        else:
            assert va == vb, f"{k}: {va!r} != {vb!r}"


def check_ledger(sim: Simulator) -> None:
    """The ledger accounts for every cell: created = alive + divided + washed out, etc."""
    led = sim.ledger
    counts = led.counts()
    assert counts["created"] == counts["alive"] + counts["divided"] + counts["washed_out"]
    assert counts["alive"] == sim.cells.n
    fate = led.column("fate")
    ids = led.column("id")
    assert np.array_equal(ids, np.arange(led.n)), "ledger ids are not 0..n-1"
    parent = led.column("parent")
    da, db = led.column("daughter_a"), led.column("daughter_b")
    born = led.column("birth_iteration")
    fate_it = led.column("fate_iteration")
    divided = np.flatnonzero(fate == DIVIDED)
    for cid in divided:
        d = (int(da[cid]), int(db[cid]))
        assert d[0] != d[1] and min(d) > cid, f"cell {cid}: daughters {d}"
        assert parent[d[0]] == cid and parent[d[1]] == cid, f"cell {cid}: daughters' parent"
        assert born[d[0]] == born[d[1]] == fate_it[cid], f"cell {cid}: daughters' birth"
        assert led.column("strain")[d[0]] == led.column("strain")[d[1]] \
            == led.column("strain")[cid]
    # every non-initial cell is the daughter of exactly one divided cell
    children = np.concatenate([da[divided], db[divided]])
    assert np.array_equal(np.sort(children), np.flatnonzero(parent >= 0))
    # cells that have not ended have no daughters and no fate time
    alive = fate == ALIVE
    assert np.all(da[alive] == -1) and np.all(fate_it[alive] == -1)
    ended = (fate == DIVIDED) | (fate == WASHED_OUT)
    assert np.all(fate_it[ended] >= born[ended])
    # living rows agree with the ledger
    assert np.array_equal(np.sort(sim.cells.id), np.flatnonzero(alive))
    assert np.array_equal(sim.cells.parent, parent[sim.cells.id])
    assert np.array_equal(sim.cells.strain, led.column("strain")[sim.cells.id])
