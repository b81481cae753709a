"""Property-based tests (hypothesis): random valid inputs never crash and keep the
invariants; random invalid ones are refused with the right error type and message."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from conjugation_env.sim import (
    ParameterError,
    Parameters,
    PlacementError,
    SceneError,
    Simulator,
    scene_from_mapping,
)

from ..sim.helpers import scene_mapping
from .invariants import InvariantChecker

# derandomize: the same examples on every run, so the suite passes or fails the same
# way on every machine and CI run (the @example cases pin what a search once found)
FEW = settings(max_examples=20, deadline=None, derandomize=True,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

VALID = {
    "p_d": st.floats(0, 1), "p_t1": st.floats(0, 1), "c_time": st.integers(1, 200),
    "growth_speed": st.integers(1, 60), "max_overlap": st.integers(1, 10),
    "max_compression": st.floats(1e-3, 10.0), "compression_transmission": st.floats(0, 0.99),
    "cell_infancy": st.floats(0, 1),
    "spring_stiffness": st.floats(0, 1e4), "spring_damping": st.floats(0, 1e3),
    "damping": st.floats(1e-6, 1.0), "pymunk_steps": st.floats(1e-3, 5.0),
    "bac_friction": st.floats(0, 50), "wall_friction": st.floats(0, 2),
    "division_angle": st.floats(0, 90),
    "iterations": st.integers(1, 20), "substeps": st.integers(1, 3),
}


@FEW
@given(st.fixed_dictionaries({}, optional=VALID))
@example({"p_d": 0.0, "growth_speed": 1, "iterations": 1, "compression_transmission": 0.0})
def test_valid_parameters_never_crash_a_short_run(over):
    """Limit: the parameter ranges - any valid values run 60 iterations of a small
    conjugating colony with the invariants held, at the bounds of extreme values:
    contacts at most 1.0 cell width deep, at most 15 % of the cells' area overlapped,
    no cell more than 75 % overlapped for 20 iterations.  The worst case found: growth
    at every iteration with one solver iteration per step (the example): 0.51 deep,
    8.7 % of the area, a cell 56 % overlapped (with 10 solver iterations 0.29, 3.1 %,
    18 %); 150 random draws stayed below 0.28, 1.9 % and 10 %.  Without cell friction
    no wall friction can be had (pymunk multiplies the two), so that pair is drawn as
    the one valid combination."""
    if over.get("bac_friction") == 0:
        over = {**over, "wall_friction": 0.0}
    data = scene_mapping(["growth", "division", "conjugation"], width=200, height=200,
                         walls=[{"points": [[0, 0], [200, 0], [200, 200], [0, 200], [0, 0]],
                                 "radius": 5}],
                         populations=[{"role": "donor", "count": 6, "region": [40, 40, 160, 160]},
                                      {"role": "recipient", "count": 6,
                                       "region": [40, 40, 160, 160]}],
                         parameters=over)
    sim = Simulator(scene_from_mapping(data), seed=1)
    InvariantChecker(sim, [(5, 5, 195, 195)], overlap_bound=1.0, peak_overlap_bound=0.15,
                     cell_overlap_bound=0.75).run(60, every=10)


INVALID = st.one_of(
    st.tuples(st.sampled_from(["p_d", "p_t1", "p_t2", "cell_infancy"]),
              st.one_of(st.floats(1.0001, 1e9), st.floats(-1e9, -1e-9))),
    st.tuples(st.sampled_from(["width", "length", "bac_mass", "pymunk_steps", "flow_grid"]),
              st.floats(-1e9, 0)),
    st.tuples(st.sampled_from(["damping"]), st.one_of(st.floats(1.0001, 10), st.floats(-1, 0))),
    st.tuples(st.sampled_from(["compression_transmission"]),
              st.one_of(st.floats(0.9901, 10), st.floats(-10, -1e-9))),
    st.tuples(st.sampled_from(["growth_speed", "c_time", "iterations", "substeps"]),
              st.one_of(st.integers(-100, 0), st.floats(1.1, 1.9))),
    st.tuples(st.sampled_from(sorted(VALID)),
              st.one_of(st.just(math.nan), st.just(math.inf), st.text(max_size=3),
                        st.none(), st.booleans())),
    st.tuples(st.sampled_from(["solver_mode"]), st.text(max_size=5)),
)


@FEW
@given(INVALID)
def test_invalid_parameters_are_refused_naming_the_parameter(pair):
    """Limit: parameter validation - an invalid value is a ParameterError whose message
    contains the parameter's name (and a scene with it is a SceneError naming it)."""
    name, value = pair
    with pytest.raises(ParameterError) as e:
        Parameters.from_mapping({name: value})
    assert name in str(e.value)
    with pytest.raises(SceneError) as e:
        scene_from_mapping(scene_mapping(parameters={name: value}))
    assert name in str(e.value)


coord = st.floats(-50, 350, allow_nan=False)
pt = st.lists(coord, min_size=2, max_size=2)


@st.composite
def scenes(draw):
    w, h = draw(st.floats(60, 300)), draw(st.floats(60, 300))
    walls = draw(st.lists(st.fixed_dictionaries(
        {"a": pt, "b": pt, "radius": st.floats(0.5, 10)}), max_size=3))
    obstacles = draw(st.lists(st.fixed_dictionaries(
        {"center": pt, "radius": st.floats(1, 30)}), max_size=2))
    pops = []
    for _ in range(draw(st.integers(1, 3))):
        x0, y0 = draw(st.floats(-10, w)), draw(st.floats(-10, h))
        pops.append({"role": draw(st.sampled_from(["donor", "recipient"])),
                     "count": draw(st.integers(0, 12)),
                     "region": [x0, y0, x0 + draw(st.floats(-5, 150)),
                                y0 + draw(st.floats(-5, 150))],
                     "placement": draw(st.sampled_from(["random", "lattice", "even"])),
                     "orientation": draw(st.sampled_from(["random", 0, 45, 90]))})
    effects = draw(st.lists(st.sampled_from(["growth", "division", "conjugation"]),
                            unique=True))
    return scene_mapping(effects, width=w, height=h, walls=walls, obstacles=obstacles,
                         populations=pops)


@FEW
@given(scenes())
def test_random_scenes_build_and_run_or_fail_cleanly(data):
    """Limit: scene validation and placement - a random scene mapping either builds and
    runs 20 iterations with finite state and consistent bookkeeping, or is refused with
    SceneError/PlacementError carrying a message; never another exception."""
    try:
        sim = Simulator(scene_from_mapping(data), seed=0)
    except (SceneError, PlacementError) as e:
        assert str(e)
        return
    for _ in range(20):
        sim.step()
    sim.check_invariants()
    if sim.cells.n:
        assert np.isfinite(sim.world.positions()).all()
        assert np.isfinite(sim.world.velocities()).all()


gym = pytest.importorskip("gymnasium")

ENV_CASES = {
    "mixing": ("conjugation_env/Mixing-v0", {"mix_budget": 50}),
    "flow": ("conjugation_env/Flow-v0", {}),
    "flow+mix": ("conjugation_env/Conjugation-v0",
                 {"scene": "traps", "action_mode": "flow+mix", "mix_budget": 3}),
}
_ENVS: dict = {}


def _env(kind):
    import conjugation_env  # noqa: F401

    if kind not in _ENVS:
        env_id, kw = ENV_CASES[kind]
        _ENVS[kind] = gym.make(env_id, start_minutes=10.0, end_minutes=40.0,
                               decision_minutes=5.0, initial_states=2, max_episode_steps=6,
                               grid_shape=8, **kw)
    return _ENVS[kind]


@settings(max_examples=15, deadline=None)
@given(kind=st.sampled_from(sorted(ENV_CASES)), seed=st.integers(0, 3),
       draws=st.lists(st.integers(0, 2**31 - 1), min_size=6, max_size=6))
def test_random_env_action_sequences(kind, seed, draws):
    """Limit: env step - random valid action sequences never crash and every
    observation is in the observation space."""
    env = _env(kind)
    obs, _ = env.reset(seed=seed)
    assert env.observation_space.contains(obs)
    env.action_space.seed(draws[0])
    for _ in draws:
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs), kind
        assert math.isfinite(r)
        if term or trunc:
            break


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 3), draw=st.integers(0, 2**31 - 1))
def test_random_strains_joint_actions(seed, draw):
    """Limit: strains_v0 step - random valid joint actions never crash; every agent's
    observation is in its space."""
    pytest.importorskip("pettingzoo")
    from conjugation_env import strains_v0

    if "strains" not in _ENVS:
        _ENVS["strains"] = strains_v0.parallel_env(start_minutes=10.0, end_minutes=30.0,
                                                   decision_minutes=5.0, initial_states=2,
                                                   grid_shape=8)
    env = _ENVS["strains"]
    obs, _ = env.reset(seed=seed)
    for k, a in enumerate(env.agents):
        env.action_space(a).seed(draw + k)
    while env.agents:
        for a, o in obs.items():
            assert env.observation_space(a).contains(o), a
        actions = {a: env.action_space(a).sample() for a in env.agents}
        obs, rew, term, trunc, _ = env.step(actions)
        assert all(math.isfinite(r) for r in rew.values())


def _rss_mb() -> float:
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * 4096 / 2**20
    except OSError:
        import resource
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def test_memory_flat_over_200_resets():
    """Limit: reset cache and restore - resident memory grows < 20 MB between reset 20
    and reset 200 of Mixing-v0 (initial_states=4: every reset after the first 4 is a
    cache hit + restore); measured growth printed (see the report)."""
    import conjugation_env  # noqa: F401

    env = gym.make("conjugation_env/Mixing-v0", start_minutes=10.0, end_minutes=20.0,
                   decision_minutes=5.0, initial_states=4, grid_shape=8)
    before = None
    for k in range(200):
        env.reset(seed=k)
        env.step(k % 2)
        if k == 19:
            before = _rss_mb()
    growth = _rss_mb() - before
    print(f"RSS growth reset 20 -> 200: {growth:.2f} MB")
    assert growth < 20, f"RSS grew {growth:.1f} MB over 180 resets"
    env.close()
