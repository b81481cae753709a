"""Parameters: reference defaults, derived values, and refusal of bad values."""

from __future__ import annotations

import math

import pytest

from conjugation_env.sim import PARAMETER_TABLE, ParameterError, Parameters


def _refused(match_name: str, range_text: str | None, **values):
    with pytest.raises(ParameterError) as e:
        Parameters.from_mapping(values)
    msg = str(e.value)
    assert match_name in msg, msg
    if range_text is not None:
        assert range_text in msg, msg
    return msg


def test_reference_defaults_and_derived_values():
    p = Parameters()
    assert (p.width, p.length, p.growth_speed, p.real_Gt, p.max_overlap) == (5, 15, 30, 100, 5)
    assert (p.p_d, p.p_t1, p.p_t2, p.c_time, p.cell_infancy) == (0.001, 0.02, 0.05, 10, 0.2)
    assert (p.spring_rest_length, p.spring_stiffness, p.spring_damping) == (10, 10, 100)
    assert (p.pymunk_steps, p.bac_mass, p.bac_friction, p.network_steps) == (0.2, 10, 10, 18)
    assert p.Gt == 450 and p.iterations_per_minute == 4.5
    assert p.program_dt == pytest.approx(18 / 450)
    assert p.minutes_to_iterations(100) == 450
    q = p.replace(length=24, growth_speed=20, real_Gt=60)
    assert q.Gt == 480 and q.iterations_per_minute == 8


@pytest.mark.parametrize("name, value", [("p_d", 1.5), ("p_t1", -0.1), ("p_t2", 1.0001),
                                         ("cell_infancy", 2.0)])
def test_probability_outside_unit_interval(name, value):
    _refused(name, "[0, 1]", **{name: value})


@pytest.mark.parametrize("name, value, text", [
    ("width", 0, "[2, inf"), ("width", -2.0, "[2, inf"), ("length", -1, "(0, inf"),
    ("pymunk_steps", 0, "(0, inf"), ("real_Gt", 0, "(0, inf"),
    ("bac_mass", 0.0, "(0, inf"), ("network_steps", 0, "(0, inf"),
    ("growth_speed", 0, "[1, 1000000000]"), ("c_time", 0, "[1, 1000000000]"),
    ("max_overlap", 0, "[1, 1000000]"), ("spring_stiffness", -1, "[0, inf"),
    ("number_donors", -1, "[0, 1000000]"), ("damping", 0.0, "(0, 1]")])
def test_non_positive_sizes_and_times(name, value, text):
    _refused(name, text, **{name: value})


@pytest.mark.parametrize("name, value, text", [
    ("p_d", math.nan, "[0, 1]"), ("width", math.nan, "[2, inf"),
    ("length", math.inf, "(0, inf"), ("real_Gt", -math.inf, "(0, inf"),
    ("growth_speed", math.nan, "integer"), ("c_time", math.inf, "integer")])
def test_nan_and_inf(name, value, text):
    _refused(name, text, **{name: value})


@pytest.mark.parametrize("name, value, text", [
    ("growth_speed", 2.5, "integer"), ("growth_speed", "30", "integer"),
    ("c_time", 10.5, "integer"), ("width", "5", "[2, inf"), ("p_d", None, "[0, 1]"),
    ("transconjugants_donate", 1, "true or false"),
    ("transconjugants_donate", "yes", "true or false"),
    ("p_d", True, "[0, 1]"), ("growth_speed", True, "integer"),
    ("solver_mode", "fast", "'baseline', 'auto'")])
def test_wrong_type(name, value, text):
    _refused(name, text, **{name: value})


@pytest.mark.parametrize("name, value, text", [("length", 0, "(0, inf)"),
                                               ("spring_stiffness", -1, "[0, inf)")])
def test_unbounded_range_is_written_open(name, value, text):
    """inf is refused, so an unbounded end reads '(0, inf)', not '(0, inf]'."""
    _refused(name, text, **{name: value})


def test_message_names_the_value_the_range_and_the_unit():
    assert _refused("p_d", None, p_d=1.5) == (
        "p_d=1.5: expected a finite number in [0, 1] (probability)")
    assert _refused("growth_speed", None, growth_speed=2.5) == (
        "growth_speed=2.5: expected an integer in [1, 1000000000] (iterations)")


def test_integral_floats_and_ints_are_normalised():
    p = Parameters.from_mapping({"growth_speed": 30.0, "width": 4, "c_time": 12.0})
    assert type(p.growth_speed) is int and p.growth_speed == 30
    assert type(p.width) is float and p.width == 4.0
    assert type(p.c_time) is int
    import numpy as np  # numpy numbers (a grid from np.arange) are numbers too

    q = Parameters.from_mapping({"growth_speed": np.int64(12), "width": np.int64(4),
                                 "p_d": np.float32(0.5)})
    assert (type(q.growth_speed), type(q.width), type(q.p_d)) == (int, float, float)


def test_unknown_name_refused_with_accepted_names():
    msg = _refused("nope", None, nope=1)
    assert "unknown parameter" in msg and "p_d" in msg and "growth_speed" in msg


@pytest.mark.parametrize("name", ["Gt", "iterations_per_minute", "cell_density"])
def test_derived_values_refused(name):
    msg = _refused(name, None, **{name: 450})
    assert "derived" in msg and "growth_speed" in msg


@pytest.mark.parametrize("width, length", [(5, 9.99), (5, 9), (7.5, 14)])
def test_rod_shorter_than_its_width_refused(width, length):
    msg = _refused("length", "[2*width, inf)", width=width, length=length)
    assert "width" in msg
    Parameters(width=width, length=2 * width + 0.5)  # just longer is fine


@pytest.mark.parametrize("width, length", [(5, 10), (7.5, 15)])
def test_cell_round_at_birth_accepted(width, length):
    """length == 2*width: a disc at birth that grows into a rod (pymunk's Segment
    with equal end points is a circle); the defaults are unchanged."""
    p = Parameters(width=width, length=length)
    assert p.length == 2 * p.width
    assert p.Gt == length * 30 and p.cell_density > 0
    assert Parameters().length == 15


def test_wall_friction_needs_cell_friction():
    """pymunk multiplies the two shapes' frictions: without cell friction no wall
    friction can be had, so asking for it is refused rather than silently lost."""
    msg = _refused("wall_friction", "wall_friction = 0 when bac_friction = 0",
                   bac_friction=0.0, wall_friction=1.0)
    assert "bac_friction" in msg
    Parameters(bac_friction=0.0, wall_friction=0.0)
    _refused("wall_friction", "[0, inf)", wall_friction=-0.5)
    _refused("flow_compression", "(0, inf)", flow_compression=0.0)


def test_constructor_validates_too():
    with pytest.raises(ParameterError, match=r"p_d.*\[0, 1\]"):
        Parameters(p_d=3.0)
    with pytest.raises(ParameterError, match="width"):
        Parameters().replace(width=-1)


@pytest.mark.parametrize("text, expected", [
    ("p_d=0.5", ("p_d", 0.5)), (" growth_speed = 12 ", ("growth_speed", 12)),
    ("transconjugants_donate=false", ("transconjugants_donate", False)),
    ("transconjugants_donate=Yes", ("transconjugants_donate", True)),
    ("solver_mode=auto", ("solver_mode", "auto"))])
def test_parse_assignment(text, expected):
    name, value = Parameters.parse_assignment(text)
    assert (name, value) == expected and type(value) is type(expected[1])
    assert getattr(Parameters.from_mapping({name: value}), name) == expected[1]


@pytest.mark.parametrize("text, names", [
    ("p_d=abc", ["p_d", "[0, 1]"]), ("growth_speed=2.5", ["growth_speed", "integer"]),
    ("transconjugants_donate=maybe", ["transconjugants_donate", "true or false"]),
    ("nope=3", ["nope", "unknown parameter"]), ("p_d", ["NAME=VALUE"]),
    ("Gt=3", ["Gt", "derived"])])
def test_parse_assignment_refused(text, names):
    with pytest.raises(ParameterError) as e:
        Parameters.parse_assignment(text)
    for n in names:
        assert n in str(e.value)


def test_parameter_table_documents_every_parameter():
    names = [row[0] for row in PARAMETER_TABLE]
    assert names == list(Parameters.names())
    assert all(row[3] for row in PARAMETER_TABLE)  # each has a description
    d = Parameters().to_dict()
    assert set(d) == set(names)
    assert Parameters.from_mapping(d) == Parameters()


# --- accuracy presets ---------------------------------------------------------
def test_accuracy_presets_set_their_knobs_and_explicit_values_win():
    from conjugation_env.sim.params import ACCURACY_PRESETS

    for name, knobs in ACCURACY_PRESETS.items():
        p = Parameters.for_accuracy(name)
        assert {k: getattr(p, k) for k in knobs} == knobs
    assert Parameters.for_accuracy("balanced") == Parameters()  # the defaults
    p = Parameters.from_mapping({"accuracy": "reference", "iterations": 7})
    assert p.iterations == 7 and p.substeps == ACCURACY_PRESETS["reference"]["substeps"]
    # applied over a base, the preset replaces its knobs and keeps the rest
    base = Parameters(p_d=0.01, iterations=20)
    q = Parameters.from_mapping({"accuracy": "fast"}, base=base)
    assert q.p_d == 0.01 and q.iterations == ACCURACY_PRESETS["fast"]["iterations"]


def test_unknown_accuracy_preset_names_the_accepted_ones():
    with pytest.raises(ParameterError, match="'fast', 'balanced', 'reference'"):
        Parameters.from_mapping({"accuracy": "ultra"})
    with pytest.raises(ParameterError, match="accuracy"):
        Parameters.parse_assignment("accuracy=ultra")
    assert Parameters.parse_assignment("accuracy=fast") == ("accuracy", "fast")


def test_scene_parameters_take_an_accuracy_preset():
    from conjugation_env.sim import scene_from_mapping
    from conjugation_env.sim.scene import SceneError

    data = {"populations": [{"role": "donor", "count": 1, "region": [0, 0, 100, 100]}],
            "parameters": {"accuracy": "reference", "substeps": 2}}
    p = scene_from_mapping(data).build_parameters()
    assert (p.iterations, p.substeps) == (30, 2)
    assert scene_from_mapping(data).build_parameters({"accuracy": "fast"}).iterations == 5
    data["parameters"] = {"accuracy": "nope"}
    with pytest.raises(SceneError, match="accuracy='nope'"):
        scene_from_mapping(data)
