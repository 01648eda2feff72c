"""The planar 3-RRR: leg i is an actuated revolute at A_i (theta_i), a proximal link a_i
to the elbow E_i and a distal link b_i to the platform point B_i.

Leg i is the five-bar's leg with the platform point P replaced by B_i: in the triangle
(A_i, E_i, B_i), with r = |B_i - A_i| and delta the direction of B_i - A_i,
cos gamma = (a^2 + r^2 - b^2) / (2 a r), cos eps = (b^2 + r^2 - a^2) / (2 b r); with branch
sign s = sign((E_i - A_i) x (B_i - E_i)), theta_i = delta - s gamma and the distal link
points along psi_i = delta + s eps. det A = b_1 b_2 b_3 g(psi, phi) (planar3): its sign
needs only the distal directions, which stay bounded through the serial singularities
(where transitions are found). Working modes: three signs, leg 1 first, `+++` ... `---`.

Free configurations (constraints.py): the links are A_i-E_i ("leg i proximal"), E_i-B_i ("leg i
distal") and the filled platform triangle B_1 B_2 B_3 ("platform"); over a pose box E_i lies in
the box of A_i + a_i (cos theta_i, sin theta_i) over theta_i's interval intersected with that of
B_i - b_i (cos psi_i, sin psi_i) (constraints.elbow_box, as the five-bar's elbows).
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import field_validator, model_validator

from ..errors import DesignError
from . import constraints as free
from . import rr_leg, three_rrr_folds
from .fields import Positive, check_joint_limits
from .intervals import LIMIT_TOL, interval_in_limits, wrap_into
from .leg_constraints import unique_boxes
from .mechanism import (
    ALL,
    NONE,
    PARTIAL,
    CellEnclosure,
    ConstraintBoxes,
    IKResult,
    JointBridge,
    WorkingMode,
    working_modes,
)
from .planar3 import (
    NOTHING_REACHABLE,
    PAD,
    Limits,
    Planar3Design,
    Platform,
    chunked,
    cross,
    det_rows,
    direction_range,
    distance_range,
    g_enclosure,
    g_sign,
    sampled_reachable,
)
from .planar3_constraints import REVOLUTE_CLOSED, revolute_boxes, revolute_margins
from .rr_leg import angle_range, arm_angle_range, arm_status
from .rr_leg import triangle_cos_range as _cos_range


class ThreeRRR:
    """A 3-RRR design given by data: bases, platform points, link lengths, joint limits."""

    kind = "3-RRR"
    dim = 3
    n_legs = 3
    joint_names = ("theta1", "theta2", "theta3")
    sign_conventions: ClassVar[dict[str, str]] = {
        "branch_sign": "leg i: sign of (E_i - A_i) x (B_i - E_i), E_i its elbow, A_i its base, B_i its platform "
        "point; '+' means the distal link turns counter-clockwise from the proximal one",
        "working_mode": "the three branch signs, leg 1 first, e.g. '+-+'",
        "det_a_sign": "sign of det A, one row per leg [u_x, u_y, (B_i - O) x u], u = B_i - E_i, O = (x, y)",
        "b_jj": "B_jj = -2 (E_j - A_j) x (B_j - E_j): opposite sign to the branch sign; 0 on leg j's serial "
        "singularity",
    }

    # joint points: A_1, E_1, B_1, A_2, E_2, B_2, A_3, E_3, B_3; links between them (constraints.py)
    link_layout = free.LinkLayout(
        names=tuple(f"leg {i} {part}" for i in (1, 2, 3) for part in ("proximal", "distal")),
        ends=((0, 1), (1, 2), (3, 4), (4, 5), (6, 7), (7, 8)),
        legs=(0, 0, 1, 1, 2, 2),
        triangles=((2, 5, 8),),
        triangle_names=("platform",),
    )

    def __init__(
        self,
        bases: Any,
        platform: Any,
        proximal: Any,
        distal: Any,
        joint_limits: Any,
        orientation_limits: Any = None,
        constraints: dict[str, Any] | None = None,
    ) -> None:
        """`constraints`: the design's optional obstacles, link_radius, link_collisions."""
        self.free_constraints = free.from_fields(self.link_layout, constraints)
        self.plat = Platform(bases, platform, orientation_limits)
        self.bases, self.platform = self.plat.bases, self.plat.platform
        self.periodic = self.plat.periodic
        self.proximal = np.asarray(proximal, dtype=float).reshape(3)
        self.distal = np.asarray(distal, dtype=float).reshape(3)
        self.joint_limits = np.asarray(joint_limits, dtype=float).reshape(3, 2)
        for arr in (self.proximal, self.distal, self.joint_limits):
            arr.setflags(write=False)
        self.det_tolerance = 1e-9 * float(np.prod(self.distal) * self.plat.c_norm.sum())
        self.serial_columns = ((0, 1), (4, 5), (8, 9))  # constraint_boxes' reach columns of each leg

    @property
    def modes(self) -> tuple[WorkingMode, ...]:
        return working_modes(self.n_legs)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "bases": self.bases.tolist(),
            "platform": self.platform.tolist(),
            "proximal": self.proximal.tolist(),
            "distal": self.distal.tolist(),
            "joint_limits": self.joint_limits.tolist(),
            **self.plat.describe_orientation(),
            **(self.free_constraints.describe() if self.free_constraints is not None else {}),
        }

    def workspace_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Per leg: bounding box of the elbow arc grown by the distal length holds B_i."""
        boxes = []
        for j in range(3):
            t_lo, t_hi = self.joint_limits[j]
            angles = [t_lo, t_hi]
            if t_hi - t_lo >= 2 * np.pi - 1e-12:
                angles += [0.0, np.pi / 2, np.pi, 1.5 * np.pi]
            else:
                k0 = np.ceil(t_lo / (np.pi / 2))
                angles += [k * np.pi / 2 for k in np.arange(k0, np.floor(t_hi / (np.pi / 2)) + 1)]
            ang = np.asarray(angles)
            elbows = self.bases[j] + self.proximal[j] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
            boxes.append((elbows.min(axis=0) - self.distal[j], elbows.max(axis=0) + self.distal[j]))
        return self.plat.pose_box(boxes)

    # ------------------------------------------------------------- point-wise
    def _triangles(self, points: np.ndarray) -> tuple[np.ndarray, ...]:
        """(poses, B - A, r_i, |B - A|, direction, cos gamma, cos eps), per leg on the last axis."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        b, r = self.plat.attachment(p)
        d = b - self.bases[None]
        dist = np.hypot(d[..., 0], d[..., 1])
        delta = np.arctan2(d[..., 1], d[..., 0])
        a, bb = self.proximal[None], self.distal[None]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            cg = (a * a + dist * dist - bb * bb) / (2 * a * dist)
            ce = (bb * bb + dist * dist - a * a) / (2 * bb * dist)
        return p, d, r, dist, delta, cg, ce

    def _theta(self, delta: np.ndarray, gamma: np.ndarray, signs: np.ndarray) -> np.ndarray:
        lim_lo = self.joint_limits[:, 0]
        return wrap_into(delta - signs * gamma + LIMIT_TOL, lim_lo) - LIMIT_TOL

    def _in_limits(self, theta: np.ndarray) -> np.ndarray:
        lo, hi = self.joint_limits[:, 0], self.joint_limits[:, 1]
        return (theta >= lo - LIMIT_TOL) & (theta <= hi + LIMIT_TOL)

    def inverse_kinematics(self, points: np.ndarray, mode: WorkingMode, tol: float = 0.0) -> IKResult:
        p, _, _, dist, delta, cg, _ = self._triangles(points)
        reach = (dist > 0) & (np.abs(cg) < 1)
        usable = (dist > 0) & (np.abs(cg) <= 1 + tol)
        gamma = np.arccos(np.clip(cg, -1.0, 1.0))
        theta = self._theta(delta, gamma, np.asarray(mode, dtype=float)[None])
        in_limits = usable & self._in_limits(theta) & self.plat.orientation_ok(p[:, 2])[:, None]
        joints = np.where(usable, theta, np.nan)
        return IKResult(joints=joints, reach=reach, in_limits=in_limits, violated=self._violated(p, joints))

    def all_modes(self, points: np.ndarray) -> tuple[list[IKResult], np.ndarray]:
        """IK of every mode at once: the leg triangles do not depend on the branch signs."""
        p, _, r, dist, delta, cg, ce = self._triangles(points)
        reach = (dist > 0) & (np.abs(cg) < 1)
        gamma = np.arccos(np.clip(cg, -1.0, 1.0))
        eps = np.arccos(np.clip(ce, -1.0, 1.0))
        o_ok = self.plat.orientation_ok(p[:, 2])[:, None]
        # psi = delta + s eps: its cosine and sine by the angle sum, two trig calls for all modes
        bc, bs = self.distal * np.cos(eps), self.distal * np.sin(eps)
        cd, sd = np.cos(delta), np.sin(delta)
        even = np.stack([cd * bc, sd * bc], axis=-1)  # b (cos delta cos eps, sin delta cos eps)
        odd = np.stack([-sd * bs, cd * bs], axis=-1)  # b (-sin delta sin eps, cos delta sin eps)
        iks, dets = [], []
        for mode in self.modes:
            s = np.asarray(mode, dtype=float)[None]
            theta = self._theta(delta, gamma, s)
            u = even + s[..., None] * odd
            joints = np.where(reach, theta, np.nan)
            iks.append(IKResult(joints, reach, reach & self._in_limits(theta) & o_ok, self._violated(p, joints)))
            dets.append(np.where(reach.all(axis=1), det_rows(u, r), np.nan))
        return iks, np.stack(dets)

    def valid_sign(self, points: np.ndarray, mode: WorkingMode) -> np.ndarray:
        """+1 / -1 where `mode` has a configuration of the point within limits with det A of that
        strict sign (beyond det_tolerance), else 0: the IK and det A of `all_modes` for one mode
        (the leg triangles once; the same answers as inverse_kinematics and det_a)."""
        p, _, r, dist, delta, cg, ce = self._triangles(points)
        reach = (dist > 0) & (np.abs(cg) < 1)
        s = np.asarray(mode, dtype=float)[None]
        theta = self._theta(delta, np.arccos(np.clip(cg, -1.0, 1.0)), s)
        ok = (reach & self._in_limits(theta)).all(axis=1) & self.plat.orientation_ok(p[:, 2])
        psi = delta + s * np.arccos(np.clip(ce, -1.0, 1.0))
        u = self.distal[None, :, None] * np.stack([np.cos(psi), np.sin(psi)], axis=-1)
        det = det_rows(u, r)
        ok &= np.abs(det) > self.det_tolerance
        if self.free_constraints is not None:  # the constraints only where all else holds
            rows = np.flatnonzero(ok)
            ok[rows] = self._violated(p[rows], theta[rows]) < 0
        return np.where(ok, np.sign(det), 0).astype(np.int8)

    # ------------------------------------------------------- free configurations
    def _violated(self, poses: np.ndarray, joints: np.ndarray) -> np.ndarray | None:
        """Exact constraint check of each configuration (NaN joints: none, -1)."""
        if self.free_constraints is None:
            return None
        out = np.full(len(poses), -1, dtype=np.int64)
        rows = np.flatnonzero(np.isfinite(joints).all(axis=1))
        if len(rows):
            out[rows] = self.free_constraints.violated(self._points(poses[rows], joints[rows]))
        return out

    def _points(self, poses: np.ndarray, joints: np.ndarray) -> free.LinkBoxes:
        """Point boxes of A_i, E_i, B_i of each configuration (A_1, E_1, B_1, A_2, ...)."""
        b, _ = self.plat.attachment(poses)
        pts = np.stack([np.broadcast_to(self.bases, b.shape), self.elbows(joints), b], axis=2).reshape(-1, 9, 2)
        none = np.zeros((len(pts), 0))
        return free.LinkBoxes(pts, pts, none, none)

    def link_points(self, points: np.ndarray, mode: WorkingMode) -> free.LinkBoxes:
        """link_boxes(points, points, mode), from the IK itself (NaN where a leg does not reach)."""
        p, _, _, dist, delta, cg, _ = self._triangles(points)
        theta = self._theta(delta, np.arccos(np.clip(cg, -1.0, 1.0)), np.asarray(mode, dtype=float)[None])
        return self._points(p, np.where((dist > 0) & (np.abs(cg) < 1), theta, np.nan))

    def link_boxes(self, lo: np.ndarray, hi: np.ndarray, mode: Any) -> free.LinkBoxes:
        """Boxes of A_i, E_i, B_i over each pose box in `mode` (one, or one per box)."""
        lo, hi = np.asarray(lo, dtype=float).reshape(-1, 3), np.asarray(hi, dtype=float).reshape(-1, 3)
        return self._link_boxes(self._legs(lo, hi, mode)[3])

    def _link_boxes(self, arms: list[tuple[np.ndarray, ...]]) -> free.LinkBoxes:
        """LinkBoxes from each leg's (theta_lo, theta_hi, psi_lo, psi_hi, B_lo, B_hi) (`_legs`)."""
        k = len(arms[0][0])
        pts_lo, pts_hi = np.empty((k, 9, 2)), np.empty((k, 9, 2))
        for j, (t_lo, t_hi, p_lo, p_hi, b_lo, b_hi) in enumerate(arms):
            a, b = self.proximal[j], self.distal[j]
            e_lo, e_hi = free.elbow_box(self.bases[j], a, b, (t_lo, t_hi), (p_lo, p_hi), b_lo, b_hi)
            pts_lo[:, 3 * j], pts_hi[:, 3 * j] = self.bases[j], self.bases[j]
            pts_lo[:, 3 * j + 1], pts_hi[:, 3 * j + 1] = e_lo, e_hi
            pts_lo[:, 3 * j + 2], pts_hi[:, 3 * j + 2] = b_lo, b_hi
        return free.LinkBoxes(pts_lo, pts_hi, np.zeros((k, 0)), np.zeros((k, 0)))

    def elbows(self, joints: np.ndarray) -> np.ndarray:
        q = np.asarray(joints, dtype=float).reshape(-1, 3)
        return self.bases[None] + self.proximal[None, :, None] * np.stack([np.cos(q), np.sin(q)], axis=-1)

    def det_a(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        b, r = self.plat.attachment(points)
        return det_rows(b - self.elbows(joints), r)

    def b_diag(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """F_i = |B_i - E_i|^2 - b_i^2: dF_i / d theta_i = -2 (E_i - A_i) x (B_i - E_i)."""
        b, _ = self.plat.attachment(points)
        e = self.elbows(joints)
        return -2.0 * cross(e - self.bases[None], b - e)

    def constraints(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        b, _ = self.plat.attachment(points)
        return ((b - self.elbows(joints)) ** 2).sum(axis=-1) - self.distal[None] ** 2

    def branch_signs(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        b, _ = self.plat.attachment(points)
        e = self.elbows(joints)
        c = cross(e - self.bases[None], b - e)
        return np.where(np.abs(c) > 1e-12 * self.proximal * self.distal, np.sign(c), 0).astype(int)

    def reach_margin(self, points: np.ndarray, leg: int | None = None) -> np.ndarray:
        legs = slice(None) if leg is None else slice(leg, leg + 1)
        b = self.plat.attachment(points)[0] if leg is None else self.plat.attachment_of(points, leg)[:, None]
        d = b - self.bases[legs][None]
        dist = np.hypot(d[..., 0], d[..., 1])
        a, b = self.proximal[legs][None], self.distal[legs][None]
        return np.minimum(a + b - dist, dist - np.abs(a - b))

    def reach_on_segment(self, p0: np.ndarray, p1: np.ndarray, leg: int) -> np.ndarray:
        """Per straight pose segment p0[i] -> p1[i]: leg `leg` reaches all of it, its serial
        singularity included. Proven only at a fixed orientation, where B_leg moves on a straight
        line too (rr_leg.py); a segment that turns the platform is not claimed (False)."""
        p0, p1 = np.asarray(p0, dtype=float).reshape(-1, 3), np.asarray(p1, dtype=float).reshape(-1, 3)
        b0, b1 = self.plat.attachment_of(p0, leg), self.plat.attachment_of(p1, leg)
        ok = rr_leg.reaches_along(self.bases[leg], self.proximal[leg], self.distal[leg], b0, b1)
        return ok & (p0[:, 2] == p1[:, 2])

    # ------------------------------------------------------------- enclosures
    def enclose(self, lo: np.ndarray, hi: np.ndarray, mode: WorkingMode) -> CellEnclosure:
        lo = np.asarray(lo, dtype=float).reshape(-1, 3)
        hi = np.asarray(hi, dtype=float).reshape(-1, 3)
        return chunked(self._enclose, lo, hi, mode)

    def _enclose(self, lo: np.ndarray, hi: np.ndarray, mode: Any) -> CellEnclosure:
        lo = np.asarray(lo, dtype=float).reshape(-1, 3)
        hi = np.asarray(hi, dtype=float).reshape(-1, 3)
        reach, limits, psi, arms = self._legs(lo, hi, mode)
        det_sign = g_sign(*g_enclosure(psi, lo[:, 2], hi[:, 2], self.plat))
        enc = CellEnclosure(reach=reach, limits=limits, det_sign=det_sign)
        if self.free_constraints is None:
            return enc
        rows = np.flatnonzero(~((reach == NONE).any(axis=1) | (limits == NONE).any(axis=1)))
        boxes = self._link_boxes([tuple(x[rows] for x in arm) for arm in arms])
        return self.free_constraints.enclose(enc, boxes, rows)

    def enclose_modes(self, lo: np.ndarray, hi: np.ndarray, modes: np.ndarray) -> CellEnclosure:
        """`enclose` with a working mode per box (modes: (k, 3) branch signs): one call for the
        boxes of every mode, as `enclose` of each box in its mode (same arithmetic, elementwise)."""
        lo = np.asarray(lo, dtype=float).reshape(-1, 3)
        hi = np.asarray(hi, dtype=float).reshape(-1, 3)
        return chunked(self._enclose, lo, hi, np.asarray(modes).reshape(-1, 3))

    def _legs(self, lo: np.ndarray, hi: np.ndarray, mode: Any) -> tuple[np.ndarray, np.ndarray, list, list]:
        """Per leg over the pose boxes: reach and limit status, the distal direction's range, and
        (theta_lo, theta_hi, psi_lo, psi_hi, B_lo, B_hi) (`mode`: one working mode, or one per box)."""
        k = len(lo)
        signs = np.broadcast_to(np.asarray(mode), (k, 3))
        reach = np.empty((k, 3), dtype=np.int8)
        limits = np.empty((k, 3), dtype=np.int8)
        psi, arms = [], []
        o_all, o_none = self.plat.orientation_status(lo[:, 2], hi[:, 2])
        first, inv = unique_boxes(lo, hi, signs)  # boxes asked in several modes: the legs once each
        for j, (b_lo, b_hi) in enumerate(self.plat.attachment_boxes(lo[first], hi[first])):
            a, b = self.proximal[j], self.distal[j]
            base = self.bases[j]
            r_lo, r_hi = distance_range(b_lo, b_hi, base)
            d_lo, d_hi, holds = direction_range(b_lo, b_hi, base)
            holds |= r_lo <= 1e-12
            cg_lo, cg_hi = _cos_range(r_lo, r_hi, a, b)
            ce_lo, ce_hi = _cos_range(r_lo, r_hi, b, a)
            (strict, never), (strict_e, never_e) = arm_status(cg_lo, cg_hi, holds), arm_status(ce_lo, ce_hi, holds)
            strict, never = strict & strict_e, never | never_e
            g_lo, g_hi = angle_range(cg_lo, cg_hi)
            e_lo, e_hi = angle_range(ce_lo, ce_hi)
            if inv is not None:
                b_lo, b_hi, r_lo, d_lo, d_hi, strict, never, g_lo, g_hi, e_lo, e_hi = (
                    x[inv] for x in (b_lo, b_hi, r_lo, d_lo, d_hi, strict, never, g_lo, g_hi, e_lo, e_hi)
                )
            reach[:, j] = np.where(strict, ALL, np.where(never, NONE, PARTIAL))
            t_lo, t_hi = arm_angle_range(d_lo, d_hi, g_lo, g_hi, signs[:, j])
            psi.append(arm_angle_range(d_lo, d_hi, e_lo, e_hi, -signs[:, j]))  # psi = delta + s eps
            arms.append((t_lo, t_hi, *psi[-1], b_lo, b_hi))
            st = interval_in_limits(t_lo, t_hi, *self.joint_limits[j])
            st[reach[:, j] == NONE] = NONE
            # a transition cell needs a connected reachable part: an inner reach circle not much
            # larger than the cell may cut it in two, so claim nothing over such a cell
            diag = np.hypot(*(b_hi - b_lo).T)
            cut = (reach[:, j] == PARTIAL) & (r_lo < abs(a - b) + diag) & (abs(a - b) < 4 * diag)
            st[cut & (st == ALL)] = PARTIAL
            st = np.where(o_none, NONE, np.where(o_all, st, np.minimum(st, PARTIAL)))
            limits[:, j] = st
        return reach, limits, psi, arms

    def constraint_boxes(self, lo: np.ndarray, hi: np.ndarray, mode: Any, gradients: bool = False) -> ConstraintBoxes:
        """Reach, actuated-angle limits and g over pose boxes, with gradients (planar3_constraints)."""
        lo = np.asarray(lo, dtype=float).reshape(-1, 3)
        value, grad, extra = revolute_boxes(self, lo, np.asarray(hi, dtype=float).reshape(-1, 3), mode, gradients)
        return ConstraintBoxes(value, grad, extra, REVOLUTE_CLOSED)

    def constraint_margins(self, points: np.ndarray, mode: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return revolute_margins(self, points, mode)

    def fold_path_enclosure(
        self, lo: np.ndarray, hi: np.ndarray, mode: WorkingMode, leg: int, psi_lo: np.ndarray, psi_hi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Over pose boxes where leg `leg` is held by its own joint (its distal direction known to
        lie in [psi_lo, psi_hi]): (every other leg reaches strictly within limits, det A sign)."""
        reach, limits, psi, _ = self._legs(lo, hi, mode)
        others = [j for j in range(3) if j != leg]
        ok = (reach[:, others] == ALL).all(axis=1) & (limits[:, others] == ALL).all(axis=1)
        psi[leg] = (psi_lo - PAD, psi_hi + PAD)
        return ok, g_sign(*g_enclosure(psi, lo[:, 2], hi[:, 2], self.plat))

    def fold_bridges(self, max_gap: float) -> list[JointBridge]:
        """Joins through legs folded on a singular circle of radius |a_i - b_i| <= max_gap about
        their base (B_i = A_i, where the leg turns freely, when a_i = b_i), proven along paths
        of configurations (three_rrr_folds.py). The proof does not cover obstacles or link
        collisions along the path, so a design with either gets none (a join may be missed, never
        invented)."""
        if self.free_constraints is not None:
            return []
        return three_rrr_folds.fold_bridges(self, max_gap)

    def fold_segments(self, fold: np.ndarray, ends: np.ndarray, mode: WorkingMode, leg: int, sign: int) -> np.ndarray:
        """Straight segments from a pose where leg `leg` is folded onto its base (a = b) to ends[i],
        at one orientation, proven regular in `mode` with det A of `sign` but for the fold itself
        (three_rrr_folds.prove_fold_segments)."""
        return three_rrr_folds.prove_fold_segments(self, leg, fold, ends, tuple(mode), sign)


class ThreeRRRDesign(Planar3Design):
    """Three bases, three platform points, proximal and distal lengths, actuated-joint limits."""

    kind: Literal["3-RRR"] = "3-RRR"
    proximal: tuple[Positive, Positive, Positive]
    distal: tuple[Positive, Positive, Positive]
    joint_limits: tuple[Limits, Limits, Limits]

    @field_validator("joint_limits")
    @classmethod
    def _limits(cls, v: Any) -> Any:
        check_joint_limits(v)
        return v

    @model_validator(mode="after")
    def _reachable(self) -> ThreeRRRDesign:
        if not sampled_reachable(self.build(constrained=False)):  # the limits' own check: obstacles aside
            raise DesignError("joint_limits", NOTHING_REACHABLE)
        return self

    def build(self, constrained: bool = True) -> ThreeRRR:
        return ThreeRRR(
            self.bases,
            self.platform,
            self.proximal,
            self.distal,
            self.joint_limits,
            self.orientation_limits,
            self.free_fields() if constrained else None,
        )
