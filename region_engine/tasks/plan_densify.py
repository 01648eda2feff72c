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
    if angular.any():  # the complex exponential only where it is needed (not for the 3-RPR's legs)
        d[:, angular] = np.angle(np.exp(1j * d[:, angular]))
    return np.abs(d)


Modes = WorkingMode | np.ndarray  # one working mode, or per row (pose, segment, path) an index into mech.modes
Signs = int | np.ndarray  # one det A sign, or one per row


def _rows(mech: Mechanism, mode: Modes, sign: Signs, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(index into mech.modes, det A sign) of each of k rows."""
    if isinstance(mode, np.ndarray):
        w = mode.astype(np.int64).reshape(k)
    else:
        w = np.full(k, [tuple(m) for m in mech.modes].index(tuple(mode)), dtype=np.int64)
    return w, np.broadcast_to(np.asarray(sign, dtype=np.int64), (k,))


def _solve(mech: Mechanism, mode: WorkingMode, sign: int, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(joints, valid with det A of `sign`) of each pose in `mode`, within SNAP of a serial
    singularity counting as reached."""
    ik = mech.inverse_kinematics(poses, mode, tol=SNAP)
    joints = ik.joints
    ok = np.isfinite(joints).all(axis=1) & ik.in_limits.all(axis=1)
    if ik.violated is not None:
        ok &= ik.violated < 0
    det = mech.det_a(poses, np.nan_to_num(joints))
    ok &= (np.sign(det) == sign) & (np.abs(det) > mech.det_tolerance)
    return joints, ok


def _solve_rows(mech: Mechanism, w: np.ndarray, sign: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """_solve of each pose in mode mech.modes[w[i]] with sign[i], a call per mode and sign."""
    key = 3 * w + sign + 1  # one per (mode, sign)
    groups = np.unique(key).tolist()
    if len(groups) <= 1:  # one mode and sign (or no pose): one call on the poses as they are
        m, g = divmod(groups[0], 3) if groups else (0, 2)
        return _solve(mech, mech.modes[m], g - 1, poses)
    joints, ok = None, np.zeros(len(poses), dtype=bool)
    for m, g in (divmod(k, 3) for k in groups):
        rows = np.flatnonzero(key == 3 * m + g)
        q, good = _solve(mech, mech.modes[m], g - 1, poses[rows])
        joints = np.full((len(poses), q.shape[1]), np.nan) if joints is None else joints
        joints[rows], ok[rows] = q, good
    return joints, ok


def _solve_compiled(
    mech: Mechanism, mode: Modes, sign: Signs, poses: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """_solve by the mechanism's compiled IK of every mode (`all_modes_small`, bit for bit its
    all_modes), where it has one: a pose it does not find valid with a clear det A of `sign`
    (strictly within reach: not one within SNAP of a singularity) is left to _solve. Every mode's
    rows in one call (the compiled IK gives all modes anyway)."""
    few = getattr(mech, "all_modes_small", None)
    got = few(np.ascontiguousarray(poses, dtype=float)) if few is not None else None
    if got is None:
        return None
    valid, joints, det = got
    w, s = _rows(mech, mode, sign, len(poses))
    r = np.arange(len(poses))
    d = det[r, w]
    ok = valid[r, w] & (np.sign(d) == s) & (np.abs(d) > mech.det_tolerance)
    out = joints[r, w]
    if not ok.all():
        rest = np.flatnonzero(~ok)
        out[rest], ok[rest] = _solve_rows(mech, w[rest], s[rest], poses[rest])
    return out, ok


def configurations(
    mech: Mechanism, mode: Modes, sign: Signs, poses: np.ndarray, given: dict[int, np.ndarray] | None = None
) -> np.ndarray:
    """Joints of each pose in `mode` (or per pose its own); PlanError unless each is valid with det A
    of `sign` (a pose on a serial singularity, within SNAP of it, counts: a transition
    configuration). `given`: row -> joints taken as they are (a transition configuration where the
    IK has no answer, a leg folded onto its base)."""
    poses = np.asarray(poses, dtype=float).reshape(-1, mech.dim)
    solved = _solve_compiled(mech, mode, sign, poses) if len(poses) else None
    joints, ok = solved if solved is not None else _solve_rows(mech, *_rows(mech, mode, sign, len(poses)), poses)
    if given:
        rows = list(given)
        joints = joints.copy()
        joints[rows] = np.asarray([given[r] for r in rows])
        ok[rows] = True  # verified where they were found (a transition configuration)
    if not ok.all():
        bad = poses[np.argmin(ok)].tolist()
        raise PlanError(f"internal: the pose {bad} of a proven segment is not a valid configuration")
    return joints


def densify(
    mech: Mechanism,
    mode: Modes,
    sign: Signs,
    ways: list[np.ndarray],
    angular: np.ndarray,
    budget: int = MAX_POINTS,
    ends: list[tuple[np.ndarray | None, np.ndarray | None]] | None = None,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per path of waypoints (in one working mode, or path k in mech.modes[mode[k]] with sign[k];
    all densified together: the IK of a round is one call), (poses, joints) along its straight
    segments, waypoints included, with joint steps of at most STEP; `ends[k]`: the joints of path
    k's first and last waypoint where given (a transition configuration), else by IK."""
    p0 = np.concatenate([w[:-1] for w in ways]) if ways else np.zeros((0, mech.dim))
    p1 = np.concatenate([w[1:] for w in ways]) if ways else np.zeros((0, mech.dim))
    lone = [k for k, w in enumerate(ways) if len(w) == 1]  # a path of one point: no segment
    count = np.array([len(w) - 1 for w in ways])
    first_seg = np.concatenate([[0], np.cumsum(count)[:-1]])
    starts = np.zeros(len(p0), dtype=bool)
    starts[first_seg[count > 0]] = True
    fixed: dict[tuple[int, float], np.ndarray] = {}
    for k, (first, last) in enumerate(ends or [(None, None)] * len(ways)):
        if count[k] == 0:
            continue
        if first is not None:
            fixed[(int(first_seg[k]), 0.0)] = first
        if last is not None:
            fixed[(int(first_seg[k] + count[k] - 1), 1.0)] = last

    def at(seg: np.ndarray, t: np.ndarray) -> np.ndarray:
        out = p0[seg] + t[:, None] * (p1 - p0)[seg]
        out[t == 0.0] = p0[seg[t == 0.0]]  # the waypoints exactly
        out[t == 1.0] = p1[seg[t == 1.0]]
        return out

    w, s = _rows(mech, mode, sign, len(ways))  # per path
    out: list[tuple[np.ndarray, np.ndarray]] = [None] * len(ways)  # type: ignore[list-item]
    if len(p0):
        poses, q, seg, _ = densify_along(mech, np.repeat(w, count), np.repeat(s, count), at, starts, angular,
                                         budget, fixed)  # fmt: skip
        path_of = np.searchsorted(first_seg[count > 0], seg, side="right") - 1
        for k, path in zip(np.flatnonzero(count > 0), range(int((count > 0).sum())), strict=True):
            rows = path_of == path
            out[k] = (poses[rows], q[rows])
    for k in lone:
        first, last = (ends or [(None, None)] * len(ways))[k]
        given = first if first is not None else last
        joints = configurations(mech, w[k : k + 1], s[k], ways[k], None if given is None else {0: given})
        out[k] = (ways[k].copy(), joints)
    return out


def _local(counts: np.ndarray) -> np.ndarray:
    """0 .. c - 1 for each count c, concatenated."""
    total = int(counts.sum())
    return np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)


def densify_along(
    mech: Mechanism,
    mode: Modes,
    sign: Signs,
    at: Callable[[np.ndarray, np.ndarray], np.ndarray],
    starts: np.ndarray,
    angular: np.ndarray,
    budget: int = MAX_POINTS,
    fixed: dict[tuple[int, float], np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Points along paths made of len(starts) segments, `at(segment, t)` their poses (t in [0, 1]):
    segment s starts a new path where starts[s] (its (s, 0) is a point), else (s, 0) is (s - 1, 1).
    (poses, joints, segment, t) of each point, in order, with joint steps of at most STEP within
    a path; `mode`, `sign`: one, or per segment; `fixed`: {(segment, 0.0 or 1.0): joints} taken as
    they are there. A step too large
    gets as many points as it is too large, spread evenly (one round for a smooth stretch; the
    sqrt-like motion near a serial singularity takes a few)."""
    fixed = fixed or {}
    segments = len(starts)
    seg_ids = np.arange(segments)
    w, s = _rows(mech, mode, sign, segments)  # per segment

    def solve(rows: np.ndarray, poses: np.ndarray, given: dict[int, np.ndarray] | None = None) -> np.ndarray:
        return configurations(mech, w[rows], s[rows], poses, given)

    # the segments' ends in one IK call (t = 0 rows, then t = 1 rows), the fixed ones as given
    given_ends = {(s if t == 0.0 else segments + s): j for (s, t), j in fixed.items()}
    both = np.concatenate([seg_ids, seg_ids])
    ends = solve(both, at(both, np.concatenate([np.zeros(segments), np.ones(segments)])), given_ends or None)
    q0, q1 = ends[:segments], ends[segments:]
    n = np.maximum(1, np.ceil(joint_steps(q0, q1, angular).max(axis=1) / STEP)).astype(np.int64)
    n = n + starts  # a path's first segment also holds its (s, 0)
    seg = np.repeat(seg_ids, n)
    b = np.repeat(starts.astype(np.int64), n)
    t = (_local(n) + 1 - b) / (np.repeat(n, n) - b)  # per segment (1 - b .. n - b) / (n - b)
    q = np.empty((len(t), q0.shape[1]))
    new = np.ones(len(t), dtype=bool)  # rows whose joints are still to solve
    for where, value in ((t == 0.0, q0), (t == 1.0, q1)):
        q[where] = value[seg[where]]
        new &= ~where
    for _ in range(MAX_ROUNDS):
        if len(t) > budget:
            raise PlanError(f"the plan would need more than {budget} points")
        if new.any():  # only the points added since the last round (the others are known)
            q[new] = solve(seg[new], at(seg[new], t[new]))
        step = joint_steps(q[:-1], q[1:], angular).max(axis=1)
        step[(t[1:] == 0.0) & starts[seg[1:]]] = 0.0  # no step across two paths
        far = np.flatnonzero(step > STEP)
        if len(far) == 0:
            return at(seg, t), q, seg, t
        same = seg[far] == seg[far + 1]
        lo_t = np.where(same, t[far], 0.0)
        hi_t = t[far + 1]
        m = np.clip(np.ceil(step[far] / STEP).astype(np.int64) - 1, 1, 64)
        frac = (_local(m) + 1) / (np.repeat(m, m) + 1)  # per step (1 .. m) / (m + 1)
        new_t = np.repeat(lo_t, m) + frac * np.repeat(hi_t - lo_t, m)
        if (new_t <= np.repeat(lo_t, m)).any() or (new_t >= np.repeat(hi_t, m)).any():
            raise PlanError("internal: the joints jump along a proven segment")  # no float between
        at_pos = np.repeat(far + 1, m)
        seg = np.insert(seg, at_pos, np.repeat(seg[far + 1], m))
        t = np.insert(t, at_pos, new_t)
        q = np.insert(q, at_pos, np.nan, axis=0)
        new = np.insert(np.zeros(len(new), dtype=bool), at_pos, True)
    raise PlanError("the joint steps along a segment did not get small enough")
