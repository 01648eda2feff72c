"""Clavel's Delta: three revolute arms, each with a rod of fixed length to a platform that only
translates (translational.py); pose P = (x, y, z), z up, the base plane z = 0, no axis periodic.

Leg i is the planar revolute arm with a rod (rr_leg.py) lifted into 3-D: the arm turns about
w_i in the plane (e_i, -z), where the platform point sits at (u, -h), at distance rho =
sqrt(u^2 + h^2) and direction beta = atan2(-h, u) from A_i; the rod leaves that plane by v, so
its in-plane length is b' = sqrt(b^2 - v^2) and cos gamma = K / rho (K = (|D|^2 + a^2 - b^2) /
(2 a)); theta_i = beta - s gamma, s the branch sign sign(w_i . ((E_i - A_i) x (B_i - E_i))).
Over a cell v varies, so the triangle's k = (a^2 - b'^2) / (2 a) is an interval (rr_leg.cos_range
takes one per box). det A has rows B_i - E_i (a 3 x 3 determinant in P and the three arm angles),
enclosed by a centred form over the box of P and the arm angles' intervals (delta_constraints.py).
"""

from __future__ import annotations

import math
from functools import cached_property
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, field_validator, model_validator

from ..errors import DesignError
from .delta_constraints import DELTA_CLOSED, delta_boxes, delta_margins, det_enclosure, leg_gradients
from .fields import Finite, Positive, check_joint_limits
from .intervals import LIMIT_TOL, TWO_PI, interval_in_limits, is_full_turn, joint_in_limits
from .mechanism import ALL, NONE, PARTIAL, CellEnclosure, ConstraintBoxes, IKResult, WorkingMode, working_modes
from .planar3 import NOTHING_REACHABLE, Limits, chunked, direction_range, distance_range, g_sign, sampled_reachable
from .rr_leg import PAD, angle_range, arm_angle_range, arm_solution, arm_status, cos_range, lifted_k, lifted_k_range
from .translational import DEFAULT_ANGLES, TranslationalPlatform

Z = np.array([0.0, 0.0, 1.0])


class Delta:
    """A Delta design given by data (one proximal and one distal length for the three legs)."""

    kind = "delta"
    dim = 3
    n_legs = 3
    joint_names = ("theta1", "theta2", "theta3")
    periodic = (False, False, False)
    pose_axes = ("x", "y", "z")
    sign_conventions: ClassVar[dict[str, str]] = {
        "branch_sign": "leg i: sign of w_i . ((E_i - A_i) x (B_i - E_i)), w_i the actuated joint's axis, E_i the "
        "elbow, A_i the base joint, B_i the platform point",
        "working_mode": "the branch signs of the legs, leg 1 first, e.g. '++-'",
        "det_a_sign": "sign of det A, the 3 x 3 matrix of rows B_i - E_i",
        "b_jj": "B_ii = -2 w_i . ((E_i - A_i) x (B_i - E_i)): 0 on leg i's serial singularity",
    }

    def __init__(
        self, base_radius: float, platform_radius: float, proximal: float, distal: float, joint_limits: Any,
        base_angles: Any = DEFAULT_ANGLES,
    ) -> None:  # fmt: skip
        self.plat = TranslationalPlatform(base_radius, platform_radius, base_angles)
        self.proximal, self.distal = float(proximal), float(distal)
        self.joint_limits = np.asarray(joint_limits, dtype=float).reshape(3, 2)
        self.joint_limits.setflags(write=False)
        self.det_tolerance = 1e-9 * self.distal**3
        self.serial_columns = ((0, 1), (4, 5), (8, 9))  # constraint_boxes' reach columns of each leg
        self.scale = (self.proximal + self.distal + abs(self.plat.base_radius - self.plat.platform_radius)) ** 3

    @property
    def modes(self) -> tuple[WorkingMode, ...]:
        return working_modes(self.n_legs)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            **self.plat.describe(),
            "proximal": self.proximal,
            "distal": self.distal,
            "joint_limits": self.joint_limits.tolist(),
        }

    def workspace_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Leg i reaches only within a + b of A_i - r e_i: the intersection of those balls' boxes."""
        reach = self.proximal + self.distal
        c = -self.plat.offset
        return np.maximum.reduce(c - reach), np.minimum.reduce(c + reach)

    # ------------------------------------------------------------- point-wise
    def _triangles(self, points: np.ndarray) -> tuple[np.ndarray, ...]:
        """(poses, rho, beta, k) per leg on the last axis: the leg's triangle in its arm's plane."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        u, v, h = self.plat.leg_coords(p)
        return p, np.hypot(u, h), np.arctan2(-h, u), lifted_k(v * v, self.proximal, self.distal)

    def _solve(self, points: np.ndarray, mode: Any, tol: float = 0.0) -> tuple[np.ndarray, ...]:
        """(poses, joints (NaN where unusable), reach, in limits) in one working mode."""
        p, rho, beta, k = self._triangles(points)
        c, reach, theta = arm_solution(rho, beta, k, self.proximal, np.asarray(mode, dtype=float)[None])
        usable = (rho > 0) & (np.abs(c) <= 1 + tol)
        joints = np.empty_like(theta)
        within = np.empty(theta.shape, dtype=bool)
        for j in range(3):
            joints[:, j], within[:, j] = joint_in_limits(theta[:, j], *self.joint_limits[j], LIMIT_TOL)
        return p, np.where(usable, joints, np.nan), reach, usable & within

    def inverse_kinematics(self, points: np.ndarray, mode: WorkingMode, tol: float = 0.0) -> IKResult:
        _, joints, reach, in_limits = self._solve(points, mode, tol)
        return IKResult(joints=joints, reach=reach, in_limits=in_limits)

    def all_modes(self, points: np.ndarray) -> tuple[list[IKResult], np.ndarray]:
        """IK of every mode at once: the legs' triangles do not depend on the branch signs, and
        cos / sin of theta = beta - s gamma follow from beta's and gamma's by the angle sum (the
        same joints as inverse_kinematics; det A as det_a's within rounding)."""
        p, rho, beta, k = self._triangles(points)
        c, reach, _ = arm_solution(rho, beta, k, self.proximal, 1.0)
        gamma = np.arccos(np.clip(c, -1.0, 1.0))
        cb, sb, cg, sg = np.cos(beta), np.sin(beta), np.cos(gamma), np.sin(gamma)
        usable = reach | ((rho > 0) & (np.abs(c) <= 1))
        a, e = self.proximal, self.plat.e
        every = np.flatnonzero(reach.all(axis=1))  # det A only where every leg reaches
        base = p[every, None, :] + self.plat.offset[None]  # D_i: u_i = D_i - a cos theta e_i + a sin theta z
        cb, sb, cg, sg = cb[every], sb[every], cg[every], sg[every]
        iks, dets = [], []
        for mode in self.modes:
            s = np.asarray(mode, dtype=float)[None]
            joints = np.empty_like(beta)
            within = np.empty(beta.shape, dtype=bool)
            for j in range(3):
                joints[:, j], within[:, j] = joint_in_limits(beta[:, j] - s[0, j] * gamma[:, j], *self.joint_limits[j],
                                                             LIMIT_TOL)  # fmt: skip
            cos_t, sin_t = cb * cg + s * sb * sg, sb * cg - s * cb * sg
            x = base[..., 0] - a * cos_t * e[None, :, 0]
            y = base[..., 1] - a * cos_t * e[None, :, 1]
            z = base[..., 2] + a * sin_t
            det = np.full(len(p), np.nan)
            det[every] = (x[:, 0] * (y[:, 1] * z[:, 2] - z[:, 1] * y[:, 2])
                          - y[:, 0] * (x[:, 1] * z[:, 2] - z[:, 1] * x[:, 2])
                          + z[:, 0] * (x[:, 1] * y[:, 2] - y[:, 1] * x[:, 2]))  # fmt: skip
            iks.append(IKResult(np.where(usable, joints, np.nan), reach, usable & within))
            dets.append(det)
        return iks, np.stack(dets)

    def all_modes_small(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """`all_modes` of a few points as arrays (valid, joints, det A), each [point, mode]:
        compiled (delta_small.py), bit for bit the same values. None with free-configuration
        constraints (the compiled form has none)."""
        if getattr(self, "free_constraints", None) is not None:
            return None
        from .delta_small import all_modes_small  # numba, loaded on first use

        return all_modes_small(points, *self._small_args)

    @cached_property
    def _small_args(self) -> tuple[Any, ...]:
        full = np.array([is_full_turn(lo, hi) for lo, hi in self.joint_limits.tolist()])
        modes = np.asarray(self.modes, dtype=np.int64)
        frames = np.stack([self.plat.offset, self.plat.e, self.plat.w])
        return frames, self.proximal, self.distal, self.joint_limits, full, modes

    def valid_sign(self, points: np.ndarray, mode: WorkingMode) -> np.ndarray:
        """+1 / -1 where `mode` has a configuration within limits with det A of that strict sign
        (beyond det_tolerance), else 0 (the answers of inverse_kinematics and det_a)."""
        p, joints, reach, in_limits = self._solve(points, mode)
        ok = (reach & in_limits).all(axis=1)
        det = self.det_a(p, np.nan_to_num(joints))
        return np.where(ok & (np.abs(det) > self.det_tolerance), np.sign(det), 0).astype(np.int8)

    def elbows(self, joints: np.ndarray) -> np.ndarray:
        """(k, legs, 3): E_i = A_i + a (cos theta_i e_i - sin theta_i z)."""
        q = np.asarray(joints, dtype=float).reshape(-1, 3)[..., None]
        return self.plat.bases[None] + self.proximal * (np.cos(q) * self.plat.e[None] - np.sin(q) * Z)

    def _rods(self, points: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(arms E_i - A_i, rods B_i - E_i), each (k, legs, 3)."""
        e = self.elbows(joints)
        return e - self.plat.bases[None], self.plat.attachment(points) - e

    def det_a(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        _, rod = self._rods(points, joints)
        return (rod[:, 0] * np.cross(rod[:, 1], rod[:, 2])).sum(axis=-1)

    def _twist(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        arm, rod = self._rods(points, joints)
        return (np.cross(arm, rod) * self.plat.w[None]).sum(axis=-1)

    def b_diag(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """B_ii = dF_i / d theta_i of F_i = |B_i - E_i|^2 - b^2: -2 w_i . ((E_i - A_i) x (B_i - E_i))."""
        return -2.0 * self._twist(points, joints)

    def constraints(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        _, rod = self._rods(points, joints)
        return (rod * rod).sum(axis=-1) - self.distal**2

    def branch_signs(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        c = self._twist(points, joints)
        return np.where(np.abs(c) > 1e-12 * self.proximal * self.distal, np.sign(c), 0).astype(int)

    def reach_margin(self, points: np.ndarray, leg: int | None = None) -> np.ndarray:
        """rho - |K|: > 0 where the leg reaches strictly, 0 on its serial singularity."""
        _, rho, _, k = self._triangles(points)
        margin = rho - np.abs(k + rho * rho / (2.0 * self.proximal))
        return margin if leg is None else margin[:, leg : leg + 1]

    # ------------------------------------------------------------- enclosures
    def enclose(self, lo: np.ndarray, hi: np.ndarray, mode: WorkingMode) -> CellEnclosure:
        lo = np.asarray(lo, dtype=float).reshape(-1, 3)
        hi = np.asarray(hi, dtype=float).reshape(-1, 3)
        return chunked(self._enclose, lo, hi, mode)

    def enclose_modes(self, lo: np.ndarray, hi: np.ndarray, modes: np.ndarray) -> CellEnclosure:
        """`enclose` with a working mode per box (modes: (k, 3) branch signs)."""
        lo = np.asarray(lo, dtype=float).reshape(-1, 3)
        hi = np.asarray(hi, dtype=float).reshape(-1, 3)
        return chunked(self._enclose, lo, hi, np.asarray(modes).reshape(-1, 3))

    def _enclose(self, lo: np.ndarray, hi: np.ndarray, mode: Any) -> CellEnclosure:
        reach, limits, theta, data = self.leg_intervals(lo, hi, mode)
        det_sign = g_sign(*det_enclosure(self, lo, hi, theta, data=data))
        return CellEnclosure(reach=reach, limits=limits, det_sign=det_sign)

    def leg_intervals(self, lo: np.ndarray, hi: np.ndarray, mode: Any) -> tuple[np.ndarray, np.ndarray, list, list]:
        """Per leg over the boxes: reach and limit status, theta's interval over the reachable
        part, and the leg's box data (rho, beta, k ranges, cos gamma's range, holds) for the
        constraint columns."""
        k = len(lo)
        signs = np.broadcast_to(np.asarray(mode, dtype=float), (k, 3))
        reach = np.empty((k, 3), dtype=np.int8)
        limits = np.empty((k, 3), dtype=np.int8)
        a, b = self.proximal, self.distal
        diag = np.sqrt(((hi - lo) ** 2).sum(axis=1))
        half = 0.5 * (hi - lo)
        _, rho_c, beta_c, k_c = self._triangles(lo + half)
        theta_c = arm_solution(rho_c, beta_c, k_c, a, signs)[2]  # NaN where the centre is unreached
        theta, data = [], []
        for j in range(3):
            (u_lo, u_hi), (v_lo, v_hi), (h_lo, h_hi) = self.plat.leg_boxes(lo, hi, j)
            q_lo, q_hi = np.stack([u_lo, -h_hi], axis=1), np.stack([u_hi, -h_lo], axis=1)  # (u, -h): the arm's plane
            rho = distance_range(q_lo, q_hi, np.zeros(2))
            d_lo, d_hi, holds = direction_range(q_lo, q_hi, np.zeros(2))
            holds = holds | (rho[0] <= 1e-12 * (a + b))
            k_lo, k_hi = lifted_k_range(v_lo, v_hi, a, b)
            cg = (cos_range(*rho, a, k_lo)[0], cos_range(*rho, a, k_hi)[1])
            strict, never = arm_status(*cg, holds)
            reach[:, j] = np.where(strict, ALL, np.where(never, NONE, PARTIAL))
            t_lo, t_hi = arm_angle_range(d_lo, d_hi, *angle_range(*cg), signs[:, j])
            leg = {"rho": rho, "beta": (d_lo, d_hi), "v": (v_lo, v_hi), "u": (u_lo, u_hi), "h": (h_lo, h_hi),
                   "cg": cg, "holds": holds}  # fmt: skip
            # the triangle's range forgets that beta and gamma move together: where the box is
            # reachable throughout (theta's gradient bounded), the mean-value form is far tighter
            # (not over boxes it reaches nowhere or where it meets the arm's axis: unbounded there;
            # where the leg is undecided the gradient may be bounded on one side, which det A's
            # form in P reads: delta_constraints._closure_gradient)
            leg["dtheta"] = np.empty((k, 3, 2))
            leg["dtheta"][:] = (-np.inf, np.inf)
            rows = np.flatnonzero(~never & ~holds)
            if len(rows):
                part = {key: _take(val, rows) for key, val in leg.items()}
                leg["dtheta"][rows] = leg_gradients(self, lo[rows], hi[rows], j, part, signs[rows, j])["dtheta"]
            mid = 0.5 * (t_lo + t_hi)
            leg["theta_c"] = t_c = mid + np.remainder(theta_c[:, j] - mid + np.pi, TWO_PI) - np.pi
            with np.errstate(invalid="ignore"):  # inf * 0: an unbounded gradient along a flat axis
                spread = (np.abs(leg["dtheta"]).max(axis=-1) * half).sum(axis=1) + PAD * (1.0 + np.abs(t_c))
            ok = np.isfinite(spread) & np.isfinite(t_c)
            t_lo = np.where(ok, np.maximum(t_lo, t_c - spread), t_lo)
            t_hi = np.where(ok, np.minimum(t_hi, t_c + spread), t_hi)
            st = interval_in_limits(t_lo, t_hi, *self.joint_limits[j])
            st[reach[:, j] == NONE] = NONE
            # a transition cell needs a connected reachable part: near the arm's axis (the poles of
            # the reach torus) or where the unreachable hole about A_i is not much larger than the
            # cell, claim nothing over a crossed cell
            hole = math.sqrt(abs((a - b) * (a + b)))
            cut = (reach[:, j] == PARTIAL) & ((rho[0] < 4 * diag) | (hole < 4 * diag))
            st[cut & (st == ALL)] = PARTIAL
            limits[:, j] = st
            theta.append((t_lo, t_hi))
            data.append(leg)
        return reach, limits, theta, data

    def constraint_boxes(self, lo: np.ndarray, hi: np.ndarray, mode: Any, gradients: bool = False) -> ConstraintBoxes:
        """Per leg the reach (two sides of the torus), the arm angle's limits, then det A, over
        pose boxes with gradients (delta_constraints.py): what the connectedness proof reads."""
        lo = np.asarray(lo, dtype=float).reshape(-1, 3)
        value, grad, extra = delta_boxes(self, lo, np.asarray(hi, dtype=float).reshape(-1, 3), mode, gradients)
        return ConstraintBoxes(value, grad, extra, DELTA_CLOSED)

    def constraint_margins(self, points: np.ndarray, mode: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return delta_margins(self, points, mode)


def _take(value: Any, rows: np.ndarray) -> Any:
    """Rows of a leg's box data: an array, or a tuple of arrays (an interval)."""
    return tuple(v[rows] for v in value) if isinstance(value, tuple) else value[rows]


class DeltaDesign(BaseModel):
    """Base and platform radii, one proximal and one distal length, three joints' limits."""

    model_config = ConfigDict(extra="forbid")
    pose_dim: ClassVar[int] = 3  # (x, y, z)
    kind: Literal["delta"] = "delta"
    base_radius: Positive
    platform_radius: Positive
    proximal: Positive
    distal: Positive
    joint_limits: tuple[Limits, Limits, Limits]
    base_angles: tuple[Finite, Finite, Finite] = DEFAULT_ANGLES

    @field_validator("joint_limits")
    @classmethod
    def _limits(cls, v: Any) -> Any:
        check_joint_limits(v)
        return v

    @field_validator("base_angles")
    @classmethod
    def _angles(cls, v: Any) -> Any:
        if max(abs(g) for g in v) > 1000:
            raise ValueError("base angles must lie within [-1000, 1000] rad")
        for i in range(3):
            for j in range(i + 1, 3):
                gap = math.remainder(v[i] - v[j], TWO_PI)
                if abs(gap) < 1e-9:
                    raise ValueError(f"base angles {i + 1} and {j + 1} are equal modulo 2 pi")
        return v

    @model_validator(mode="after")
    def _reachable(self) -> DeltaDesign:
        if not sampled_reachable(self.build()):
            raise DesignError("joint_limits", NOTHING_REACHABLE)
        return self

    def build(self) -> Delta:
        return Delta(self.base_radius, self.platform_radius, self.proximal, self.distal, self.joint_limits,
                     self.base_angles)  # fmt: skip
