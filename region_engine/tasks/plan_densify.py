"""Points along proven pose segments, close enough in joint space for a controller to
interpolate joints: consecutive points differ by at most STEP in every joint.

Each segment is cut where the joint step is too large (bisection in the segment parameter,
so the sqrt-like joint motion near a serial singularity gets the short steps it needs). Every
point is a sub-point of a proven segment, so the segment between two consecutive points is
proven too; each is still checked by exact IK (a point off its proof would be a bug, reported).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..mechanisms.mechanism import Mechanism, WorkingMode
from ..regions.transitions import SNAP
from .plan_path import PlanError

STEP = 0.01  # largest joint difference between consecutive points (rad, or length units)
MAX_ROUNDS = 60
MAX_POINTS = 200_000  # points of one plan at most


def joint_steps(q0: np.ndarray, q1: np.ndarray, angular: np.ndarray) -> np.ndarray:
    """|q1 - q0| per joint, angles the short way round (modulo 2 pi)."""
    d = q1 - q0
    return np.abs(np.where(angular, np.angle(np.exp(1j * d)), d))


def configurations(
    mech: Mechanism, mode: WorkingMode, sign: int, poses: np.ndarray, given: dict[int, np.ndarray] | None = None
) -> np.ndarray:
    """Joints of each pose in `mode`; PlanError unless each is valid with det A of `sign` (a pose
    on a serial singularity, within SNAP of it, counts: a transition configuration). `given`:
    row -> joints taken as they are (a transition configuration where the IK has no answer, a leg
    folded onto its base)."""
    ik = mech.inverse_kinematics(poses, mode, tol=SNAP)
    if given:
        joints = ik.joints.copy()
        rows = list(given)
        joints[rows] = np.asarray([given[r] for r in rows])
        out = configurations(mech, mode, sign, np.delete(poses, rows, axis=0))
        joints[np.delete(np.arange(len(poses)), rows)] = out
        return joints
    ok = np.isfinite(ik.joints).all(axis=1) & ik.in_limits.all(axis=1)
    if ik.violated is not None:
        ok &= ik.violated < 0
    det = mech.det_a(poses, np.nan_to_num(ik.joints))
    ok &= (np.sign(det) == sign) & (np.abs(det) > mech.det_tolerance)
    if not ok.all():
        bad = poses[np.argmin(ok)].tolist()
        raise PlanError(f"internal: the pose {bad} of a proven segment is not a valid configuration")
    return ik.joints


def densify(
    mech: Mechanism,
    mode: WorkingMode,
    sign: int,
    waypoints: np.ndarray,
    angular: np.ndarray,
    budget: int = MAX_POINTS,
    ends: tuple[np.ndarray | None, np.ndarray | None] = (None, None),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(poses, joints, segment of each point) along the straight segments between consecutive
    waypoints, waypoints included, with joint steps of at most STEP; `ends`: the joints of the
    first and last waypoint where given (a transition configuration), else by IK."""
    p0, p1 = waypoints[:-1], waypoints[1:]

    def at(seg: np.ndarray, t: np.ndarray) -> np.ndarray:
        out = p0[seg] + t[:, None] * (p1 - p0)[seg]
        out[t == 0.0] = p0[seg[t == 0.0]]  # the waypoints exactly
        out[t == 1.0] = p1[seg[t == 1.0]]
        return out

    return densify_along(mech, mode, sign, at, len(p0), angular, budget, ends)


def densify_along(
    mech: Mechanism,
    mode: WorkingMode,
    sign: int,
    at: Callable[[np.ndarray, np.ndarray], np.ndarray],
    segments: int,
    angular: np.ndarray,
    budget: int = MAX_POINTS,
    ends: tuple[np.ndarray | None, np.ndarray | None] = (None, None),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`densify` for any path made of `segments` pieces, `at(segment, t)` its poses (t in [0, 1];
    (s, 1) is (s + 1, 0)): (poses, joints, segment of each point; the first point, (0, 0), has 0)."""
    first, last = ends
    if segments == 0:
        poses = at(np.zeros(1, dtype=np.int64), np.zeros(1))
        given = {0: first} if first is not None else {0: last} if last is not None else None
        return poses, configurations(mech, mode, sign, poses, given), np.zeros(1, dtype=np.int64)
    seg_ids = np.arange(segments)
    starts = {0: first} if first is not None else None
    stops = {segments - 1: last} if last is not None else None
    q0 = configurations(mech, mode, sign, at(seg_ids, np.zeros(segments)), starts)
    q1 = configurations(mech, mode, sign, at(seg_ids, np.ones(segments)), stops)
    n = np.maximum(1, np.ceil(joint_steps(q0, q1, angular).max(axis=1) / STEP)).astype(np.int64)
    # samples (segment, t in (0, 1]) after the first point, (0, 0)
    seg = np.concatenate([[0], np.repeat(seg_ids, n)])
    t = np.concatenate([[0.0], np.concatenate([np.arange(1, k + 1) / k for k in n.tolist()])])
    for _ in range(MAX_ROUNDS):
        if len(t) > budget:
            raise PlanError(f"the plan would need more than {budget} points")
        poses = at(seg, t)
        given = {**({0: first} if first is not None else {}), **({len(t) - 1: last} if last is not None else {})}
        q = configurations(mech, mode, sign, poses, given or None)
        far = np.flatnonzero(joint_steps(q[:-1], q[1:], angular).max(axis=1) > STEP)
        if len(far) == 0:
            return poses, q, seg
        same = seg[far] == seg[far + 1]
        mid_t = np.where(same, 0.5 * (t[far] + t[far + 1]), 0.5 * t[far + 1])
        if (mid_t == np.where(same, t[far], 0.0)).any():  # no float between: a jump the proof forbids
            raise PlanError("internal: the joints jump along a proven segment")
        seg = np.insert(seg, far + 1, seg[far + 1])
        t = np.insert(t, far + 1, mid_t)
    raise PlanError("the joint steps along a segment did not get small enough")
