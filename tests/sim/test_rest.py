"""Resting cells come to exactly 0 instead of decaying into subnormal floats.

Subnormal speeds made every pymunk step about ten times slower in long quiet
runs (see :mod:`conjugation_env.sim.physics`, "Rest"); the rest pass zeroes
velocities and cached contact impulses that can no longer move a cell.
"""

from __future__ import annotations

import numpy as np
import pytest

from conjugation_env.sim import RECIPIENT, Simulator, load_scene
from conjugation_env.sim.physics import REST_EVERY_MAX, REST_SPEED, rest_interval

from .helpers import make_sim

SMALLEST_NORMAL = np.finfo(float).tiny


def _subnormal(a: np.ndarray) -> int:
    a = np.abs(np.asarray(a, dtype=float))
    return int(np.count_nonzero((a > 0) & (a < SMALLEST_NORMAL)))


def _impulses(sim: Simulator) -> np.ndarray:
    from pymunk._chipmunk import ffi, lib

    arbiters: list = []
    lib.cpSpaceEachCachedArbiter(sim.world.space._space, lib.ext_cpArbiterIteratorFunc,
                                 ffi.new_handle(arbiters))
    return np.array([v for a in arbiters for k in range(a.count)
                     for v in (a.contacts[k].jnAcc, a.contacts[k].jtAcc)])


def test_interval_keeps_every_speed_normal_between_passes():
    for damping in (1e-6, 0.01, 0.3, 0.9, 1.0):
        n = rest_interval(damping, 0.2)
        assert 1 <= n <= REST_EVERY_MAX
        # in n iterations damping shrinks REST_SPEED by damping**(0.2 n): still normal
        assert REST_SPEED * damping ** (0.2 * n) >= SMALLEST_NORMAL
    assert rest_interval(0.3, 0.2) == REST_EVERY_MAX
    assert rest_interval(1e-300, 0.2) <= 2


def test_stop_resting_zeroes_only_what_cannot_move_a_cell():
    sim = make_sim()
    for x in (50.0, 100.0, 150.0):
        sim.add_cell(x, 100.0, 0.0, RECIPIENT)
    world = sim.world
    world.set_velocities(np.array([[1e-20, 0.5], [3e-300, -1e-16], [2.0, 1e-3]]))
    world.bodies[0].angular_velocity = 1e-18
    world.bodies[1].angular_velocity = 0.25
    world.invalidate()
    zeroed = world.stop_resting(REST_SPEED, 0.5 * sim.params.length, REST_SPEED * 10)
    assert zeroed == 4
    assert np.array_equal(world.velocities(), [[0.0, 0.5], [0.0, 0.0], [2.0, 1e-3]])
    assert np.array_equal(world.angular_velocities(), [0.0, 0.25, 0.0])


def test_a_long_quiet_colony_has_no_subnormal_speed_or_impulse():
    """The plain surface with c_time 10 (pili too short to keep cells moving) and
    damping 0.3 (resting speeds shrink by 0.786 per iteration): without the rest pass
    86 % of its speeds were subnormal after 4500 iterations (and every step 7x
    slower)."""
    sc = load_scene("plain")
    sim = Simulator(sc, sc.build_parameters({"c_time": 10, "damping": 0.3}), seed=1)
    sim.run(4500)
    assert sim.cells.n > 800
    v, w = sim.world.velocities(), sim.world.angular_velocities()
    assert _subnormal(v) == 0 and _subnormal(w) == 0
    impulses = _impulses(sim)
    assert len(impulses) > 500 and _subnormal(impulses) == 0
    # the colony does rest: most speeds are exactly 0 rather than tiny
    assert np.mean(v == 0.0) > 0.5


@pytest.mark.parametrize("damping", [1e-6, 1.0])
def test_extreme_damping_never_leaves_a_subnormal_speed(damping):
    sc = load_scene("plain")
    sim = Simulator(sc, sc.build_parameters({"c_time": 10, "growth_speed": 5,
                                             "damping": damping}), seed=2)
    for _ in range(6):
        sim.run(150)
        assert _subnormal(sim.world.velocities()) == 0
        assert _subnormal(sim.world.angular_velocities()) == 0
