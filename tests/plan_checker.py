"""Independent checks of a motion plan's six rules (issue 25), written for the tests only.

Nothing here comes from `region_engine`: configurations are checked by their loop closure with
the tests' own formulas (elbows from the joints, |B_j - E_j| = b_j for a revolute leg,
rho_j = |B_j - A_j| for a prismatic one), branch signs and det A from the elbows, joint limits
modulo 2 pi, obstacles and collisions by tests/reference_free.py; poses along segments are
solved by tests/reference3.py's circle intersection (`elbow`). The engine proves the segments
between points; the checker samples them (an independent check, not the proof).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from reference3 import elbow, in_angle_interval, orientation_interval, platform_points
from reference_free import free_links

SAMPLES = 5  # poses checked inside each segment between consecutive points
CLOSE = 1e-6  # loop closure and singularity tolerance, relative to the design's lengths
MEAN_TOL = 1e-6  # relative: means between points are computed from rounded times (a step of
# microseconds late in a long plan loses digits to the time's rounding)


@dataclass(frozen=True)
class Design:
    raw: dict

    @property
    def kind(self) -> str:
        return self.raw["kind"]

    @property
    def legs(self) -> int:
        return 2 if self.kind == "five-bar" else 3

    @property
    def bases(self) -> np.ndarray:
        return np.asarray(self.raw["bases"], float)

    def angular(self) -> np.ndarray:
        return np.full(self.legs, self.kind != "3-RPR")

    def attachments(self, poses: np.ndarray) -> np.ndarray:
        """(k, legs, 2): the point each leg drives (P for the five-bar, B_i otherwise)."""
        poses = np.asarray(poses, float)
        if self.kind == "five-bar":
            return np.repeat(poses[:, None, :], 2, axis=1)
        return platform_points(self.raw, poses)

    def scale(self) -> float:
        if self.kind == "3-RPR":
            return float(np.max(self.raw["leg_limits"]))
        return float(np.max(self.raw["proximal"]) + np.max(self.raw["distal"]))


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _signs(mode: str) -> list[int]:
    return [1 if c == "+" else -1 for c in mode]


def _det_sign(d: Design, poses: np.ndarray, b: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Sign of det A from the legs' line directions u (rows [u, (B - O) x u] for 3-DOF)."""
    if d.kind == "five-bar":
        return np.sign(_cross(u[:, 0], u[:, 1]))  # (P - E1) x (P - E2)
    w = _cross(b - poses[:, None, :2], u)
    rows = np.concatenate([u, w[..., None]], axis=-1)
    return np.sign(np.linalg.det(rows))


def _joint_ok(d: Design, q: np.ndarray) -> np.ndarray:
    if d.kind == "3-RPR":
        lim = np.asarray(d.raw["leg_limits"], float)
        return (q >= lim[:, 0] - 1e-9) & (q <= lim[:, 1] + 1e-9)
    lim = d.raw["joint_limits"]
    return np.stack([in_angle_interval(q[:, j] - 1e-9, lim[j][0], lim[j][1] + 2e-9) for j in range(d.legs)], axis=1)


def configuration_report(d: Design, poses: np.ndarray, q: np.ndarray) -> dict[str, np.ndarray]:
    """Per point: loop closure error, branch signs (0 where within CLOSE of the singularity), det
    A sign, joints within limits, orientation within limits, which legs sit on a singularity."""
    b = d.attachments(poses)
    if d.kind == "3-RPR":
        u = b - d.bases[None]
        closure = np.abs(np.hypot(u[..., 0], u[..., 1]) - q)
        branch = np.ones(q.shape)
        singular = np.zeros(q.shape, bool)
    else:
        a = np.asarray(d.raw["proximal"], float)
        dist = np.asarray(d.raw["distal"], float)
        e = d.bases[None] + a[None, :, None] * np.stack([np.cos(q), np.sin(q)], axis=-1)
        u = b - e
        closure = np.abs(np.hypot(u[..., 0], u[..., 1]) - dist[None])
        c = _cross(e - d.bases[None], u) / (a * dist)[None]
        branch = np.where(np.abs(c) > CLOSE, np.sign(c), 0)
        r = np.hypot(*(b - d.bases[None]).transpose(2, 0, 1))
        singular = (np.abs(r - (a + dist)) < CLOSE * d.scale()) | (np.abs(r - np.abs(a - dist)) < CLOSE * d.scale())
    orient = np.ones(len(poses), bool)
    if d.kind != "five-bar":
        orient = in_angle_interval(poses[:, 2], *orientation_interval(d.raw))
    return {"closure": closure.max(axis=1), "branch": branch, "det": _det_sign(d, poses, b, u),
            "limits": _joint_ok(d, q).all(axis=1) & orient, "singular": singular}


def solve(d: Design, poses: np.ndarray, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """(joints, valid) of each pose in `mode` by the reference's own IK (valid: every leg reaches
    strictly, joints and orientation within limits; free constraints not checked here)."""
    b = d.attachments(poses)
    if d.kind == "3-RPR":
        u = b - d.bases[None]
        q = np.hypot(u[..., 0], u[..., 1])
        ok = np.ones(len(poses), bool)
    else:
        q, ok = np.zeros((len(poses), d.legs)), np.ones(len(poses), bool)
        for j, s in enumerate(_signs(mode)):
            e, reach = elbow(d.bases[j], d.raw["proximal"][j], b[:, j], d.raw["distal"][j], s)
            q[:, j] = np.arctan2(e[:, 1] - d.bases[j][1], e[:, 0] - d.bases[j][0])
            ok &= reach
    rep = configuration_report(d, poses, q)
    return q, ok & rep["limits"] & (rep["closure"] < CLOSE * d.scale())


def _free(d: Design, poses: np.ndarray, q: np.ndarray) -> np.ndarray:
    keys = ("obstacles", "link_collisions", "passive_limits")
    if d.kind != "five-bar" or not any(d.raw.get(k) is not None and d.raw.get(k) is not False for k in keys):
        return np.ones(len(poses), bool)
    a = np.asarray(d.raw["proximal"], float)
    e = d.bases[None] + a[None, :, None] * np.stack([np.cos(q), np.sin(q)], axis=-1)
    return free_links(d.raw, poses, e[:, 0], e[:, 1])


def _angle_diff(a: np.ndarray, b: np.ndarray, angular: np.ndarray) -> np.ndarray:
    diff = a - b
    return np.abs(np.where(angular, np.angle(np.exp(1j * diff)), diff))


def check_plan(design: dict, answer: dict, limits: dict | None = None, curve: np.ndarray | None = None) -> dict:
    """Assert the six rules for answer["plan"]; `curve`: the polyline a continuous plan must follow.
    Returns a few figures (points, path length in pose space, mode changes)."""
    d = Design(design)
    plan = answer["plan"]
    assert plan is not None, answer["diagnostics"].get("plan_unavailable")
    pts = plan["points"]
    vmax = np.asarray((limits or {}).get("joint_velocity", [1.0] * d.legs), float)
    amax = np.asarray((limits or {}).get("joint_acceleration", [2.0] * d.legs), float)
    t = np.array([p["time_from_start"] for p in pts])
    poses = np.array([p["pose"] for p in pts], float)
    q = np.array([p["positions"] for p in pts], float)
    vel = np.array([p["velocities"] for p in pts], float)
    acc = np.array([p["accelerations"] for p in pts], float)
    modes = [p["working_mode"] for p in pts]
    signs = np.array([1 if p["det_a_sign"] == "+" else -1 for p in pts])
    angular = d.angular()
    # rule 1: time
    assert t[0] == 0.0 and np.all(np.diff(t) >= 0) and t[-1] == plan["duration"], "rule 1: times"
    # rule 2: each point a valid configuration of its pose and mode, det A of its sign
    rep = configuration_report(d, poses, q)
    assert rep["closure"].max() < CLOSE * d.scale(), f"loop closure {rep['closure'].max()}"
    assert rep["limits"].all(), f"joint or orientation limits at points {np.flatnonzero(~rep['limits'])[:5]}"
    assert (rep["det"] == signs).all(), f"det A sign at points {np.flatnonzero(rep['det'] != signs)[:5]}"
    want = np.array([_signs(m) if m else [1] * d.legs for m in modes])
    branch_ok = (rep["branch"] == want) | ((rep["branch"] == 0) & rep["singular"])
    assert branch_ok.all(), f"branch signs at points {np.flatnonzero(~branch_ok.all(axis=1))[:5]}"
    assert _free(d, poses, q).all(), "a point collides (obstacle, link collision or passive limit)"
    # rule 3: segments valid (sampled), mode changes only at verified transitions
    changes = 0
    for i in range(len(pts) - 1):
        if modes[i] != modes[i + 1]:
            changes += 1
            assert np.array_equal(poses[i], poses[i + 1]) and np.array_equal(q[i], q[i + 1]), f"mode change at {i}"
            legs = [j for j, (x, y) in enumerate(zip(modes[i], modes[i + 1], strict=True)) if x != y]
            assert len(legs) == 1 and signs[i] == signs[i + 1], f"mode change at {i}: {modes[i]} -> {modes[i + 1]}"
            assert rep["singular"][i, legs[0]], f"mode change at {i}: leg {legs[0] + 1} not on its singularity"
    same = np.array([modes[i] == modes[i + 1] for i in range(len(pts) - 1)], bool)
    s = np.arange(1, SAMPLES + 1) / (SAMPLES + 1)
    for mode in set(modes):
        rows = np.flatnonzero(same & (np.array(modes[:-1]) == mode))
        if len(rows) == 0:
            continue
        a, b = poses[rows], poses[rows + 1]
        mid = (a[:, None] + s[None, :, None] * (b - a)[:, None]).reshape(-1, poses.shape[1])
        qm, ok = solve(d, mid, mode)
        assert ok.all(), f"mode {mode}: a pose between points {rows[np.flatnonzero(~ok)[0] // SAMPLES]} is invalid"
        rep_m = configuration_report(d, mid, qm)
        assert (rep_m["det"] == np.repeat(signs[rows], SAMPLES)).all(), f"mode {mode}: det A changes sign"
        assert _free(d, mid, qm).all(), f"mode {mode}: a pose between points collides"
        lerp = (q[rows][:, None] + s[None, :, None] * (q[rows + 1] - q[rows])[:, None]).reshape(-1, d.legs)
        jump = _angle_diff(qm, lerp, angular).max()
        assert jump < 0.02, f"mode {mode}: joints between points leave the interpolation by {jump}"
    # rule 4: joint steps
    assert np.abs(np.diff(q, axis=0)).max(initial=0) <= 0.01 + 1e-12, "a joint step above 0.01"
    # rule 5: task points in order, at the witnesses
    tagged = [(i, p["task_point"]) for i, p in enumerate(pts) if p["task_point"] is not None]
    if curve is None:
        wit = answer["witnesses"]
        assert [k for _, k in tagged] == list(range(len(wit))), f"task points {[k for _, k in tagged]}"
        for i, k in tagged:
            assert _angle_diff(q[i], np.asarray(wit[k]["joints"]), angular).max() < 1e-9, f"task point {k}"
            assert modes[i] == wit[k]["working_mode"], f"task point {k}: working mode"
    else:
        assert tagged == [(0, 0), (len(pts) - 1, 1)], f"continuous task points {tagged}"
        assert set(modes) == {answer["working_mode"]}, "a continuous plan leaves the tracking mode"
        assert _on_polyline(poses, curve) < 1e-9 * d.scale(), "a continuous plan leaves the curve"
        for i, w in ((0, answer["witnesses"][0]), (len(pts) - 1, answer["witnesses"][-1])):
            assert _angle_diff(q[i], np.asarray(w["joints"]), angular).max() < 1e-9
    # rule 6: limits, at the points and between consecutive points (means over the step: the
    # difference of positions, and of velocities, over the time between), within MEAN_TOL
    tol = 1 + 1e-9
    assert (np.abs(vel) <= vmax * tol).all(), f"velocity {np.abs(vel / vmax).max()} x the limit"
    assert (np.abs(acc) <= amax * tol).all(), f"acceleration {np.abs(acc / amax).max()} x the limit"
    dt, dq, dv = np.diff(t), np.abs(np.diff(q, axis=0)), np.abs(np.diff(vel, axis=0))
    assert (dq[dt == 0] == 0).all(), "the joints move in no time"
    assert (dv[dt == 0] == 0).all(), "the velocities change in no time"
    mean = dq[dt > 0] / dt[dt > 0, None]
    assert (mean <= vmax * (1 + MEAN_TOL)).all(), f"mean velocity {(mean / vmax).max(initial=0)} x the limit"
    mean_a = dv[dt > 0] / dt[dt > 0, None]
    assert (mean_a <= amax * (1 + MEAN_TOL)).all(), f"mean acceleration {(mean_a / amax).max(initial=0)} x the limit"
    length = float(sum(np.linalg.norm(np.diff(poses, axis=0), axis=1)))
    return {"points": len(pts), "length": length, "mode_changes": changes, "duration": plan["duration"]}


def _on_polyline(poses: np.ndarray, vertices: np.ndarray) -> float:
    """Largest distance of the poses to the polyline (phi as given: a curve's phi is its own)."""
    vertices = np.asarray(vertices, float)
    best = np.full(len(poses), np.inf)
    for a, b in itertools.pairwise(vertices):
        ab = b - a
        u = np.clip(((poses - a) @ ab) / max(ab @ ab, 1e-300), 0, 1)
        best = np.minimum(best, np.linalg.norm(a + u[:, None] * ab - poses, axis=1))
    return float(best.max())
