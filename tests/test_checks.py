"""The one module of input checks: what is accepted, and messages that name the value."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from conjugation_env.checks import boolean, choice, integer, number, range_text


class CustomError(ValueError):
    """Stands for ParameterError, SceneError, SweepError."""


@pytest.mark.parametrize("value", [3, 2.5, np.float64(0.5), np.int64(7), np.float32(1.5)])
def test_number_takes_real_numbers_and_returns_a_float(value):
    out = number("x", value)
    assert type(out) is float and out == float(value)


@pytest.mark.parametrize("value", [True, np.bool_(False), "5", None, [1], math.nan, math.inf,
                                   -math.inf])
def test_number_refuses_what_is_not_a_finite_real(value):
    with pytest.raises(ValueError, match=r"^x=.*: expected a finite number$"):
        number("x", value)


@pytest.mark.parametrize("value, bounds, ok", [
    (0, {"lo": 0}, True), (0, {"lo": 0, "lo_open": True}, False),
    (1, {"hi": 1}, True), (1, {"hi": 1, "hi_open": True}, False),
    (-0.1, {"lo": 0, "hi": 1}, False), (1.1, {"lo": 0, "hi": 1}, False),
    (0.5, {"lo": 0, "hi": 1, "lo_open": True, "hi_open": True}, True)])
def test_number_bounds_open_and_closed(value, bounds, ok):
    if ok:
        assert number("x", value, **bounds) == value
    else:
        with pytest.raises(ValueError, match=re.escape(range_text("a finite number", **bounds))):
            number("x", value, **bounds)


def test_message_names_context_value_range_and_unit_in_the_callers_class():
    with pytest.raises(CustomError) as e:
        number("minutes", -5, lo=0, lo_open=True, unit="simulated minutes",
               context="scene 'traps'", error=CustomError)
    assert str(e.value) == ("scene 'traps': minutes=-5: expected a finite number > 0 "
                            "(simulated minutes)")


@pytest.mark.parametrize("kwargs, text", [
    ({}, "a finite number"),
    ({"lo": 0}, "a finite number >= 0"),
    ({"lo": 0, "lo_open": True}, "a finite number > 0"),
    ({"hi": 1, "hi_open": True}, "a finite number < 1"),
    ({"lo": 0, "hi": 1}, "a finite number in [0, 1]"),
    ({"lo": 0, "hi": 1, "lo_open": True}, "a finite number in (0, 1]"),
    ({"lo": 0, "lo_open": True, "interval": True}, "a finite number in (0, inf)"),
    ({"hi": 2.5, "interval": True}, "a finite number in (-inf, 2.5]")])
def test_range_text(kwargs, text):
    assert range_text("a finite number", **kwargs) == text


def test_interval_notation_for_numbers_and_integers():
    with pytest.raises(ValueError, match=re.escape("expected a finite number in (0, inf)")):
        number("width", 0, lo=0, lo_open=True, interval=True)
    with pytest.raises(ValueError, match=re.escape("expected an integer in [1, inf)")):
        integer("c_time", 0, lo=1, interval=True)


@pytest.mark.parametrize("value", [0, 12, np.int64(3)])
def test_integer_takes_integers(value):
    out = integer("n", value, lo=0)
    assert type(out) is int and out == value


@pytest.mark.parametrize("value", [2.5, 3.0, True, "3", None, math.nan, -1])
def test_integer_refuses_non_integers_and_out_of_range(value):
    with pytest.raises(ValueError, match=r"^n=.*: expected an integer >= 0$"):
        integer("n", value, lo=0)


def test_integral_floats_only_when_asked():
    assert integer("n", 30.0, integral_floats=True) == 30
    for bad in (30.5, math.inf, math.nan, True):
        with pytest.raises(ValueError, match="an integer"):
            integer("n", bad, integral_floats=True)


def test_choice_compares_kind_and_value():
    assert choice("placement", "even", ("random", "lattice", "even")) == "even"
    with pytest.raises(CustomError) as e:
        choice("placement", "spiral", ("random", "lattice", "even"), context="scene 'x'",
               error=CustomError)
    assert str(e.value) == ("scene 'x': placement='spiral': expected one of 'random', "
                            "'lattice', 'even'")
    with pytest.raises(ValueError):
        choice("n", True, (0, 1))  # True is not 1
    with pytest.raises(ValueError):
        choice("n", "1", (1, 2))


def test_boolean():
    assert boolean("flag", True) is True and boolean("flag", np.bool_(False)) is False
    for bad in (1, 0, "yes", None):
        with pytest.raises(ValueError, match="expected true or false"):
            boolean("flag", bad)
