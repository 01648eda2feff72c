"""Timing a fixed joint path under velocity and acceleration limits (TOPP-RA, toppra).

The geometry is never changed: the plan's points are the knots of a cubic spline in joint
space (parameter: chord length), and only when each knot is reached is chosen. The path is cut
at its stops (task points of a point-to-point task, the mode changes, the ends), each section
timed from rest to rest. toppra solves the time-optimal parameterisation on a subset of the
knots (its cost grows with their number); the knots between gridpoints get the constant path
acceleration toppra assumes there. Every knot's velocity and acceleration, and the mean
velocity between consecutive knots, are then checked against the limits: knots that break them
become gridpoints and the section is solved again; what is left is removed by slowing the
section uniformly (time scaled by k: velocities / k, accelerations / k^2), so the limits hold
exactly on the points returned.
"""

from __future__ import annotations

import logging

import numpy as np

from .plan_path import PlanError

GRIDPOINTS = 40  # toppra gridpoints per section at first (plus the knots where the path bends most)
PASSES = 2  # solves per section at most: a second adds the knots that broke a limit by more than REDO
REDO = 1.2  # (time scale squared); what is left is removed by slowing the section uniformly
BEND = 4.0  # knots bending more than this times the median are gridpoints (with their neighbours)
SLACK = 1 - 1e-9  # limits are met with this margin, against rounding

logging.getLogger("toppra").setLevel(logging.WARNING)


def _gridpoints(s: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """Knot indices toppra solves on: about GRIDPOINTS spread along s, the ends, and the knots
    where the spline bends hard (corners of the pose path, where the speed must drop) with their
    neighbours (a cubic spline rings for a knot or two around a corner)."""
    n = len(s)
    if n <= GRIDPOINTS + 2:
        return np.arange(n)
    spread = np.searchsorted(s, np.linspace(s[0], s[-1], GRIDPOINTS))
    bend = np.linalg.norm(qdd, axis=1)
    sharp = np.flatnonzero(bend > BEND * np.median(bend))
    sharp = sharp[np.argsort(-bend[sharp])][: 2 * GRIDPOINTS]
    near = (sharp[:, None] + np.arange(-1, 2)[None]).ravel()
    return np.unique(np.clip(np.concatenate([[0, n - 1], spread, near]), 0, n - 1))


def _solve(path, s: np.ndarray, grid: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> np.ndarray:
    """Path speed (ds/dt) at the gridpoints s[grid], from rest to rest."""
    import toppra
    import toppra.algorithm
    import toppra.constraint as tc

    vel = tc.JointVelocityConstraint(np.stack([-vmax, vmax], axis=1) * SLACK)
    acc = tc.JointAccelerationConstraint(
        np.stack([-amax, amax], axis=1) * SLACK, discretization_scheme=tc.DiscretizationType.Interpolation
    )
    algo = toppra.algorithm.TOPPRA([vel, acc], path, gridpoints=s[grid], solver_wrapper="seidel")
    _, sd, _, _ = algo.compute_parameterization(0.0, 0.0, return_data=True)
    if sd is None or not np.isfinite(sd).all():
        raise PlanError("the time parameterisation (toppra) found no feasible timing")
    return np.maximum(sd, 0.0)


def _knots(s: np.ndarray, gs: np.ndarray, sd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time, path speed, path acceleration) at every knot, constant path acceleration between
    gridpoints gs (speeds sd there): sd(s)^2 is linear in s, t advances by 2 ds / (sd0 + sd1)."""
    i = np.clip(np.searchsorted(gs, s, side="right") - 1, 0, len(gs) - 2)
    width = gs[i + 1] - gs[i]
    u = (sd[i + 1] ** 2 - sd[i] ** 2) / (2 * width)  # path acceleration of each knot's interval
    speed = np.sqrt(np.maximum(sd[i] ** 2 + 2 * u * (s - gs[i]), 0.0))
    dt_grid = 2 * np.diff(gs) / np.maximum(sd[:-1] + sd[1:], 1e-300)
    t_grid = np.concatenate([[0.0], np.cumsum(dt_grid)])
    with np.errstate(invalid="ignore", divide="ignore"):
        dt = np.where(s > gs[i], 2 * (s - gs[i]) / (sd[i] + speed), 0.0)
    return t_grid[i] + dt, speed, u


def time_section(q: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time from the section's start, velocities, accelerations) at each of its points q, from
    rest to rest; repeated points get the time of the first."""
    step = np.linalg.norm(np.diff(q, axis=0), axis=1)
    new = np.concatenate([[True], step > 0])
    knots = q[new]
    n = len(q)
    if len(knots) < 2:
        return np.zeros(n), np.zeros_like(q), np.zeros_like(q)
    import toppra

    s = np.concatenate([[0.0], np.cumsum(step[step > 0])])
    if not (np.diff(s) > 0).all():
        raise PlanError("internal: two points of the plan are within rounding of each other")
    path = toppra.SplineInterpolator(s, knots)
    d1, d2 = path(s, 1), path(s, 2)
    grid = _gridpoints(s, d2)
    for _ in range(PASSES):
        sd = _solve(path, s, grid, vmax, amax)
        t, speed, u = _knots(s, s[grid], sd)
        vel, acc = d1 * speed[:, None], d1 * u[:, None] + d2 * speed[:, None] ** 2
        ratio = _ratios(knots, t, vel, acc, vmax, amax)
        broke = np.flatnonzero(ratio > REDO)
        if len(broke) == 0 or len(grid) == len(s):
            break
        grid = np.union1d(grid, broke)
    k = max(1.0, float(np.sqrt(max(ratio.max(), 0.0))) if ratio.max() > 1.0 else 1.0)
    if k > 1.0:  # slow the whole section: time x k, velocity / k, acceleration / k^2
        k *= 1 + 1e-9
        t, vel, acc = t * k, vel / k, acc / k**2
    first = np.cumsum(new) - 1  # each point's knot
    return t[first], np.where(new[:, None], vel[first], 0.0), np.where(new[:, None], acc[first], 0.0)


def _ratios(
    q: np.ndarray, t: np.ndarray, vel: np.ndarray, acc: np.ndarray, vmax: np.ndarray, amax: np.ndarray
) -> np.ndarray:
    """Per knot, the time scale squared that would bring it within the limits (<= 1: within): the
    square of the velocity ratio (its own, and the mean velocity to the next knot), the
    acceleration ratio (acceleration scales as 1 / k^2)."""
    v = (np.abs(vel) / vmax).max(axis=1)
    a = (np.abs(acc) / amax).max(axis=1)
    dt = np.diff(t)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(dt > 0, (np.abs(np.diff(q, axis=0)) / vmax).max(axis=1) / dt, np.inf)
    m = np.concatenate([mean, [0.0]])
    return np.maximum(np.maximum(v, m) ** 2, a) / SLACK
