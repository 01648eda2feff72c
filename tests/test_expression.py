"""Soundness of the interval evaluation of expressions (`expression.bounds`), against an
mpmath reference built independently of the engine's parser and interval code."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from expression_reference import Tally, check, expressions, t_intervals
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from region_engine.errors import QueryError
from region_engine.tasks import expression
from region_engine.tasks.curves import make_curve


def enclosure(text: str, lo: float, hi: float) -> expression.Bounds:
    b = expression.bounds(expression.parse(text), np.array([lo]), np.array([hi]))
    return expression.Bounds(*(float(x[0]) if x.dtype.kind == "f" else bool(x[0]) for x in b))


@settings(max_examples=2000, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(expressions, st.lists(t_intervals(), min_size=1, max_size=4), st.integers(0, 2**32 - 1))
def test_bounds_hold_every_value_and_flag_every_undefined_point(expr, intervals, seed):
    try:
        expression.parse(expr.text)
    except QueryError:  # nested beyond the grammar's limits: not an expression the service takes
        return
    problems = check(expr, expression.bounds, intervals, np.random.default_rng(seed), Tally())
    assert not problems, problems[:3]


def test_sqrt_sin_pi_encloses_its_value():
    with mpmath.workdps(50):
        value = mpmath.sqrt(mpmath.sin(mpmath.mpf(math.pi)))  # pi is the double nearest pi
    b = enclosure("sqrt(sin(pi))", 0.0, 1.0)
    assert b.lo <= value <= b.hi and not b.maybe_undefined


@pytest.mark.parametrize("exponent", ["-1", "(-1)", "-(1)"])
def test_integer_exponents_keep_negative_bases(exponent):
    b = enclosure(f"(t-2)^{exponent}", 0.0, 1.0)  # 1/(t-2) is in [-1, -1/2]
    assert -1.0 - 1e-15 <= b.lo <= -1.0 and -0.5 <= b.hi <= -0.5 + 1e-15 and not b.maybe_undefined


@pytest.mark.parametrize(("text", "value"), [("(-2)^(2)", 4.0), ("(-2)^-(3)", -0.125), ("(-2)^(6/2)", -8.0)])
def test_constant_integer_exponents(text, value):
    b = enclosure(text, 0.0, 1.0)
    assert b.lo <= value <= b.hi and not b.maybe_undefined


def test_negative_base_under_a_real_exponent_is_undefined():
    b = enclosure("(t-2)^0.5", 0.0, 1.0)
    assert b.undefined and b.maybe_undefined


def test_tan_from_half_pi_is_not_inverted():
    b = enclosure("tan(t)", math.pi / 2, 2.0)  # the pole pi/2 lies just above the double pi/2
    assert b.lo <= b.hi and b.maybe_undefined


@pytest.mark.parametrize(
    "text", ["0*sqrt(t-2)", "0*sqrt((t-0.3)^2-1e-14)", "sin(asin(2+t))", "cos(acos(t-3))", "atan(log(t-1))", "1/(t-t)"]
)
def test_undefined_is_never_hidden(text):
    lo, hi = (0.2999999, 0.3000001) if "0.3" in text else (0.0, 1.0)
    assert enclosure(text, lo, hi).maybe_undefined


def test_undefined_at_a_point_is_proven():
    assert enclosure("0*sqrt((t-0.3)^2-1e-14)", 0.3, 0.3).undefined
    assert not enclosure("0*sqrt((t-0.3)^2-1e-14)", 0.4, 0.4).maybe_undefined


@pytest.mark.parametrize("scale", ["1e6", "1e15", "123456789.123"])
def test_large_trigonometric_arguments(scale):
    for t in (0.3, 0.7, 1.0):
        with mpmath.workdps(60):
            x = mpmath.mpf(float(scale)) * mpmath.mpf(t)
            values = {"sin": mpmath.sin(x), "cos": mpmath.cos(x), "tan": mpmath.tan(x)}
        for name, v in values.items():
            b = enclosure(f"{name}({scale}*t)", t, t)
            assert b.lo <= v <= b.hi, (name, scale, t)


def test_exact_results_stay_exact():
    """sqrt(1 - t^2) is defined at t = 1: rounding outward must not push 1 - 1 below zero."""
    b = enclosure("sqrt(1 - t^2)", 1.0, 1.0)
    assert (b.lo, b.hi) == (0.0, 0.0) and not b.maybe_undefined
    assert enclosure("sqrt(1 - t*t)", 0.0, 1.0).maybe_undefined is False


def test_narrow_spike_is_not_a_zero_length_curve():
    spike = "3 + exp(-((t-0.3)/1e-6)^2)"  # 1 wide at t = 0.3, invisible to 1025 samples
    curve = make_curve({"type": "parametric", "x": spike, "y": "8"})
    assert curve.at(np.array([0.3]))[0, 0] == pytest.approx(4.0)


@pytest.mark.parametrize(("x", "y"), [("2", "3"), ("2 + 0*t", "3"), ("sin(pi/4)", "(2)^2")])
def test_constant_curves_are_rejected(x, y):
    with pytest.raises(QueryError) as exc:
        make_curve({"type": "parametric", "x": x, "y": y})
    assert exc.value.field == "curve"


def test_guard_widens_inverted_and_nan_bounds():
    from region_engine.tasks import rounded

    lo, hi = rounded.clean(np.array([2.0, np.nan, np.inf]), np.array([1.0, 3.0, -np.inf]))
    assert lo[0] == -np.inf and hi[0] == np.inf  # inverted: all reals
    assert lo[1] == -np.inf and hi[1] == 3.0  # NaN bound: unbounded on that side
    assert lo[2] == -np.inf and hi[2] == np.inf  # [inf, -inf] stands for no real number: all reals
