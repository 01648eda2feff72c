"""Timing a fixed joint path under velocity and acceleration limits (TOPP-RA, toppra).

The geometry is never changed: the plan's points are the knots of cubic splines in joint space
(parameter: chord length), and only when each knot is reached is chosen. The path is cut at its
stops (task points of a point-to-point task, the mode changes, the ends); each section's spline
is clamped (zero derivative at its ends), so the joints come to rest at every stop, and the
sections are laid end to end, a tiny gap between them, as one path for one toppra solve (its
cost is a fixed part per call plus a part per gridpoint). toppra solves the time-optimal
parameterisation on a subset of the knots; the knots between gridpoints get the constant path
acceleration toppra assumes there. Every knot's velocity and acceleration (a stop's on both
sides), and the mean velocity between consecutive knots, are then checked against the limits:
knots that break them become gridpoints and the path is solved again; what is left is removed by
slowing each section that breaks one uniformly (its time scaled by k: velocities / k,
accelerations / k^2; at its stops the joints are at rest either way), so the limits hold
exactly on the points returned.
"""

from __future__ import annotations

import itertools
import logging
from typing import Any

import numpy as np

from .plan_path import PlanError

GRIDPOINTS = 16  # toppra gridpoints per section at first (plus the knots where the path bends most)
PASSES = 2  # solves at most: a second adds the knots that broke a limit by more than REDO
REDO = 1.2  # (time scale squared); what is left is removed by slowing its sections uniformly
BEND = 8.0  # knots bending more than this times the median are gridpoints (with their neighbours)
SLACK = 1 - 1e-9  # limits are met with this margin, against rounding
GAP = 1e-9  # between sections on the path, relative to its length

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
    sharp = sharp[np.argsort(-bend[sharp])][:GRIDPOINTS]
    near = (sharp[:, None] + np.arange(-1, 2)[None]).ravel()
    return np.unique(np.clip(np.concatenate([[0, n - 1], spread, near]), 0, n - 1))


def constraints(vmax: np.ndarray, amax: np.ndarray) -> list:
    """toppra's joint velocity and acceleration constraints (made once per plan: their
    constructors format their limits into strings)."""
    import toppra.constraint as tc

    vel = tc.JointVelocityConstraint(np.stack([-vmax, vmax], axis=1) * SLACK)
    acc = tc.JointAccelerationConstraint(
        np.stack([-amax, amax], axis=1) * SLACK, discretization_scheme=tc.DiscretizationType.Interpolation
    )
    return [vel, acc]


def _solve(path, s: np.ndarray, grid: np.ndarray, limits: list) -> np.ndarray:
    """Path speed (ds/dt) at the gridpoints s[grid], from rest to rest."""
    import toppra.algorithm

    algo = toppra.algorithm.TOPPRA(limits, path, gridpoints=s[grid], solver_wrapper="seidel")
    _, sd, _, _ = algo.compute_parameterization(0.0, 0.0, return_data=True)
    if sd is None or not np.isfinite(sd).all():
        raise PlanError("the time parameterisation (toppra) found no feasible timing")
    return np.maximum(sd, 0.0)


def _knots(
    s: np.ndarray, gs: np.ndarray, sd: np.ndarray, gaps: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time, path speed, path acceleration) at every knot, constant path acceleration between
    gridpoints gs (speeds sd there): sd(s)^2 is linear in s, t advances by 2 ds / (sd0 + sd1);
    a gap between sections (gridpoint intervals `gaps`) takes no time (the joints do not move)."""
    i = np.clip(np.searchsorted(gs, s, side="right") - 1, 0, len(gs) - 2)
    width = gs[i + 1] - gs[i]
    u = (sd[i + 1] ** 2 - sd[i] ** 2) / (2 * width)  # path acceleration of each knot's interval
    speed = np.sqrt(np.maximum(sd[i] ** 2 + 2 * u * (s - gs[i]), 0.0))
    dt_grid = 2 * np.diff(gs) / np.maximum(sd[:-1] + sd[1:], 1e-300)
    dt_grid[gaps] = 0.0
    t_grid = np.concatenate([[0.0], np.cumsum(dt_grid)])
    with np.errstate(invalid="ignore", divide="ignore"):
        dt = np.where(s > gs[i], 2 * (s - gs[i]) / (sd[i] + speed), 0.0)
    return t_grid[i] + dt, speed, u


class _Sections:
    """The plan's sections as one toppra path: section k's clamped spline over [o_k, o_k + L_k],
    the next one GAP further on (a point in a gap evaluates to the section's end, at rest)."""

    def __init__(self, splines: list, offsets: np.ndarray, lengths: np.ndarray, dof: int) -> None:
        self.splines, self.offsets, self.lengths, self._dof = splines, offsets, lengths, dof

    def __call__(self, s: Any, order: int = 0) -> np.ndarray:
        s = np.atleast_1d(np.asarray(s, dtype=float))
        k = np.clip(np.searchsorted(self.offsets, s, side="right") - 1, 0, len(self.offsets) - 1)
        local = np.clip(s - self.offsets[k], 0.0, self.lengths[k])
        out = np.zeros((len(s), self._dof))
        for sec in np.unique(k):
            rows = k == sec
            out[rows] = self.splines[sec](local[rows], order)
        return out

    @property
    def dof(self) -> int:
        return self._dof

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([self.offsets[0], self.offsets[-1] + self.lengths[-1]])

    @property
    def waypoints(self) -> None:
        return None


def time_plan(
    q: np.ndarray, stops: np.ndarray, vmax: np.ndarray, amax: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time, velocities, accelerations) at each point of the plan's joint path q, at rest at every
    stop (stops[i]: point i is one; the first and last points are); points repeating the previous
    one get its time (a mode change)."""
    from scipy.interpolate import CubicSpline

    at = np.flatnonzero(stops)
    times, vel, acc = np.zeros(len(q)), np.zeros_like(q), np.zeros_like(q)
    sections = []  # (first point, last point, unique-knot rows, local s)
    for i0, i1 in itertools.pairwise(at):
        step = np.linalg.norm(np.diff(q[i0 : i1 + 1], axis=0), axis=1)
        rows = i0 + np.flatnonzero(np.concatenate([[True], step > 0]))
        if len(rows) < 2:
            continue
        s = np.concatenate([[0.0], np.cumsum(step[step > 0])])
        if not (np.diff(s) > 0).all():
            raise PlanError("internal: two points of the plan are within rounding of each other")
        sections.append((i0, i1, rows, s))
    if not sections:
        return times, vel, acc
    gap = GAP * max(1.0, sum(sec[3][-1] for sec in sections))
    lengths = np.array([sec[3][-1] for sec in sections])
    offsets = np.concatenate([[0.0], np.cumsum(lengths + gap)[:-1]])
    splines = [CubicSpline(s, q[rows], bc_type="clamped") for _, _, rows, s in sections]
    path = _Sections(splines, offsets, lengths, q.shape[1])
    s_all = np.concatenate([o + sec[3] for o, sec in zip(offsets, sections, strict=True)])
    sec_of = np.concatenate([np.full(len(sec[3]), k) for k, sec in enumerate(sections)])
    d1 = np.concatenate([sp(sec[3], 1) for sp, sec in zip(splines, sections, strict=True)])
    d2 = np.concatenate([sp(sec[3], 2) for sp, sec in zip(splines, sections, strict=True)])
    knots = np.concatenate([q[sec[2]] for sec in sections])
    grid = np.unique(np.concatenate([
        _gridpoints(sec[3], d2[sec_of == k]) + np.flatnonzero(sec_of == k)[0] for k, sec in enumerate(sections)
    ]))  # fmt: skip
    limits = constraints(vmax, amax)
    gaps = np.flatnonzero(np.diff(sec_of[grid]) != 0)  # gridpoint intervals that are a gap
    for _ in range(PASSES):
        sd = _solve(path, s_all, grid, limits)
        t, speed, u = _knots(s_all, s_all[grid], sd, gaps)
        v, a = d1 * speed[:, None], d1 * u[:, None] + d2 * speed[:, None] ** 2
        ratio = _ratios(knots, t, v, a, vmax, amax, sec_of)
        broke = np.flatnonzero(ratio > REDO)
        if len(broke) == 0 or len(grid) == len(s_all):
            break
        grid = np.union1d(grid, broke)
        gaps = np.flatnonzero(np.diff(sec_of[grid]) != 0)
    # slow each section that still breaks a limit (its stops are at rest: the others keep theirs)
    worst = np.zeros(len(sections))
    np.maximum.at(worst, sec_of, ratio)
    scale = np.where(worst > 1.0, np.sqrt(worst) * (1 + 1e-9), 1.0)
    first = np.array([np.flatnonzero(sec_of == k)[0] for k in range(len(sections))])
    last = np.array([np.flatnonzero(sec_of == k)[-1] for k in range(len(sections))])
    begin = np.concatenate([[0.0], np.cumsum(scale * (t[last] - t[first]))[:-1]])  # gaps take no time
    f = scale[sec_of]
    t = begin[sec_of] + (t - t[first][sec_of]) * f
    v, a = v / f[:, None], a / f[:, None] ** 2
    for k, (i0, i1, rows, _) in enumerate(sections):  # each point takes its knot's values
        owner = np.searchsorted(rows, np.arange(i0, i1 + 1), side="right") - 1
        pick = first[k] + owner
        times[i0 : i1 + 1] = t[pick]
        repeat = np.concatenate([[False], np.diff(owner) == 0])  # a point repeating its knot: at rest
        vel[i0 : i1 + 1] = np.where(repeat[:, None], 0.0, v[pick])
        acc[i0 : i1 + 1] = np.where(repeat[:, None], 0.0, a[pick])  # a stop: the acceleration it leaves with
    _carry(times)
    return times, vel, acc


def _carry(times: np.ndarray) -> None:
    """Points outside every section (between two stops with no motion) keep the time reached."""
    for i in range(1, len(times)):
        if times[i] < times[i - 1]:
            times[i] = times[i - 1]


def _ratios(
    q: np.ndarray, t: np.ndarray, vel: np.ndarray, acc: np.ndarray, vmax: np.ndarray, amax: np.ndarray,
    section: np.ndarray,
) -> np.ndarray:
    """Per knot, the time scale squared that would bring it within the limits (<= 1: within): the
    square of the velocity ratio (its own, and the mean velocity to the next knot of its section),
    the acceleration ratio (acceleration scales as 1 / k^2)."""
    v = (np.abs(vel) / vmax).max(axis=1)
    a = (np.abs(acc) / amax).max(axis=1)
    dt = np.diff(t)
    same = np.diff(section) == 0
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(dt > 0, (np.abs(np.diff(q, axis=0)) / vmax).max(axis=1) / dt, np.inf)
    m = np.concatenate([np.where(same, mean, 0.0), [0.0]])
    return np.maximum(np.maximum(v, m) ** 2, a) / SLACK
