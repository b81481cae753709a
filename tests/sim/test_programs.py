"""The intracellular program: carriers integrate it, donors in synchrony, RK4 accuracy."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conjugation_env.sim import (
    DONOR,
    RECIPIENT,
    TRANSCONJUGANT,
    Program,
    Simulator,
    TwoComponentOscillator,
    scene_from_mapping,
)

from .helpers import make_sim, row_of, scene_mapping


def _reference(program: Program, y0, t: float) -> np.ndarray:
    sol = solve_ivp(lambda _t, y: program.rhs(y[None, :])[0], (0.0, t), np.asarray(y0, float),
                    method="DOP853", rtol=1e-12, atol=1e-12)
    assert sol.success
    return sol.y[:, -1]


def _colony(seed=3, **params):
    data = scene_mapping(
        ["growth", "division", "conjugation", "program"], width=300, height=300,
        program="oscillator",
        populations=[{"role": "donor", "count": 6, "region": [80, 80, 220, 220],
                      "elongation": "random"},
                     {"role": "recipient", "count": 10, "region": [60, 60, 240, 240],
                      "elongation": "random"}],
        # growth_speed 3 makes Gt = 45: 10 substeps keep the RK4 step at 0.04 ODE units
        parameters={"growth_speed": 3, "network_substeps": 10, "p_d": 0.2, "p_t1": 0.2,
                    "p_t2": 0.2, "c_time": 5, **params})
    return Simulator(scene_from_mapping(data), seed=seed)


def test_oscillator_equations():
    osc = TwoComponentOscillator()
    x, y = 0.7, 1.3
    d, rho, sigma, xi, gamma = 10.35, 50.0, 1.0, 1.58, 0.0767
    dx = d * (xi * (1 + rho * x * x) / (1 + x * x + sigma * y * y) - x)
    dy = d * gamma * (1 + rho * x * x) / (1 + x * x) - y
    assert np.allclose(osc.rhs(np.array([[x, y]])), [[dx, dy]], rtol=1e-14)
    assert osc.species == ("x", "y")


def test_donors_are_synchronous_recipients_hold_zero():
    sim = _colony()
    for _ in range(120):
        sim.step()
        cells = sim.cells
        donors = np.flatnonzero(cells.role == DONOR)
        assert np.all(cells.program[donors] == cells.program[donors[0]])  # bit-identical
        assert np.all(cells.program[~cells.plasmid] == 0.0)
    assert np.isfinite(cells.program).all()
    assert len(donors) > 6                           # donors divided: daughters too
    assert np.abs(cells.program[donors[0]]).max() > 0
    assert np.count_nonzero(cells.role == TRANSCONJUGANT) > 0


def test_transconjugants_start_from_zero_and_run_out_of_phase():
    sim = _colony(seed=4, p_d=0.5)
    prog, p = sim.program, sim.params
    seen: set[int] = set()
    while len(seen) < 3:
        recipients = {int(c) for c in sim.cells.id[sim.cells.role == RECIPIENT]}
        sim.step()
        assert sim.iteration < 200
        fresh = [int(c) for c in sim.cells.id[sim.cells.role == TRANSCONJUGANT]
                 if int(c) in recipients]
        for cid in fresh:
            assert np.all(sim.cells.program[row_of(sim, cid)] == 0.0), "state was copied"
            seen.add(cid)
    # one more iteration: the fresh transconjugants took exactly one step from zero
    sim.step()
    one_step = prog.advance(np.zeros((1, 2)), p.program_dt,
                            prog.substeps(p.program_dt, p.network_substeps))[0]
    donor_state = sim.cells.program[np.flatnonzero(sim.cells.role == DONOR)[0]]
    for cid in fresh:
        state = sim.cells.program[row_of(sim, cid)]
        assert np.array_equal(state, one_step)
        assert not np.allclose(state, donor_state)


@pytest.mark.parametrize("substeps", [40, 100])
def test_rk4_matches_solve_ivp(substeps):
    """50 iterations of network_steps/Gt = 0.04 time units: 2 ODE time units."""
    sim = make_sim(["program"], program="oscillator",
                   parameters={"network_substeps": substeps})
    p = sim.params
    assert p.program_dt == pytest.approx(18 / 450)
    sim.add_cell(100, 100, 0.0, DONOR)
    iterations = 50
    sim.run(iterations)
    t = iterations * p.program_dt
    assert t == pytest.approx(2.0)
    ref = _reference(sim.program, sim.program.initial_state(), t)
    got = sim.cells.program[0]
    assert np.abs(got - ref).max() < 1e-4, (got, ref)
    assert np.abs(ref).max() > 1  # the state moved far from zero


def test_program_stays_finite_and_accurate_with_fast_growth():
    sim = make_sim(["program"], program="oscillator", parameters={"growth_speed": 3})
    sim.add_cell(100, 100, 0.0, DONOR)
    with np.errstate(all="ignore"):
        sim.run(50)
    t = 50 * sim.params.program_dt
    ref = _reference(sim.program, sim.program.initial_state(), t)
    assert np.isfinite(sim.cells.program).all()
    assert np.allclose(sim.cells.program[0], ref, rtol=1e-2)


def test_rk4_converges_at_fourth_order():
    osc = TwoComponentOscillator()
    y0 = np.array([[0.3, 0.2]])
    ref = _reference(osc, y0[0], 1.0)
    errs = [np.abs(osc.advance(y0, 1.0, n)[0] - ref).max() for n in (1600, 3200)]
    assert errs[1] < 1e-6
    assert errs[0] / errs[1] > 10  # ~16 for a 4th-order method


@dataclass(frozen=True)
class Decay(Program):
    """dz/dt = -z from z = 1 (a pluggable program)."""

    species: tuple[str, ...] = ("z",)

    def initial_state(self):
        return np.ones(1)

    def rhs(self, state):
        return -state


@dataclass(frozen=True)
class Clock(Program):
    """dt/dt = 1: integrates the elapsed ODE time exactly."""

    species: tuple[str, ...] = ("t",)

    def rhs(self, state):
        return np.ones_like(state)


def test_program_time_per_iteration_is_network_steps_over_Gt():
    scene = scene_from_mapping(scene_mapping(["program"], program="oscillator",
                                             parameters={"network_steps": 9.0,
                                                         "growth_speed": 20}))
    sim = Simulator(scene, seed=0, program=Clock())
    d = sim.add_cell(100, 100, 0.0, DONOR)
    sim.add_cell(150, 150, 0.0, RECIPIENT)
    sim.run(37)
    assert sim.cells.program[row_of(sim, d), 0] == pytest.approx(37 * 9.0 / (15 * 20))
    assert sim.cells.program[~sim.cells.plasmid].tolist() == [[0.0]]


def test_pluggable_program():
    scene = scene_from_mapping(scene_mapping(["program"], program="oscillator",
                                             parameters={"network_substeps": 4}))
    sim = Simulator(scene, seed=0, program=Decay())
    assert sim.cells.program.shape[1] == 1
    sim.add_cell(100, 100, 0.0, DONOR)
    t = sim.add_cell(150, 150, 0.0, TRANSCONJUGANT)
    sim.run(100)
    elapsed = 100 * sim.params.program_dt
    assert sim.cells.program[0, 0] == pytest.approx(math.exp(-elapsed), rel=1e-9)
    assert sim.cells.program[row_of(sim, t), 0] == 0.0  # zero stays zero for decay
