"""Motion plans: the "how" of a feasible answer, as a certified, timed joint trajectory.

A plan is a list of points (time, pose, joints, velocities, accelerations, working mode, det A
sign, task point) such that (issue 25):
1. times start at 0, never decrease, end at the duration;
2. each point's joints are the configuration of its pose in its working mode, valid, with det A
   of its sign;
3. between consecutive points of one mode the straight pose segment is proven valid in that mode
   with that sign (plan_path.py within aspects, plan_transition.py to a transition, the tracked
   boxes of a continuous answer); a mode changes only between two points with the same pose and
   joints, a verified transition configuration;
4. consecutive points differ by at most 0.01 in every joint (plan_densify.py);
5. task point k appears, in order, with the answer's witness k as its joints; a continuous plan
   follows the curve, in the tracking mode;
6. velocities, accelerations and the mean velocity between points are within the limits
   (plan_timing.py: a discrete timing that meets them by construction, compiled).
Angles (joints and a periodic phi) are unwrapped along the plan: continuous, equal modulo 2 pi
to the configurations they stand for.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import QueryError
from ..mechanisms.mechanism import angular_joints, mode_name, sign_name
from ..regions.model import RegionModel
from .curves import Curve
from .locate import anchor
from .plan_cells import (
    PlanBudget,
    aspect_cells,
    budget,
    check_budget,
    full_necks,
    graph_for,
    nearest_copy,
    periods,
    prepare,
)
from .plan_densify import MAX_POINTS, densify, densify_along
from .plan_path import End, PlanError, path_in_aspect
from .plan_points import point_dicts
from .plan_straight import prove_straight
from .plan_timing import time_plan
from .plan_transition import Crossing, crossing

SECONDS = 10.0  # planning budget of one request (the service's FEASIBILITY_REQUEST_SECONDS): the model-wide
# builds a first plan needs (cell graphs, landmarks, branch-change proofs), the geometry and the timing
DEFAULT_VELOCITY, DEFAULT_ACCELERATION = 1.0, 2.0
# a limit's range (rad/s, rad/s^2, or length units): beyond it no actuator; inside it the timing
# is tested at the corners (tests/test_plan.py)
MIN_LIMIT, MAX_LIMIT = 1e-3, 1e3

__all__ = ["PlanError", "PlanLimits", "plan_continuous", "plan_limits", "plan_point_to_point"]


@dataclass(frozen=True)
class PlanLimits:
    """Per actuated joint: |velocity| and |acceleration| limits (rad/s, rad/s^2, or length units)."""

    velocity: np.ndarray
    acceleration: np.ndarray


def plan_limits(spec: Any, n_joints: int, field: str = "plan") -> PlanLimits:
    """PlanLimits from a request's `plan` object ({} or None: the defaults); QueryError naming
    the field otherwise."""
    spec = {} if spec is None else spec
    if not isinstance(spec, dict):
        raise QueryError(field, "must be an object with joint_velocity and joint_acceleration")
    unknown = set(spec) - {"joint_velocity", "joint_acceleration"}
    if unknown:
        raise QueryError(f"{field}.{sorted(unknown)[0]}", "unknown field")
    out = []
    for key, default in (("joint_velocity", DEFAULT_VELOCITY), ("joint_acceleration", DEFAULT_ACCELERATION)):
        value = spec.get(key)
        if value is None:
            out.append(np.full(n_joints, default))
            continue
        if not isinstance(value, list | tuple) or len(value) != n_joints:
            raise QueryError(f"{field}.{key}", f"needs {n_joints} values, one per actuated joint")
        if any(isinstance(x, bool) or not isinstance(x, int | float) for x in value):
            raise QueryError(f"{field}.{key}", "values must be numbers")
        arr = np.asarray(value, dtype=float)
        if not (np.isfinite(arr).all() and (arr >= MIN_LIMIT).all() and (arr <= MAX_LIMIT).all()):
            raise QueryError(f"{field}.{key}", f"values must be between {MIN_LIMIT:g} and {MAX_LIMIT:g}")
        out.append(arr)
    return PlanLimits(*out)


def with_plan(answer: dict[str, Any], make: Callable[[], dict[str, Any] | None]) -> None:
    """answer["plan"] = make() for a feasible answer, else None; when no proven plan is found (a
    PlanError), None and the reason in diagnostics.plan_unavailable."""
    answer["plan"] = None
    if not answer.get("feasible"):
        return
    try:
        answer["plan"] = make()
    except PlanError as e:
        answer["diagnostics"]["plan_unavailable"] = str(e)


@dataclass
class _Leg:
    """Consecutive points of one working mode: waypoints of proven segments (`way`), or a curve's
    proven samples (`poses`, `joints`); the joints at either end fixed where given (a witness, a
    transition configuration), the task points there."""

    aspect: int
    way: np.ndarray
    first_joints: np.ndarray
    last_joints: np.ndarray | None
    first_task: int | None
    last_task: int | None
    poses: np.ndarray | None = None
    joints: np.ndarray | None = None


def _ends(model: RegionModel, poses: np.ndarray, aspects: list[int]) -> list[End]:
    """How each configuration (pose, aspect) reaches its aspect's cells (locate.anchor)."""
    sheet = np.array([model.aspects[a].sheet for a in aspects])
    sign = np.array([model.aspects[a].sign for a in aspects])
    found, leaf, end = anchor(model, poses, sheet, sign)
    out = []
    for i, a in enumerate(aspects):
        if found[i] != a:
            raise PlanError(f"task point {i}: its configuration could not be linked to its aspect's cells")
        node = int(aspect_cells(model, a).node(leaf[i : i + 1])[0])
        out.append(End(poses[i], node, None if np.array_equal(end[i], poses[i]) else end[i]))
    return out


def _follow(previous: np.ndarray, waypoints: np.ndarray, period: np.ndarray) -> np.ndarray:
    """waypoints shifted by whole periods so that the first is the copy nearest `previous`."""
    return waypoints + (nearest_copy(previous, waypoints[0], period) - waypoints[0])


def plan_point_to_point(
    model: RegionModel, answer: dict[str, Any], limits: PlanLimits, seconds: float = SECONDS
) -> dict[str, Any]:
    """The plan of a feasible point-to-point answer: from witness to witness in the answer's
    aspects, through each branch change at its transition configuration. PlanError when no
    proven plan is found."""
    deadline = time.monotonic() + seconds
    with budget(deadline):
        try:
            return _plan_point_to_point(model, answer, limits, deadline)
        except PlanBudget as e:
            raise PlanBudget(f"{e} ({seconds:g} s)") from None


def _plan_point_to_point(
    model: RegionModel, answer: dict[str, Any], limits: PlanLimits, deadline: float
) -> dict[str, Any]:
    ids = {a.id: i for i, a in enumerate(model.aspects)}
    wit = answer["witnesses"]
    aspects = [ids[w["aspect"]] for w in wit]
    for a in sorted(set(aspects) | {x for k in range(len(wit) - 1) for t in model.crossings(
            aspects[k], aspects[k + 1]) for x in (t.a, t.b)} if aspects else set()):
        prepare(model, a)  # model-wide, built once (by the first plan through it, in its budget)
    poses = np.asarray([w["point"] for w in wit], dtype=float)
    joints = np.asarray([w["joints"] for w in wit], dtype=float)
    ends = _ends(model, poses, aspects)
    # the stretches, each in one aspect: (aspect, from, to, tree root, joints and task at both ends)
    jobs: list[tuple[int, End, End, str | None, Any, Any, int | None, int | None, bool]] = []
    here, here_joints, here_task, crossed = ends[0], joints[0], 0, False
    for k in range(len(wit) - 1):
        for t in model.crossings(aspects[k], aspects[k + 1]) if aspects[k] != aspects[k + 1] else []:
            cr = crossing(model, t)
            jobs.append((t.a, here, cr.before, "b", here_joints, cr, here_task, None, crossed))
            here, here_joints, here_task, crossed = cr.after, cr.joints, None, True
        jobs.append((aspects[k + 1], here, ends[k + 1], "a" if crossed else None, here_joints, joints[k + 1],
                     here_task, k + 1, crossed))  # fmt: skip
        here, here_joints, here_task, crossed = ends[k + 1], joints[k + 1], k + 1, False
    straight = _straight(model, [(j[0], j[1], j[2]) for j in jobs]) if jobs else []
    period = periods(model)
    legs: list[_Leg] = []
    last = poses[0]  # where the plan is, in its unwrapped frame
    for (aspect, a, b, root, first_q, to, first_task, last_task, crossed), line in zip(jobs, straight, strict=True):
        check_budget()
        way = line if line is not None else _path(model, aspect, a, b, deadline, root)
        way = _follow(last, way, period)
        if crossed:  # from the transition configuration T, where the plan is, to E first
            way = np.concatenate([last[None], way])
        if isinstance(to, Crossing):  # on to T, where the mode changes
            way = np.concatenate([way, nearest_copy(way[-1], to.point, period)[None]])
            legs.append(_Leg(aspect, way, first_q, to.joints, first_task, None))
        else:
            legs.append(_Leg(aspect, way, first_q, to, first_task, last_task))
        last = way[-1]
    if not legs:  # one task point: the plan is its configuration
        legs.append(_Leg(aspects[0], poses[:1], joints[0], joints[0], 0, 0))
    return _assemble(model, legs, limits)


def _path(model: RegionModel, aspect: int, a: End, b: End, deadline: float, root: str | None) -> np.ndarray:
    """path_in_aspect in the aspect's graph without its necks' boxes where a and b are in one piece
    of it (plan_cells.graph_for), else, or where no proven path is found there, with all of them
    (full_necks)."""
    cells = graph_for(model, aspect, a.node, b.node)
    try:
        return path_in_aspect(model, cells, a, b, deadline, root, straight=False)
    except PlanBudget:
        raise
    except PlanError:
        if cells.necks == full_necks(model):
            raise
    return path_in_aspect(model, aspect_cells(model, aspect, full_necks(model)), a, b, deadline, root, straight=False)


def _straight(model: RegionModel, stretches: list[tuple[int, End, End]]) -> list[np.ndarray | None]:
    """Per stretch (aspect, from, to): the straight segment's waypoints where it is proven (all
    stretches at once, plan_straight), else None (a path through the cells is needed)."""
    period = periods(model)
    out: list[np.ndarray | None] = [None] * len(stretches)
    p0 = np.asarray([a.pose for _, a, _ in stretches]).reshape(len(stretches), -1)
    p1 = np.asarray([nearest_copy(a.pose, b.pose, period) for _, a, b in stretches]).reshape(len(stretches), -1)
    todo = []
    for i in range(len(stretches)):
        if np.array_equal(p0[i], p1[i]):
            out[i] = p0[i : i + 1].copy()
        else:
            todo.append(i)
    if todo:
        ok = prove_straight(model, [stretches[i][0] for i in todo], p0[todo], p1[todo])
        for i, good in zip(todo, ok.tolist(), strict=True):
            if good:
                out[i] = np.stack([p0[i], p1[i]])
    return out


def plan_continuous(
    model: RegionModel, curve: Curve, tracked: Any, answer: dict[str, Any], limits: PlanLimits,
    seconds: float = SECONDS,
) -> dict[str, Any]:
    """_plan_continuous within `seconds` (PlanBudget past it)."""
    with budget(time.monotonic() + seconds):
        try:
            return _plan_continuous(model, curve, tracked, answer, limits)
        except PlanBudget as e:
            raise PlanBudget(f"{e} ({seconds:g} s)") from None


def _plan_continuous(
    model: RegionModel, curve: Curve, tracked: Any, answer: dict[str, Any], limits: PlanLimits
) -> dict[str, Any]:
    """The plan of a feasible continuous answer: along the curve itself, in the tracking mode.
    Points are taken on the curve, every proven interval's ends among them; the chord between two
    points of one interval lies in its box (convex), which the enclosures prove inside."""
    mech = model.mechanism
    asp = model.aspects[tracked.aspect]
    mode, sign = model.modes[asp.sheet], asp.sign
    cuts = np.asarray(tracked.cuts, dtype=float)
    c0, c1 = cuts[:-1], cuts[1:]

    def at(seg: np.ndarray, t: np.ndarray) -> np.ndarray:
        u = np.where(t == 1.0, c1[seg], c0[seg] + t * (c1[seg] - c0[seg]))
        return curve.at(u)

    starts = np.zeros(len(c0), dtype=bool)
    starts[0] = True
    poses, q, seg, _ = densify_along(mech, mode, sign, at, starts, angular_joints(mech))
    box = curve.enclose(c0, c1)
    lo, hi = box.lo, box.hi
    # a point at the end of interval s (its last point) is also the first of s + 1
    inside_own = np.all((lo[seg] <= poses) & (poses <= hi[seg]), axis=1)
    step_seg = seg[1:]
    ok = inside_own[1:] & np.all((lo[step_seg] <= poses[:-1]) & (poses[:-1] <= hi[step_seg]), axis=1)
    if not ok.all():  # rounding put a point outside its box: certify those chords instead
        bad = np.flatnonzero(~ok)
        from ..paving.certify import certify_segments

        if not certify_segments(mech, mode, sign, poses[bad], poses[bad + 1]).all():
            raise PlanError("a chord between two points of the curve could not be proven")
    w = answer["witnesses"]
    first = np.asarray(w[0]["joints"], dtype=float)
    last = np.asarray(w[-1]["joints"], dtype=float)
    leg = _Leg(tracked.aspect, poses, first, last, 0, 1, poses=poses, joints=q)
    return _assemble(model, [leg], limits)


def _same_configuration(a: np.ndarray, b: np.ndarray, angular: np.ndarray) -> bool:
    d = b - a
    return bool(np.all(np.abs(np.where(angular, np.angle(np.exp(1j * d)), d)) < 1e-6))


def _assemble(model: RegionModel, legs: list[_Leg], limits: PlanLimits) -> dict[str, Any]:
    """The plan's points from its legs: densified, joined (one point at a task point, two at a mode
    change), joints unwrapped, timed section by section between stops."""
    mech = model.mechanism
    angular = angular_joints(mech)
    names = [mode_name(m) for m in model.modes]
    dense: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    mine = [i for i, leg in enumerate(legs) if leg.poses is None]
    if mine:  # every mode's legs densified together (one IK call a round: the compiled IK gives all modes)
        index = {tuple(m): k for k, m in enumerate(mech.modes)}
        asp = [model.aspects[legs[i].aspect] for i in mine]
        fixed = [(legs[i].first_joints if legs[i].first_task is None else None,  # a transition configuration
                  legs[i].last_joints if legs[i].last_task is None else None) for i in mine]
        which = np.array([index[tuple(model.modes[a.sheet])] for a in asp])
        got = densify(mech, which, np.array([a.sign for a in asp]), [legs[i].way for i in mine], angular, MAX_POINTS,
                      fixed)  # fmt: skip
        dense.update(zip(mine, got, strict=True))
    check_budget()
    if sum(len(p) for p, _ in dense.values()) > MAX_POINTS:
        raise PlanError(f"the plan would need more than {MAX_POINTS} points")
    poses, joints, sheet, sign, task, stop = [], [], [], [], [], []
    for i, leg in enumerate(legs):
        asp = model.aspects[leg.aspect]
        p, q = (leg.poses, leg.joints.copy()) if leg.poses is not None else dense[i]
        for row, given in ((0, leg.first_joints), (-1, leg.last_joints)):
            if given is not None:
                if not _same_configuration(q[row], given, angular):
                    raise PlanError("internal: a fixed configuration is not its pose's in its working mode")
                q[row] = given
        if len(p) == 1 and leg.first_task is not None and leg.last_task not in (None, leg.first_task):
            p, q = np.repeat(p, 2, axis=0), np.repeat(q, 2, axis=0)  # a task point repeated: both tagged
        tags = np.full(len(p), -1)
        tags[0] = -1 if leg.first_task is None else leg.first_task
        if leg.last_task is not None:
            tags[-1] = leg.last_task
        halt = tags >= 0
        mode_change = i > 0 and model.aspects[legs[i - 1].aspect].sheet != asp.sheet
        if mode_change:
            halt[0] = True
            stop[-1][-1] = True
        elif i > 0:  # joined at a task point: one point
            p, q, tags, halt = p[1:], q[1:], tags[1:], halt[1:]
        poses.append(p)
        joints.append(q)
        sheet.append(np.full(len(p), asp.sheet))
        sign.append(np.full(len(p), asp.sign))
        task.append(tags)
        stop.append(halt)
    pose, q = np.concatenate(poses), np.concatenate(joints)
    stops = np.concatenate(stop)
    stops[0] = stops[-1] = True
    if angular.any():
        q[:, angular] = np.unwrap(q[:, angular], axis=0)
    times, vel, acc = time_plan(q, stops, limits.velocity, limits.acceleration)
    sign_names = np.array([sign_name(-1), "", sign_name(1)], dtype=object)  # by det A sign + 1
    points = point_dicts(times, pose, q, vel, acc, np.array(names, dtype=object)[np.concatenate(sheet)].tolist(),
                         sign_names[np.concatenate(sign) + 1].tolist(), np.concatenate(task))  # fmt: skip
    return {"joint_names": list(mech.joint_names), "duration": float(times[-1]), "points": points}


