"""Timing a fixed joint path under velocity and acceleration limits (TOPP-RA, toppra).

The geometry is never changed: the plan's points are the knots of cubic splines in joint space
(parameter: chord length; end derivatives: the end chords', so toppra's limits bite at a stop),
and only when each knot is reached is chosen. The path is cut at its stops (task points of a
point-to-point task, the mode changes, the ends); the sections are laid end to end, a tiny gap
between them, as one path for one toppra solve (a fixed cost per call plus a part per
gridpoint), the path speed held at zero at every stop. toppra solves on a subset of the knots;
the knots between gridpoints get the constant path acceleration toppra assumes there. Every
knot's velocity and acceleration, and the mean velocity and mean acceleration to the next knot
(differences over the time between), are then checked: knots that break one become gridpoints,
those that already were get their limits tightened by the ratio, and the path is solved again
(PASSES in all); what is left is removed by slowing each section that breaks one uniformly (time
x f: velocities / f, accelerations and their means / f^2; at its stops the joints are at rest
either way), so the limits hold exactly on the points returned. Time is solved in units of
1 / max(vmax) (toppra's tolerances are absolute). Where toppra finds no timing the sections are
solved in chunks, then alone, then by a fallback timing that always exists; two-point sections
are timed in closed form.
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from .plan_cells import PlanError, check_budget

GRIDPOINTS = 16  # toppra gridpoints per section at first (plus the knots where the path bends most)
PASSES = 4  # solves at most: each adds the knots that broke a limit as gridpoints (with the next one)
# and tightens the limits of those already solved on; what is left is removed by slowing the
# section uniformly
REDO = 1.1  # a section is solved again while a knot's ratio (a time scale squared) exceeds it
BEND = 8.0  # knots bending more than this times the median are gridpoints (with their neighbours)
SLACK = 1 - 1e-9  # limits are met with this margin, against rounding
GAP = 1e-9  # between sections on the path, relative to its length
REST = 1e-12  # sd^2 bound at a stop between sections (time in units of 1 / max vmax)
CHUNK = 16  # sections solved together after a solve of all of them failed
MARGIN = 1e-7  # a slowed section's margin below the limits (times are rounded after)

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
    constructors format their limits into strings). Both read two arrays over the gridpoints
    they are given, set before each solve: `rest` (bool: the path speed held at zero, the stops
    between sections laid end to end) and `tight` (>= 1: the knot's limits divided by it, as a
    time scale squared: sd^2 bound / tight, acceleration limit / tight), where a knot still broke
    a limit between gridpoints."""
    import toppra.constraint as tc
    from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

    class Velocity(tc.JointVelocityConstraint):
        rest: np.ndarray | None = None
        tight: np.ndarray | None = None

        def compute_constraint_params(self, path, gridpoints):
            out = list(super().compute_constraint_params(path, gridpoints))
            xbound = out[-1]
            if self.tight is not None:
                xbound[:, 1] /= self.tight
            if self.rest is not None:
                # x = sd^2 in [0, REST]: at rest there (to rounding: an exact [0, 0] between
                # sections fails toppra's forward pass on long plans)
                xbound[self.rest, 0], xbound[self.rest, 1] = 0.0, np.minimum(xbound[self.rest, 1], REST)
            return tuple(out)

    class Acceleration(tc.JointAccelerationConstraint):
        tight: np.ndarray | None = None

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            if self.tight is None:
                return super().compute_constraint_params(path, gridpoints, *args, **kwargs)
            dof = path.dof
            ps = path(gridpoints, order=1).reshape(-1, dof) * self.tight[:, None]
            pss = path(gridpoints, order=2).reshape(-1, dof) * self.tight[:, None]
            f = np.concatenate([np.eye(dof), -np.eye(dof)])
            g = np.concatenate([self.alim[:, 1], -self.alim[:, 0]])
            return canlinear_colloc_to_interpolate(ps, pss, np.zeros_like(ps), f, g, None, None, gridpoints,
                                                   identical=True)  # fmt: skip

    vel = Velocity(np.stack([-vmax, vmax], axis=1) * SLACK)
    interpolation = tc.DiscretizationType.Interpolation
    acc = Acceleration(np.stack([-amax, amax], axis=1) * SLACK, discretization_scheme=interpolation)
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


@dataclass
class _Section:
    """Points i0..i1 of the plan between two stops: its distinct knots (`rows`), their chord
    length s, the clamped spline's q' and q'' there (None for a section of two knots)."""

    i0: int
    i1: int
    rows: np.ndarray
    s: np.ndarray
    spline: Any = None
    d1: np.ndarray | None = None
    d2: np.ndarray | None = None


def _sections(q: np.ndarray, stops: np.ndarray) -> list[_Section]:
    from scipy.interpolate import CubicSpline

    out = []
    for i0, i1 in itertools.pairwise(np.flatnonzero(stops).tolist()):
        step = np.linalg.norm(np.diff(q[i0 : i1 + 1], axis=0), axis=1)
        rows = i0 + np.flatnonzero(np.concatenate([[True], step > 0]))
        if len(rows) < 2:
            continue
        s = np.concatenate([[0.0], np.cumsum(step[step > 0])])
        if not (np.diff(s) > 0).all():
            raise PlanError("internal: two points of the plan are within rounding of each other")
        sec = _Section(i0, i1, rows, s)
        if len(rows) > 2:
            # the end derivatives are the end chords' directions (|q'| = 1 as the chord-length
            # parameter has it): the joints are at rest at a stop by the path speed (zero there),
            # never by a spline whose derivative vanishes, which would leave toppra's limits there
            # nothing to hold
            ends = ((1, (q[rows[1]] - q[rows[0]]) / s[1]), (1, (q[rows[-1]] - q[rows[-2]]) / (s[-1] - s[-2])))
            sec.spline = CubicSpline(s, q[rows], bc_type=ends)
            sec.d1, sec.d2 = sec.spline(s, 1), sec.spline(s, 2)
        out.append(sec)
    return out


def _toppra(secs: list[_Section], q: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> list[tuple]:
    """(local time, path speed, path acceleration) at each knot of each section, by one toppra
    solve over the sections laid end to end, at rest at each one's ends; then, up to PASSES in
    all, one solve over the sections that still break a limit by more than REDO, with the knots that broke it as
    gridpoints (and the next), their limits tightened where they already were (the others keep
    their timing: a pass costs what is left to fix). PlanError (or toppra's own error) when the
    first solve finds no timing; a later one that fails leaves its sections as they were."""
    limits = constraints(vmax, amax)
    grids = [_gridpoints(sec.s, sec.d2) for sec in secs]  # per section, local knot indices
    tights = [np.ones(len(sec.s)) for sec in secs]
    out: list[tuple] = [()] * len(secs)
    active = list(range(len(secs)))
    for npass in range(PASSES):
        sub = [secs[k] for k in active]
        try:
            got = _solve_sections(sub, [grids[k] for k in active], [tights[k] for k in active], q, limits)
        except Exception:
            if npass == 0:
                raise
            break  # what the earlier passes found stands (the uniform slowing makes it valid)
        still = []
        for k, (t, speed, u, ratio) in zip(active, got, strict=True):
            out[k] = (t, speed, u)
            over = np.flatnonzero(ratio > 1.0)
            if ratio.max(initial=0.0) <= REDO:
                continue  # within the limits, or slowed uniformly by at most sqrt(REDO)
            # a knot already solved on that still breaks a limit (toward the next knot: a mean):
            # its interval's limits tightened by the ratio; the others become gridpoints
            hit = over[np.isin(over, grids[k])]
            tights[k][hit] *= ratio[hit]
            nxt = np.minimum(hit + 1, len(ratio) - 1)
            tights[k][nxt] = np.maximum(tights[k][nxt], tights[k][hit])
            grids[k] = np.union1d(grids[k], np.concatenate([over, np.minimum(over + 1, len(ratio) - 1)]))
            still.append(k)
        active = still
        if not active:
            break
    return out


def _solve_sections(
    secs: list[_Section], grids: list[np.ndarray], tights: list[np.ndarray], q: np.ndarray, limits: list
) -> list[tuple]:
    """One toppra solve of the sections laid end to end on their gridpoints (local indices),
    limits tightened by `tights`: per section (local time, path speed, path acceleration, the
    knots' ratios to the limits)."""
    vmax, amax = limits[0].vlim[:, 1] / SLACK, limits[1].alim[:, 1] / SLACK
    gap = GAP * max(1.0, sum(sec.s[-1] for sec in secs))
    lengths = np.array([sec.s[-1] for sec in secs])
    offsets = np.concatenate([[0.0], np.cumsum(lengths + gap)[:-1]])
    path = _Sections([sec.spline for sec in secs], offsets, lengths, q.shape[1])
    s_all = np.concatenate([o + sec.s for o, sec in zip(offsets, secs, strict=True)])
    sec_of = np.concatenate([np.full(len(sec.s), k) for k, sec in enumerate(secs)])
    d1 = np.concatenate([sec.d1 for sec in secs])
    d2 = np.concatenate([sec.d2 for sec in secs])
    knots = np.concatenate([q[sec.rows] for sec in secs])
    first = np.concatenate([[0], np.cumsum([len(sec.s) for sec in secs])[:-1]])
    grid = np.concatenate([g + first[k] for k, g in enumerate(grids)])
    rest = np.zeros(len(s_all), dtype=bool)
    rest[first] = True
    rest[np.concatenate([first[1:], [len(s_all)]]) - 1] = True
    tight = np.concatenate(tights)
    gaps = np.flatnonzero(np.diff(sec_of[grid]) != 0)  # gridpoint intervals that are a gap
    limits[0].rest, limits[0].tight, limits[1].tight = rest[grid], tight[grid], tight[grid]
    sd = _solve(path, s_all, grid, limits)
    t, speed, u = _knots(s_all, s_all[grid], sd, gaps)
    if not (np.isfinite(t).all() and np.isfinite(speed).all() and np.isfinite(u).all()):
        raise PlanError("the time parameterisation (toppra) gave non-finite times")
    v, a = d1 * speed[:, None], d1 * u[:, None] + d2 * speed[:, None] ** 2
    ratio = _ratios(knots, t, v, a, vmax, amax, sec_of)
    cut = first[1:]
    return [(tk - tk[0], sk, uk, rk) for tk, sk, uk, rk in zip(
        np.split(t, cut), np.split(speed, cut), np.split(u, cut), np.split(ratio, cut), strict=True)]  # fmt: skip


def _fallback(sec: _Section, vmax: np.ndarray, amax: np.ndarray) -> tuple:
    """A timing that always exists, for a section toppra could not time: the path speed capped
    at each knot by the velocity limits (and by the curvature term |q''| sd^2 <= amax / 2), the
    path acceleration by the smallest amax / |q'|, from rest to rest by a forward and a backward
    pass (sd^2 linear between knots); whatever it still breaks is removed by the uniform slowing
    after."""
    with np.errstate(divide="ignore", invalid="ignore"):
        cap = np.min(np.where(np.abs(sec.d1) > 0, (vmax / np.abs(sec.d1)) ** 2, np.inf), axis=1)
        cap = np.minimum(cap, np.min(np.where(np.abs(sec.d2) > 0, amax / (2 * np.abs(sec.d2)), np.inf), axis=1))
    cap = np.where(np.isfinite(cap), cap, float(np.min(vmax)) ** 2)
    cap[0] = cap[-1] = 0.0
    u_max = float(np.min(amax / max(float(np.abs(sec.d1).max()), 1e-300)))
    x, ds = cap.copy(), np.diff(sec.s)
    for i in range(len(x) - 1):
        x[i + 1] = min(x[i + 1], x[i] + 2 * u_max * ds[i])
    for i in range(len(x) - 2, -1, -1):
        x[i] = min(x[i], x[i + 1] + 2 * u_max * ds[i])
    sd = np.sqrt(np.maximum(x, 0.0))
    t, speed, u = _knots(sec.s, sec.s, sd, np.zeros(0, dtype=np.int64))
    return t, speed, u


def _two_knots(dq: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest to rest between two points in closed form: every joint q0 + dq * sigma(t), sigma
    accelerating at 4 / T^2 for T / 2 then decelerating (peak velocity 2 dq / T), T the least
    time within both limits: (times, velocities, accelerations) of the two points."""
    T = float(max(np.max(2 * np.sqrt(np.abs(dq) / amax)), np.max(2 * np.abs(dq) / vmax)))
    acc = 4 * dq / T**2
    return np.array([0.0, T]), np.zeros((2, len(dq))), np.stack([acc, -acc])


def _solve_halving(
    secs: list[_Section], ks: list[int], q: np.ndarray, vmax: np.ndarray, amax: np.ndarray, timed: dict[int, tuple]
) -> None:
    """timed[k] for each section k of ks: one toppra solve for them all; where it fails, each
    chunk of CHUNK sections solved alone, and in a chunk that fails each section alone (so a
    section toppra cannot time costs two solves more, not one per section of the plan);
    a section that fails alone gets the fallback timing (every section is timed)."""
    if not ks:
        return
    check_budget()
    try:
        timed.update(zip(ks, _toppra([secs[k] for k in ks], q, vmax, amax), strict=True))
        return
    except Exception as e:  # toppra raises its own errors, and numpy's
        logging.getLogger(__name__).info("toppra failed on %d section(s): %s", len(ks), e)
    if len(ks) == 1:
        logging.getLogger(__name__).info("fallback: %d knots, length %g", len(secs[ks[0]].s), secs[ks[0]].s[-1])
        timed[ks[0]] = _fallback(secs[ks[0]], vmax, amax)
        return
    size = CHUNK if len(ks) > CHUNK else 1
    for i in range(0, len(ks), size):
        _solve_halving(secs, ks[i : i + size], q, vmax, amax, timed)


def time_plan(
    q: np.ndarray, stops: np.ndarray, vmax: np.ndarray, amax: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time, velocities, accelerations) at each point of the plan's joint path q, at rest at every
    stop (stops[i]: point i is one; the first and last points are); points repeating the previous
    one get its time and state (a mode change, a repeated task point).

    Time is solved in units of 1 / max(vmax) (limits vmax / lam, amax / lam^2, lam = max(vmax)),
    so toppra's absolute tolerances meet numbers near 1 whatever the request's limits."""
    lam = float(np.max(vmax))
    vn, an = vmax / lam, amax / lam**2
    times, vel, acc = np.zeros(len(q)), np.zeros_like(q), np.zeros_like(q)
    secs = _sections(q, stops)
    if not secs:
        return times, vel, acc
    timed: dict[int, tuple] = {}
    long = [k for k, sec in enumerate(secs) if sec.spline is not None]
    _solve_halving(secs, long, q, vn, an, timed)
    begin = 0.0
    for k, sec in enumerate(secs):
        if sec.spline is None:
            t, v, a = _two_knots(q[sec.rows[1]] - q[sec.rows[0]], vn, an)
        else:
            t, speed, u = timed[k]
            v, a = sec.d1 * speed[:, None], sec.d1 * u[:, None] + sec.d2 * speed[:, None] ** 2
            v[0] = v[-1] = 0.0  # at rest at its stops (the spline is clamped there)
        # slow the section uniformly (time x f: velocities / f, accelerations / f^2) to the limits
        worst = float(_ratios(q[sec.rows], t, v, a, vn, an, np.zeros(len(t), dtype=np.int64)).max())
        f = np.sqrt(worst) * (1 + MARGIN) if worst > 1.0 or not np.isfinite(worst) else 1.0
        if not np.isfinite(f):
            raise PlanError("the timing of a section is not finite")
        t, v, a = t * f, v / f, a / f**2
        owner = np.searchsorted(sec.rows, np.arange(sec.i0, sec.i1 + 1), side="right") - 1
        times[sec.i0 : sec.i1 + 1] = begin + t[owner]  # a point repeating its knot: its time and state
        vel[sec.i0 : sec.i1 + 1] = v[owner]
        acc[sec.i0 : sec.i1 + 1] = a[owner]  # a stop: the acceleration it leaves with
        begin += float(t[-1])
    _carry(times)
    return times / lam, vel * lam, acc * lam**2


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
    the acceleration ratio (its own, and the mean acceleration to the next knot: the difference of
    velocities over the time between; an acceleration scales as 1 / k^2)."""
    v = (np.abs(vel) / vmax).max(axis=1)
    a = (np.abs(acc) / amax).max(axis=1)
    dt = np.diff(t)
    same = np.diff(section) == 0
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(dt > 0, (np.abs(np.diff(q, axis=0)) / vmax).max(axis=1) / dt, np.inf)
        mean_a = np.where(dt > 0, (np.abs(np.diff(vel, axis=0)) / amax).max(axis=1) / dt, np.inf)
    m = np.concatenate([np.where(same, mean, 0.0), [0.0]])
    ma = np.concatenate([np.where(same, mean_a, 0.0), [0.0]])
    return np.maximum(np.maximum(v, m) ** 2, np.maximum(a, ma)) / SLACK
