"""The run service: observer grids (minutes, iterations), at_start, at_end, resumed
runs, refusals; observers never change the trajectory."""

from __future__ import annotations

import math

import pytest

from conjugation_env.runs import Observer, RunSpec, run, sample_iteration, sample_iterations
from conjugation_env.sim.metrics import sample_metrics
from tests.trajectory_digests import FAST, sim_digest

#: plain runs at 4.5 iterations per simulated minute: minute grids miss iterations.
PLAIN = RunSpec("plain", seed=1, minutes=30)


def _calls(target, until=None, **grid):
    """The iterations at which an observer on ``grid`` is called, and the simulator."""
    seen: list[int] = []
    sim = run(target, [Observer(lambda s: seen.append(s.iteration), **grid)], until=until)
    return seen, sim


@pytest.mark.parametrize("interval", [1.0, 2.0, 0.5, 3.7, 0.1])
def test_minutes_grid_is_the_first_iteration_at_or_after_each_multiple(interval):
    seen, sim = _calls(PLAIN, minutes=interval)
    params = sim.params
    assert params.iterations_per_minute == 4.5 and sim.iteration == 135
    assert seen == sample_iterations(params, 30, interval)
    for k, it in enumerate(seen if interval * 4.5 >= 1 else []):
        assert it == sample_iteration(params, k * interval) == math.ceil(k * interval * 4.5
                                                                          - 1e-9)
        assert it / 4.5 >= k * interval - 1e-9 and (it - 1) / 4.5 < k * interval
    if interval * 4.5 < 1:  # shorter than an iteration: every iteration
        assert seen == list(range(136))


def test_iterations_grid_at_start_and_at_end():
    spec = RunSpec("plain", seed=1, minutes=50 / 4.5)  # 50 iterations
    assert _calls(spec, iterations=7)[0] == [0, 7, 14, 21, 28, 35, 42, 49]
    assert _calls(spec, iterations=7, at_start=False)[0] == [7, 14, 21, 28, 35, 42, 49]
    assert _calls(spec, iterations=7, at_end=True)[0][-2:] == [49, 50]
    assert _calls(spec, iterations=10, at_end=True)[0] == [0, 10, 20, 30, 40, 50]  # once
    assert _calls(spec, until=12, iterations=5)[0] == [0, 5, 10]  # until= wins


def test_observers_on_one_iteration_are_called_in_the_order_given():
    order: list[str] = []
    end = run(RunSpec("plain", minutes=3), [  # 3 min: 14 iterations
        Observer(lambda s: order.append(f"a{s.iteration}"), iterations=9),
        Observer(lambda s: order.append(f"b{s.iteration}"), minutes=1.0),
        Observer(lambda s: order.append(f"c{s.iteration}"), iterations=9, at_end=True)])
    assert end.iteration == 14
    assert order == ["a0", "b0", "c0", "b5", "a9", "b9", "c9", "b14", "c14"]


def test_resumed_run_continues_the_grid():
    """A run continued from iteration 23 calls its observers where one unbroken run
    does; at_start decides whether a grid point at the first iteration is called."""
    whole, _ = _calls(PLAIN, minutes=2.0)
    sim = PLAIN.simulator()
    first, _ = _calls(sim, until=23, minutes=2.0)
    rest, _ = _calls(sim, until=135, minutes=2.0)  # 23 is not on the grid: not repeated
    assert first + rest == whole and rest[0] > 23
    sim = PLAIN.simulator()
    first, _ = _calls(sim, until=27, minutes=2.0)  # 27 = ceil(6 min * 4.5): on the grid
    assert first[-1] == 27
    assert _calls(sim, until=40, minutes=2.0)[0][0] == 27  # at_start: called again
    sim = PLAIN.simulator()
    _calls(sim, until=27, minutes=2.0)
    rest, _ = _calls(sim, until=135, minutes=2.0, at_start=False)
    assert [*first, *rest] == whole
    assert _calls(sim, until=135, minutes=2.0, at_end=True)[0] == [135]  # nothing to run


@pytest.mark.parametrize("grid", [{}, {"minutes": 1.0, "iterations": 5}, {"minutes": 0},
                                  {"minutes": -1.0}, {"minutes": math.nan},
                                  {"minutes": math.inf}, {"iterations": 0},
                                  {"iterations": -3}, {"iterations": 2.5},
                                  {"iterations": True}])
def test_bad_grids_are_refused_with_the_value(grid):
    with pytest.raises(ValueError, match="Observer"):
        Observer(lambda s: None, **grid)


def test_a_bare_simulator_needs_until():
    with pytest.raises(ValueError, match="until"):
        run(PLAIN.simulator())


def test_run_spec_defaults_and_mixes():
    spec = RunSpec("mixing:1x2", {"p_d": 0.02}, seed=4, mix_at=(10.0, 20.0))
    sim = spec.simulator()
    assert sim.params.p_d == 0.02 and sim.seed == 4
    assert spec.end_iteration(sim) == sim.params.minutes_to_iterations(sim.scene.minutes)
    end = run(RunSpec("mixing:1x2", seed=4, minutes=25, mix_at=(10.0, 20.0)))
    assert end.describe()["mixes"] == 2


def test_observers_do_not_change_the_trajectory():
    """Reading the state on several grids (the run then steps in short chunks) ends in
    the same full state as one run without observers, and as Simulator.run."""
    spec = RunSpec("mixing:1x2", FAST, seed=3, minutes=300, mix_at=(150.0,))
    bare = run(spec)  # 180 iterations, with divisions, pili and a mix
    assert bare.iteration == 180 and bare.describe()["mixes"] == 1
    assert bare.describe()["ledger_divided"] > 10 and bare.conjugations > 0
    previous = []

    def read(sim):
        previous.append(sample_metrics(sim))

    watched = run(spec, [Observer(read, minutes=2.5, at_end=True),  # 1.5 iterations
                         Observer(lambda s: s.counts(), iterations=3),
                         Observer(read, minutes=20.0, at_start=False)])
    assert len(previous) == 121 + 15
    by_hand = spec.simulator()
    by_hand.run(spec.end_iteration(by_hand))
    assert sim_digest(watched) == sim_digest(bare) == sim_digest(by_hand)
    split = spec.simulator()
    run(split, [Observer(read, iterations=4)], until=77)
    run(split, [Observer(read, minutes=2.0)], until=spec.end_iteration(split))
    assert sim_digest(split) == sim_digest(bare)
