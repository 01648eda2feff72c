"""The planar five-bar (two RR legs meeting at the platform point P).

Leg j: base A_j, proximal link a_j to the elbow E_j, distal link b_j to P. In the
triangle (A_j, E_j, P), with r = |P - A_j| and phi the direction of P - A_j:
cos gamma = (a^2 + r^2 - b^2) / (2 a r) (angle at the base), cos eps = (b^2 + r^2 -
a^2) / (2 b r) (angle at P); with branch sign s, theta_j = phi - s gamma and the distal
link points along psi_j = phi + s eps. det A = 4 (P - C) x (P - D) = 4 b_1 b_2
sin(psi_2 - psi_1). These are functions of r and phi alone, which is what makes the
cell enclosures tight (design-notes.md).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, field_validator, model_validator

from .fields import Finite, Positive
from .intervals import interval_in_limits, sine_sign, wrap_into
from .mechanism import ALL, NONE, PARTIAL, CellEnclosure, IKResult, WorkingMode, working_modes

PAD = 1e-12  # outward padding of every computed bound, against floating-point rounding
LIMIT_TOL = 1e-12


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _cos_range(r_lo: np.ndarray, r_hi: np.ndarray, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact range of (a^2 + r^2 - b^2) / (2 a r) over r in [r_lo, r_hi] (r_lo may be 0)."""
    k = (a * a - b * b) / (2.0 * a)

    def f(r: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            head = np.where(r > 0, k / np.where(r > 0, r, 1.0), np.copysign(np.inf, k) if k else 0.0)
        return head + r / (2.0 * a)

    f_lo, f_hi = f(r_lo), f(r_hi)
    lo, hi = np.minimum(f_lo, f_hi), np.maximum(f_lo, f_hi)
    if k > 0:  # one interior minimum at r* = sqrt(a^2 - b^2), value r*/a
        r_star = np.sqrt(a * a - b * b)
        lo = np.where((r_lo < r_star) & (r_star < r_hi), r_star / a, lo)
    return lo - PAD, hi + PAD


class FiveBar:
    """A five-bar design given by data; every length and limit is the design file's."""

    kind = "five-bar"
    dim = 2
    n_legs = 2
    joint_names = ("theta1", "theta2")

    def __init__(self, bases: Any, proximal: Any, distal: Any, joint_limits: Any) -> None:
        self.bases = np.asarray(bases, dtype=float).reshape(2, 2)
        self.proximal = np.asarray(proximal, dtype=float).reshape(2)
        self.distal = np.asarray(distal, dtype=float).reshape(2)
        self.joint_limits = np.asarray(joint_limits, dtype=float).reshape(2, 2)
        for arr in (self.bases, self.proximal, self.distal, self.joint_limits):
            arr.setflags(write=False)
        # det A = 4 b1 b2 sin(psi2 - psi1): below 1e-9 of its scale it is rounding noise around 0
        self.det_tolerance = 1e-9 * 4.0 * float(self.distal[0] * self.distal[1])

    @property
    def modes(self) -> tuple[WorkingMode, ...]:
        return working_modes(self.n_legs)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "bases": self.bases.tolist(),
            "proximal": self.proximal.tolist(),
            "distal": self.distal.tolist(),
            "joint_limits": self.joint_limits.tolist(),
        }

    # ---------------------------------------------------------------- workspace
    def workspace_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Intersection over legs of (bounding box of the elbow arc) grown by the distal length."""
        lo, hi = np.full(2, -np.inf), np.full(2, np.inf)
        for j in range(2):
            t_lo, t_hi = self.joint_limits[j]
            angles = [t_lo, t_hi]
            if t_hi - t_lo >= 2 * np.pi:
                angles += [0.0, np.pi / 2, np.pi, 1.5 * np.pi]
            else:
                k0 = np.ceil(t_lo / (np.pi / 2))
                angles += [k * np.pi / 2 for k in np.arange(k0, np.floor(t_hi / (np.pi / 2)) + 1)]
            ang = np.asarray(angles)
            elbows = self.bases[j] + self.proximal[j] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
            lo = np.maximum(lo, elbows.min(axis=0) - self.distal[j])
            hi = np.minimum(hi, elbows.max(axis=0) + self.distal[j])
        return lo, hi

    # ------------------------------------------------------------- point-wise
    def _leg_geometry(self, points: np.ndarray, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        a, b = self.proximal[j], self.distal[j]
        d = points - self.bases[j]
        r = np.hypot(d[:, 0], d[:, 1])
        phi = np.arctan2(d[:, 1], d[:, 0])
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # r -> 0: unreachable
            cg = (a * a + r * r - b * b) / (2 * a * r)
            ce = (b * b + r * r - a * a) / (2 * b * r)
        return r, phi, cg, ce

    def inverse_kinematics(self, points: np.ndarray, mode: WorkingMode, tol: float = 0.0) -> IKResult:
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        k = len(points)
        joints = np.full((k, 2), np.nan)
        reach = np.zeros((k, 2), dtype=bool)
        in_limits = np.zeros((k, 2), dtype=bool)
        for j in range(2):
            r, phi, cg, _ = self._leg_geometry(points, j)
            reach[:, j] = (r > 0) & (np.abs(cg) < 1)
            usable = (r > 0) & (np.abs(cg) <= 1 + tol)
            gamma = np.arccos(np.clip(cg, -1.0, 1.0))
            lim_lo, lim_hi = self.joint_limits[j]
            theta = wrap_into(phi - mode[j] * gamma + LIMIT_TOL, np.asarray(lim_lo)) - LIMIT_TOL
            joints[:, j] = np.where(usable, theta, np.nan)
            in_limits[:, j] = usable & (theta >= lim_lo - LIMIT_TOL) & (theta <= lim_hi + LIMIT_TOL)
        return IKResult(joints=joints, reach=reach, in_limits=in_limits)

    def all_modes(self, points: np.ndarray) -> tuple[list[IKResult], np.ndarray]:
        """IK of every mode at once: the leg triangles do not depend on the branch signs.

        Both legs in one set of array operations (a small query is bound by the number of
        numpy calls); elementwise the same arithmetic as `_leg_geometry` and `inverse_kinematics`."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        signs = np.asarray(self.modes, dtype=float)[:, None, :]  # (modes, 1, legs)
        a, b = self.proximal, self.distal
        d = p[:, None, :] - self.bases[None]  # (k, legs, 2)
        r = np.hypot(d[..., 0], d[..., 1])
        phi = np.arctan2(d[..., 1], d[..., 0])
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # r -> 0: unreachable
            cg = (a * a + r * r - b * b) / (2 * a * r)
            ce = (b * b + r * r - a * a) / (2 * b * r)
        reach = (r > 0) & (np.abs(cg) < 1)  # (k, legs)
        gamma = np.arccos(np.clip(cg, -1.0, 1.0))
        eps = np.arccos(np.clip(ce, -1.0, 1.0))
        lim_lo, lim_hi = self.joint_limits[:, 0], self.joint_limits[:, 1]
        theta = lim_lo + np.mod(phi - signs * gamma + LIMIT_TOL - lim_lo, 2 * np.pi) - LIMIT_TOL  # (modes, k, legs)
        joints = np.where(reach, theta, np.nan)
        in_limits = reach & (theta >= lim_lo - LIMIT_TOL) & (theta <= lim_hi + LIMIT_TOL)
        psi = phi + signs * eps
        det = 4 * self.distal[0] * self.distal[1] * np.sin(psi[..., 1] - psi[..., 0])
        det = np.where(reach.all(axis=1), det, np.nan)
        iks = [IKResult(joints=joints[m], reach=reach, in_limits=in_limits[m]) for m in range(len(signs))]
        return iks, det

    def elbows(self, joints: np.ndarray) -> np.ndarray:
        """(k, legs, 2) elbow positions E_j."""
        joints = np.asarray(joints, dtype=float).reshape(-1, 2)
        unit = np.stack([np.cos(joints), np.sin(joints)], axis=-1)
        return self.bases[None, :, :] + self.proximal[None, :, None] * unit

    def det_a(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        e = self.elbows(joints)
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        return 4.0 * _cross(p - e[:, 0], p - e[:, 1])

    def b_diag(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        e = self.elbows(joints)
        p = np.asarray(points, dtype=float).reshape(-1, 2)[:, None, :]
        return -2.0 * _cross(e - self.bases[None], p - e)

    def constraints(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        e = self.elbows(joints)
        p = np.asarray(points, dtype=float).reshape(-1, 2)[:, None, :]
        return ((p - e) ** 2).sum(axis=-1) - self.distal[None] ** 2

    def branch_signs(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        e = self.elbows(joints)
        p = np.asarray(points, dtype=float).reshape(-1, 2)[:, None, :]
        c = _cross(e - self.bases[None], p - e)
        scale = self.proximal * self.distal
        return np.where(np.abs(c) > 1e-12 * scale, np.sign(c), 0).astype(int)

    def reach_margin(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        out = np.empty((len(p), 2))
        for j in range(2):
            r = np.hypot(*(p - self.bases[j]).T)
            a, b = self.proximal[j], self.distal[j]
            out[:, j] = np.minimum(a + b - r, r - abs(a - b))
        return out

    # ------------------------------------------------------------- enclosures
    def enclose(self, lo: np.ndarray, hi: np.ndarray, mode: WorkingMode) -> CellEnclosure:
        lo = np.asarray(lo, dtype=float).reshape(-1, 2)
        hi = np.asarray(hi, dtype=float).reshape(-1, 2)
        k = len(lo)
        reach = np.empty((k, 2), dtype=np.int8)
        limits = np.empty((k, 2), dtype=np.int8)
        psi = []
        center = 0.5 * (lo + hi)
        corners = np.stack([lo, np.stack([hi[:, 0], lo[:, 1]], 1), hi, np.stack([lo[:, 0], hi[:, 1]], 1)], axis=1)
        for j in range(2):
            a, b, s = self.proximal[j], self.distal[j], mode[j]
            base = self.bases[j]
            gap = np.maximum(np.maximum(lo - base, base - hi), 0.0)
            r_lo = np.hypot(gap[:, 0], gap[:, 1])
            far = np.maximum(np.abs(lo - base), np.abs(hi - base))
            r_hi = np.hypot(far[:, 0], far[:, 1])
            # direction range: attained at the corners when the cell does not hold the base
            phi_c = np.arctan2(center[:, 1] - base[1], center[:, 0] - base[0])
            ang = np.arctan2(corners[..., 1] - base[1], corners[..., 0] - base[0]) - phi_c[:, None]
            ang = np.mod(ang + np.pi, 2 * np.pi) - np.pi
            holds_base = r_lo <= 1e-12
            phi_lo = np.where(holds_base, phi_c - np.pi, phi_c + ang.min(axis=1)) - PAD
            phi_hi = np.where(holds_base, phi_c + np.pi, phi_c + ang.max(axis=1)) + PAD
            cg_lo, cg_hi = _cos_range(r_lo, r_hi, a, b)
            ce_lo, ce_hi = _cos_range(r_lo, r_hi, b, a)
            strict = (cg_lo > -1) & (cg_hi < 1) & (ce_lo > -1) & (ce_hi < 1) & ~holds_base
            never = (cg_lo > 1) | (cg_hi < -1) | (ce_lo > 1) | (ce_hi < -1)
            reach[:, j] = np.where(strict, ALL, np.where(never, NONE, PARTIAL))
            g_lo = np.arccos(np.clip(cg_hi, -1, 1)) - PAD
            g_hi = np.arccos(np.clip(cg_lo, -1, 1)) + PAD
            e_lo = np.arccos(np.clip(ce_hi, -1, 1)) - PAD
            e_hi = np.arccos(np.clip(ce_lo, -1, 1)) + PAD
            if s > 0:
                t_lo, t_hi = phi_lo - g_hi, phi_hi - g_lo
                psi.append((phi_lo + e_lo, phi_hi + e_hi))
            else:
                t_lo, t_hi = phi_lo + g_lo, phi_hi + g_hi
                psi.append((phi_lo - e_hi, phi_hi - e_lo))
            limits[:, j] = interval_in_limits(t_lo, t_hi, *self.joint_limits[j])
            limits[reach[:, j] == NONE, j] = NONE
            # a transition cell needs a connected reachable part: an inner reach circle not much
            # larger than the cell may cut it in two, so claim nothing over such a cell
            diag = np.hypot(*(hi - lo).T)
            cut = (reach[:, j] == PARTIAL) & (r_lo < abs(a - b) + diag) & (abs(a - b) < 4 * diag)
            limits[cut & (limits[:, j] == ALL), j] = PARTIAL
        det_sign = sine_sign(psi[1][0] - psi[0][1], psi[1][1] - psi[0][0])
        return CellEnclosure(reach=reach, limits=limits, det_sign=det_sign)


PAPER_DESIGN: dict[str, Any] = {
    "kind": "five-bar",
    "bases": [[0.0, 0.0], [7.0, 0.0]],
    "proximal": [8.0, 8.0],
    "distal": [5.0, 5.0],
    "joint_limits": [[0.0, np.pi], [0.0, np.pi]],
}


class FiveBarDesign(BaseModel):
    """Two bases, proximal then distal length per leg, closed joint limits in radians."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["five-bar"] = "five-bar"
    bases: tuple[tuple[Finite, Finite], tuple[Finite, Finite]]
    proximal: tuple[Positive, Positive]
    distal: tuple[Positive, Positive]
    joint_limits: tuple[tuple[Finite, Finite], tuple[Finite, Finite]]

    @field_validator("joint_limits")
    @classmethod
    def _limits(cls, v: Any) -> Any:
        for j, (lo, hi) in enumerate(v):
            if not lo < hi:
                raise ValueError(f"leg {j + 1}: empty limits, lower {lo} is not below upper {hi}")
            if hi - lo > 2 * math.pi + 1e-12:
                raise ValueError(f"leg {j + 1}: limits span more than a full turn")
        return v

    @model_validator(mode="after")
    def _workspace(self) -> FiveBarDesign:
        if self.bases[0] == self.bases[1]:
            raise ValueError("the two bases coincide")
        lo, hi = self.build().workspace_box()
        if (lo >= hi).any():
            raise ValueError("the legs' reachable sets do not overlap: the workspace is empty")
        return self

    def build(self) -> FiveBar:
        return FiveBar(self.bases, self.proximal, self.distal, self.joint_limits)
