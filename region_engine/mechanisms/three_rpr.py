"""The planar 3-RPR: three legs, each a revolute at A_i, an actuated prismatic joint
rho_i = |B_i - A_i| and a revolute at B_i. One inverse-kinematic solution per leg, so one
working mode, named "" (issue 11). rho_i > 0 within limits: no serial singularity there.

Enclosures over a pose box: B_i lies in a box (planar3.Platform.attachment_boxes), so rho_i
lies between that box's nearest and farthest distance to A_i, and the leg direction psi_i
between the directions of its corners; det A = rho_1 rho_2 rho_3 g (planar3), so its sign is
g's, enclosed by a centred form.

Free configurations (constraints.py): the links are the legs A_i-B_i ("leg i") and the filled
platform triangle B_1 B_2 B_3 ("platform"); over a pose box their joint points lie in the bases
and the B_i boxes.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import field_validator, model_validator

from ..errors import DesignError
from . import constraints as free
from .fields import MAX_LENGTH
from .intervals import LIMIT_TOL
from .mechanism import ALL, NONE, PARTIAL, CellEnclosure, ConstraintBoxes, IKResult, WorkingMode, ik_all_modes
from .planar3 import (
    NOTHING_REACHABLE,
    Limits,
    Planar3Design,
    Platform,
    chunked,
    det_rows,
    direction_range,
    distance_range,
    g_enclosure,
    g_sign,
    sampled_reachable,
)
from .planar3_constraints import PRISMATIC_CLOSED, prismatic_boxes, prismatic_margins


class ThreeRPR:
    """A 3-RPR design given by data: bases, platform points, leg length limits."""

    kind = "3-RPR"
    dim = 3
    n_legs = 3
    joint_names = ("rho1", "rho2", "rho3")
    angular_joints = (False, False, False)  # leg lengths: rho and rho + 2 pi are different joints
    sign_conventions: ClassVar[dict[str, str]] = {
        "branch_sign": "none: one inverse-kinematic solution per leg, rho_i = |B_i - A_i|",
        "working_mode": "'', the only one",
        "det_a_sign": "sign of det A, one row per leg [u_x, u_y, (B_i - O) x u], u = B_i - A_i, O = (x, y)",
        "b_jj": "B_jj = -2 rho_j: never 0 (rho_j > 0 within the limits: no serial singularity)",
    }

    # joint points: A_1, A_2, A_3, B_1, B_2, B_3; links between them (constraints.py)
    link_layout = free.LinkLayout(
        names=("leg 1", "leg 2", "leg 3"),
        ends=((0, 3), (1, 4), (2, 5)),
        legs=(0, 1, 2),
        triangles=((3, 4, 5),),
        triangle_names=("platform",),
    )

    def __init__(
        self,
        bases: Any,
        platform: Any,
        leg_limits: Any,
        orientation_limits: Any = None,
        constraints: dict[str, Any] | None = None,
    ) -> None:
        """`constraints`: the design's optional obstacles, link_radius, link_collisions."""
        self.free_constraints = free.from_fields(self.link_layout, constraints)
        self.plat = Platform(bases, platform, orientation_limits)
        self.bases, self.platform = self.plat.bases, self.plat.platform
        self.periodic = self.plat.periodic
        self.joint_limits = np.asarray(leg_limits, dtype=float).reshape(3, 2)
        self.joint_limits.setflags(write=False)
        # det A = rho1 rho2 rho3 g with |g| <= sum |c_i|: below 1e-9 of that scale is rounding noise
        self.det_tolerance = 1e-9 * float(np.prod(self.joint_limits[:, 1]) * self.plat.c_norm.sum())

    @property
    def modes(self) -> tuple[WorkingMode, ...]:
        return ((),)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "bases": self.bases.tolist(),
            "platform": self.platform.tolist(),
            "leg_limits": self.joint_limits.tolist(),
            **self.plat.describe_orientation(),
            **(self.free_constraints.describe() if self.free_constraints is not None else {}),
        }

    def workspace_box(self) -> tuple[np.ndarray, np.ndarray]:
        boxes = [(self.bases[i] - self.joint_limits[i, 1], self.bases[i] + self.joint_limits[i, 1]) for i in range(3)]
        return self.plat.pose_box(boxes)

    # ------------------------------------------------------------- point-wise
    def _legs(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        b, r = self.plat.attachment(p)
        return p, b - self.bases[None], r

    def inverse_kinematics(self, points: np.ndarray, mode: WorkingMode = (), tol: float = 0.0) -> IKResult:
        p, u, _ = self._legs(points)
        rho = np.hypot(u[..., 0], u[..., 1])
        reach = rho > 0
        lo, hi = self.joint_limits[:, 0], self.joint_limits[:, 1]
        in_limits = (rho >= lo - LIMIT_TOL) & (rho <= hi + LIMIT_TOL) & self.plat.orientation_ok(p[:, 2])[:, None]
        joints = np.where(reach, rho, np.nan)
        return IKResult(joints=joints, reach=reach, in_limits=in_limits & reach, violated=self._violated(p))

    def all_modes(self, points: np.ndarray) -> tuple[list[IKResult], np.ndarray]:
        return ik_all_modes(self, points)

    def all_modes_small(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """`all_modes` as arrays (valid, joints, det A), each [point, mode]: compiled
        (three_rpr_small.py), bit for bit the same values. None with free-configuration constraints."""
        if self.free_constraints is not None:
            return None
        from .three_rpr_small import all_modes_small  # numba, loaded on first use

        plat = self.plat
        return all_modes_small(points, plat.platform, self.bases, self.joint_limits, LIMIT_TOL,
                               plat.orientation_periodic, plat.orientation)  # fmt: skip

    def valid_sign(self, points: np.ndarray, mode: WorkingMode = ()) -> np.ndarray:
        """+1 / -1 where the pose is reachable within the leg limits with det A of that strict sign
        (beyond det_tolerance), else 0: inverse_kinematics and det_a with the legs worked out once."""
        p, u, r = self._legs(points)
        rho = np.hypot(u[..., 0], u[..., 1])
        lo, hi = self.joint_limits[:, 0], self.joint_limits[:, 1]
        ok = ((rho > 0) & (rho >= lo - LIMIT_TOL) & (rho <= hi + LIMIT_TOL)).all(axis=1)
        ok &= self.plat.orientation_ok(p[:, 2])
        if self.free_constraints is not None:
            ok &= self._violated(p) < 0
        det = det_rows(u, r)
        return np.where(ok & (np.abs(det) > self.det_tolerance), np.sign(det), 0).astype(np.int8)

    def det_a(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        _, u, r = self._legs(points)
        return det_rows(u, r)

    def b_diag(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """F_i = |B_i - A_i|^2 - rho_i^2, so B_ii = dF_i / d rho_i = -2 rho_i."""
        return -2.0 * np.asarray(joints, dtype=float).reshape(-1, 3)

    def constraints(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        _, u, _ = self._legs(points)
        return (u**2).sum(axis=-1) - np.asarray(joints, dtype=float).reshape(-1, 3) ** 2

    def branch_signs(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """One branch per leg: the working mode has no signs."""
        return np.zeros((len(np.asarray(points).reshape(-1, 3)), 0), dtype=int)

    def reach_margin(self, points: np.ndarray, leg: int | None = None) -> np.ndarray:
        if leg is not None:
            u = self.plat.attachment_of(points, leg) - self.bases[leg]
            return np.hypot(u[:, 0], u[:, 1])[:, None]
        _, u, _ = self._legs(points)
        return np.hypot(u[..., 0], u[..., 1])

    # ------------------------------------------------------- free configurations
    def _violated(self, poses: np.ndarray) -> np.ndarray | None:
        """Exact constraint check of each pose's configuration (the first violated, or -1)."""
        if self.free_constraints is None:
            return None
        b, _ = self.plat.attachment(poses)
        pts = np.concatenate([np.broadcast_to(self.bases, b.shape), b], axis=1)
        none = np.zeros((len(pts), 0))
        return self.free_constraints.violated(free.LinkBoxes(pts, pts, none, none))

    def link_boxes(self, lo: np.ndarray, hi: np.ndarray, mode: WorkingMode = ()) -> free.LinkBoxes:
        """Boxes of A_i (points) and B_i (planar3.Platform.attachment_boxes) over each pose box."""
        lo, hi = np.asarray(lo, dtype=float).reshape(-1, 3), np.asarray(hi, dtype=float).reshape(-1, 3)
        k = len(lo)
        pts_lo, pts_hi = np.empty((k, 6, 2)), np.empty((k, 6, 2))
        pts_lo[:, :3] = pts_hi[:, :3] = self.bases
        for i, (b_lo, b_hi) in enumerate(self.plat.attachment_boxes(lo, hi)):
            pts_lo[:, 3 + i], pts_hi[:, 3 + i] = b_lo, b_hi
        return free.LinkBoxes(pts_lo, pts_hi, np.zeros((k, 0)), np.zeros((k, 0)))

    # ------------------------------------------------------------- enclosures
    def enclose(self, lo: np.ndarray, hi: np.ndarray, mode: WorkingMode = ()) -> CellEnclosure:
        lo = np.asarray(lo, dtype=float).reshape(-1, 3)
        hi = np.asarray(hi, dtype=float).reshape(-1, 3)
        return chunked(self._enclose, lo, hi, mode)

    def _enclose(self, lo: np.ndarray, hi: np.ndarray, mode: WorkingMode) -> CellEnclosure:
        lo = np.asarray(lo, dtype=float).reshape(-1, 3)
        hi = np.asarray(hi, dtype=float).reshape(-1, 3)
        k = len(lo)
        reach = np.empty((k, 3), dtype=np.int8)
        limits = np.empty((k, 3), dtype=np.int8)
        psi = []
        o_all, o_none = self.plat.orientation_status(lo[:, 2], hi[:, 2])
        for i, (b_lo, b_hi) in enumerate(self.plat.attachment_boxes(lo, hi)):
            r_lo, r_hi = distance_range(b_lo, b_hi, self.bases[i])
            d_lo, d_hi, holds = direction_range(b_lo, b_hi, self.bases[i])
            psi.append((d_lo, d_hi))
            reach[:, i] = np.where(holds | (r_lo <= 0), PARTIAL, ALL)
            l_lo, l_hi = self.joint_limits[i]
            st = np.where((r_lo >= l_lo) & (r_hi <= l_hi), ALL, np.where((r_hi < l_lo) | (r_lo > l_hi), NONE, PARTIAL))
            st = np.where(o_none, NONE, np.where(o_all, st, np.minimum(st, PARTIAL)))
            limits[:, i] = st
        det_sign = g_sign(*g_enclosure(psi, lo[:, 2], hi[:, 2], self.plat))
        enc = CellEnclosure(reach=reach, limits=limits, det_sign=det_sign)
        if self.free_constraints is None:
            return enc
        rows = np.flatnonzero(~((reach == NONE).any(axis=1) | (limits == NONE).any(axis=1)))
        return self.free_constraints.enclose(enc, self.link_boxes(lo[rows], hi[rows]), rows)

    def constraint_boxes(
        self, lo: np.ndarray, hi: np.ndarray, mode: WorkingMode = (), gradients: bool = False
    ) -> ConstraintBoxes:
        """Leg-length limits and g over pose boxes, with gradients (planar3_constraints): what the
        connectedness proof (paving/retraction.py) reads."""
        lo = np.asarray(lo, dtype=float).reshape(-1, 3)
        value, grad, extra = prismatic_boxes(self, lo, np.asarray(hi, dtype=float).reshape(-1, 3), gradients)
        return ConstraintBoxes(value, grad, extra, PRISMATIC_CLOSED)

    def constraint_margins(self, points: np.ndarray, mode: WorkingMode = ()) -> tuple[np.ndarray, ...]:
        return prismatic_margins(self, points, mode)


INNOCENTI_DESIGN: dict[str, Any] = {
    "kind": "3-RPR",
    "bases": [[0.0, 0.0], [15.91, 0.0], [0.0, 10.0]],
    "platform": [[0.0, 0.0], [17.04, 0.0], [13.2364, 16.0967]],
    "leg_limits": [[10.0, 32.0], [10.0, 32.0], [10.0, 32.0]],
}


class ThreeRPRDesign(Planar3Design):
    """Three bases, three platform points (platform frame), leg length limits [lo, hi], lo > 0."""

    kind: Literal["3-RPR"] = "3-RPR"
    leg_limits: tuple[Limits, Limits, Limits]

    @field_validator("leg_limits")
    @classmethod
    def _limits(cls, v: Any) -> Any:
        for j, (lo, hi) in enumerate(v):
            if not 0 < lo < hi:
                raise ValueError(f"leg {j + 1}: need 0 < lower < upper, got [{lo}, {hi}]")
            if hi > MAX_LENGTH:
                raise ValueError(f"leg {j + 1}: limits must lie within (0, {MAX_LENGTH:g}]")
        return v

    @model_validator(mode="after")
    def _reachable(self) -> ThreeRPRDesign:
        if not sampled_reachable(self.build(constrained=False)):  # the limits' own check: obstacles aside
            raise DesignError("leg_limits", NOTHING_REACHABLE)
        return self

    def build(self, constrained: bool = True) -> ThreeRPR:
        fields = self.free_fields() if constrained else None
        return ThreeRPR(self.bases, self.platform, self.leg_limits, self.orientation_limits, fields)
