"""Continuous answers on parametric curves: never a feasibility that is not proven, failures
that say whether they are proven, and the aspect of the proof (issue 10, parts 2 and 4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from region_engine.mechanisms.five_bar import PAPER_DESIGN
from region_engine.tasks.continuous import _merge, continuous
from region_engine.tasks.curves import Curve, make_curve

REACH_1 = PAPER_DESIGN["proximal"][0] + PAPER_DESIGN["distal"][0]  # leg 1 reaches 13 from (0, 0)


def parametric(x: str, y: str) -> Curve:
    return make_curve({"type": "parametric", "x": x, "y": y})


@pytest.mark.parametrize("x", ["5.802 - 2.903*atan(3*(t-2)^-1)", "5.802 - 2.903*atan(3/(t-2))"])
def test_curve_leaving_the_workspace_is_infeasible(paper_model, x):
    result = continuous(paper_model, parametric(x, "7.977 + 1.054*t"))
    assert not result["feasible"]

    def beyond(t: float) -> float:  # distance from leg 1's base minus its reach, by hand
        return math.hypot(5.802 - 2.903 * math.atan(3 / (t - 2)), 7.977 + 1.054 * t) - REACH_1

    t_out = brentq(beyond, 0.5, 1.0, xtol=1e-14)
    assert t_out == pytest.approx(0.959, abs=1e-3)
    for mode in result["modes"]:
        assert mode["reason"] == "unreachable" and mode["leg"] == 1 and mode["proven"] is True
        assert abs(mode["fails_at"] - t_out) < 1e-8
    assert result["diagnostics"]["proven"] is True


def test_curve_undefined_near_a_point_is_infeasible(paper_model):
    result = continuous(paper_model, parametric("3 + t + 0*sqrt((t-0.3)^2-1e-14)", "8"))
    assert not result["feasible"] and result["diagnostics"]["proven"] is True
    assert "undefined" in result["diagnostics"]["reason"]
    t_undefined = 0.3 - 1e-7  # (t - 0.3)^2 < 1e-14 on (0.3 - 1e-7, 0.3 + 1e-7)
    for mode in result["modes"]:
        assert mode["reason"] == "undefined" and mode["proven"] is True
        assert abs(mode["fails_at"] - t_undefined) < 1e-8
    same_without = continuous(paper_model, parametric("3 + t", "8"))
    assert same_without["feasible"]  # the curve is feasible where it is defined


def test_pole_between_doubles_is_undefined_but_not_proven(paper_model):
    """tan(pi t) has its pole at a real t just above 0.5 that no double hits."""
    result = continuous(paper_model, parametric("3 + t + 0*tan(pi*t)", "8"))
    assert not result["feasible"]
    assert {m["reason"] for m in result["modes"]} == {"undefined"}
    assert all(abs(m["fails_at"] - 0.5) < 1e-8 for m in result["modes"])
    assert not any(m["proven"] for m in result["modes"]) and result["diagnostics"]["proven"] is False


def test_narrow_spike_inside_reach_is_tracked(paper_model):
    """A spike 1e-6 wide in t, stopping 1e-7 inside leg 1's reach circle (checked by hand)."""
    r = "(10 + (3 - 1e-7)*exp(-((t-0.3)/1e-6)^2))"
    curve = parametric(f"0.5*{r}", f"0.8660254037844386*{r}")
    tip = curve.at(np.array([0.3]))[0]
    assert REACH_1 - 2e-7 < math.hypot(*tip) < REACH_1
    result = continuous(paper_model, curve)
    assert result["feasible"] and result["diagnostics"]["proven"] is None


def test_failures_of_feasible_modes_are_never_proven(paper_model):
    """With no time to prove anything, modes that are feasible fail, but never as proven."""
    curve = parametric("3.5 + 2*cos(2*pi*t)", "9 + 1.5*sin(2*pi*t)")
    full = continuous(paper_model, curve)
    rushed = continuous(paper_model, curve, seconds=0.0)
    assert full["feasible"] and not rushed["feasible"]
    feasible = {m["working_mode"] for m in full["modes"] if m["feasible"]}
    assert feasible and all(m["proven"] is None for m in full["modes"] if m["feasible"])
    for m in rushed["modes"]:
        if m["working_mode"] in feasible:
            assert not m["feasible"] and m["proven"] is False
    assert rushed["diagnostics"]["proven"] is False


class _Fixed(Curve):
    """A curve standing at one point, with boxes chosen by the test."""

    breaks = np.array([0.0, 1.0])

    def __init__(self, point, inverted: bool = False) -> None:
        self.point, self.inverted = np.asarray(point, float), inverted

    def at(self, t):
        return np.broadcast_to(self.point, (len(np.atleast_1d(t)), 2)).copy()

    def box(self, t0, t1):
        lo, hi = self.at(t0) - 1e-3, self.at(t0) + 1e-3
        return (hi, lo) if self.inverted else (lo, hi)


def test_reported_aspect_has_the_proven_sign(paper_model):
    point = [3.5, 9.0]
    (tracked,) = _merge(paper_model, _Fixed(point), [(np.array([0]), np.array([0.0]), np.array([1.0]), np.array([1]))])
    aspect = paper_model.aspects[tracked.aspect]
    assert aspect.sign == 1 and aspect.mode == paper_model.modes[0]
    # a run claimed with the other sign cannot be reported in that (+) aspect
    (tracked,) = _merge(paper_model, _Fixed(point), [(np.array([0]), np.array([0.0]), np.array([1.0]), np.array([-1]))])
    assert tracked.aspect == -1


def test_inverted_boxes_prove_nothing(paper_model):
    assert continuous(paper_model, _Fixed([3.5, 9.0]))["feasible"]
    result = continuous(paper_model, _Fixed([3.5, 9.0], inverted=True), seconds=1.0)
    assert not result["feasible"] and not any(m["feasible"] for m in result["modes"])
