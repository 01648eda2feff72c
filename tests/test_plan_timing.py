"""The discrete timing of a joint path (tasks/plan_timing.py, plan_kernels.py), against rule 6
computed here (velocities and accelerations at the points, mean velocity and mean acceleration
between them) and against the closed-form time of a straight joint path (trapezoidal), which a
needlessly slow timing would miss."""

from __future__ import annotations

import numpy as np
import pytest

from region_engine.tasks.plan_timing import time_plan


def _rule6(q: np.ndarray, t: np.ndarray, v: np.ndarray, a: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> None:
    assert t[0] == 0.0 and (np.diff(t) >= 0).all()
    assert (np.abs(v) <= vmax * (1 + 1e-9)).all() and (np.abs(a) <= amax * (1 + 1e-9)).all()
    dt, dq, dv = np.diff(t), np.abs(np.diff(q, axis=0)), np.abs(np.diff(v, axis=0))
    assert (dq[dt == 0] == 0).all() and (dv[dt == 0] == 0).all()
    assert (dq[dt > 0] / dt[dt > 0, None] <= vmax * (1 + 1e-6)).all()
    assert (dv[dt > 0] / dt[dt > 0, None] <= amax * (1 + 1e-6)).all()


def _stops(n: int, at: list[int]) -> np.ndarray:
    s = np.zeros(n, dtype=bool)
    s[[0, n - 1, *at]] = True
    return s


@pytest.mark.parametrize("seed", range(4))
def test_rough_paths_keep_every_limit(seed: int) -> None:
    """Zigzags, sharp corners, steps from 1e-12 to 0.01, repeated points, stops inside: rule 6."""
    rng = np.random.default_rng(seed)
    n, dof = 400, 3
    step = rng.choice([1e-12, 1e-4, 0.01], size=(n, 1)) * rng.normal(size=(n, dof))
    step[rng.random(n) < 0.05] = 0.0  # repeated points
    q = np.cumsum(step, axis=0)
    stops = _stops(n, sorted(rng.choice(np.arange(1, n - 1), 5, replace=False).tolist()))
    vmax, amax = rng.uniform(0.1, 3.0, dof), rng.uniform(0.1, 5.0, dof)
    t, v, a = time_plan(q, stops, vmax, amax)
    _rule6(q, t, v, a, vmax, amax)
    assert np.isfinite(t).all() and (v[stops] == 0).all()


def test_a_straight_path_takes_the_trapezoidal_time() -> None:
    """Collinear points: the joint path's speed limit is min vmax / |u|, its acceleration limit
    min amax / |u| (u the unit direction), and the least time rest to rest is the trapezoid's."""
    u = np.array([0.6, -0.8])
    vmax, amax = np.array([1.0, 2.0]), np.array([2.0, 0.5])
    vs, as_ = min(vmax / np.abs(u)), min(amax / np.abs(u))
    for length in (0.05, 3.0):  # a triangle (never at full speed) and a trapezoid
        s = np.linspace(0.0, length, 2001)
        q = s[:, None] * u
        t, v, a = time_plan(q, _stops(len(q), []), vmax, amax)
        _rule6(q, t, v, a, vmax, amax)
        best = length / vs + vs / as_ if length >= vs**2 / as_ else 2 * np.sqrt(length / as_)
        assert t[-1] == pytest.approx(best, rel=2e-3)


def test_two_knots_rest_to_rest() -> None:
    q = np.array([[0.0, 0.0], [0.01, -0.005]])
    t, v, a = time_plan(q, _stops(2, []), np.array([1.0, 1.0]), np.array([2.0, 2.0]))
    _rule6(q, t, v, a, np.array([1.0, 1.0]), np.array([2.0, 2.0]))
    assert t[-1] == pytest.approx(2 * np.sqrt(0.01 / 2.0)) and (v == 0).all()


def _toppra_duration(q: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> float:
    """toppra's (TOPP-RA) time-optimal duration, rest to rest, along a cubic spline through q."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    path = toppra.SplineInterpolator(s / s[-1], q)
    limits = [
        toppra.constraint.JointVelocityConstraint(np.stack([-vmax, vmax], axis=1)),
        toppra.constraint.JointAccelerationConstraint(np.stack([-amax, amax], axis=1)),
    ]
    algo = toppra.algorithm.TOPPRA(limits, path, gridpoints=np.linspace(0, 1, 801), solver_wrapper="seidel")
    return float(algo.compute_trajectory(0.0, 0.0).duration)


@pytest.mark.parametrize("shape", ["arc", "wave"])
def test_a_curved_path_takes_about_toppras_time(shape: str) -> None:
    """A maintained time-optimal parameterisation (toppra) as the independent reference on curved
    joint paths, points 0.01 apart as a plan's are: the discrete timing keeps rule 6 and is within
    2% of toppra's least time (slower than the continuous optimum only by its
    stricter mean bounds between points; far faster would mean a limit broken between them)."""
    u = np.linspace(0.0, 1.0, 600)
    if shape == "arc":
        q = np.stack([1.5 * np.cos(3 * u), 1.5 * np.sin(3 * u), 0.5 * u], axis=1)
    else:
        q = np.stack([2.0 * u, 0.4 * np.sin(8 * u), 0.3 * np.cos(5 * u)], axis=1)
    vmax, amax = np.array([1.0, 0.8, 1.2]), np.array([2.0, 1.5, 2.5])
    t, v, a = time_plan(q, _stops(len(q), []), vmax, amax)
    _rule6(q, t, v, a, vmax, amax)
    reference = _toppra_duration(q, vmax, amax)
    assert 0.98 * reference <= t[-1] <= 1.02 * reference, (t[-1], reference)
