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
from functools import cached_property
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationInfo, field_validator, model_validator

from . import constraints as free
from . import five_bar_folds, rr_leg
from .fields import (
    Coordinate,
    Finite,
    NonNegative,
    ObstacleField,
    Positive,
    check_joint_limits,
    check_obstacles,
)
from .five_bar_constraints import FIVE_BAR_CLOSED, five_bar_boxes, five_bar_margins
from .intervals import LIMIT_TOL, interval_in_limits, is_full_turn, joint_in_limits, sine_sign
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
from .rr_leg import angle_range, arm_angle_range, arm_status
from .rr_leg import triangle_cos_range as _cos_range

PAD = 1e-12  # outward padding per unit of magnitude of every computed bound, against rounding


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _down(v: np.ndarray) -> np.ndarray:
    """v lowered by the relative pad (a bound computed with a few roundings)."""
    return v - PAD * (1.0 + np.abs(v))


def _up(v: np.ndarray) -> np.ndarray:
    return v + PAD * (1.0 + np.abs(v))


class FiveBar:
    """A five-bar design given by data; every length and limit is the design file's."""

    kind = "five-bar"
    dim = 2
    n_legs = 2
    joint_names = ("theta1", "theta2")
    sign_conventions: ClassVar[dict[str, str]] = {
        "branch_sign": "leg j: sign of the z component of (E_j - A_j) x (P - E_j), E_j its elbow, A_j its base; "
        "'+' means the distal link turns counter-clockwise from the proximal one",
        "working_mode": "the branch signs of the legs, leg 1 (first base) first, e.g. '+-'",
        "det_a_sign": "sign of the z component of (P - C) x (P - D), C and D the elbows; det A = 4 times it",
        "b_jj": "B_jj = -2 (E_j - A_j) x (P - E_j): opposite sign to the branch sign; 0 on leg j's serial singularity",
    }
    periodic = (False, False)

    # joint points: A_1, E_1, A_2, E_2, P; links between them (constraints.py)
    link_layout = free.LinkLayout(
        names=("leg 1 proximal", "leg 1 distal", "leg 2 proximal", "leg 2 distal"),
        ends=((0, 1), (1, 4), (2, 3), (3, 4)),
        legs=(0, 0, 1, 1),
        passive=("angle at P",),
    )

    def __init__(
        self, bases: Any, proximal: Any, distal: Any, joint_limits: Any, constraints: dict[str, Any] | None = None
    ) -> None:
        """`constraints`: the design's optional obstacles, link_radius, link_collisions, passive_limits."""
        self.free_constraints = free.from_fields(self.link_layout, constraints, passive=True)
        self.bases = np.asarray(bases, dtype=float).reshape(2, 2)
        self.proximal = np.asarray(proximal, dtype=float).reshape(2)
        self.distal = np.asarray(distal, dtype=float).reshape(2)
        self.joint_limits = np.asarray(joint_limits, dtype=float).reshape(2, 2)
        for arr in (self.bases, self.proximal, self.distal, self.joint_limits):
            arr.setflags(write=False)
        # det A = 4 b1 b2 sin(psi2 - psi1): below 1e-9 of its scale it is rounding noise around 0
        self.det_tolerance = 1e-9 * 4.0 * float(self.distal[0] * self.distal[1])
        self.serial_columns = ((0, 1), (4, 5))  # constraint_boxes' reach columns of each leg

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
            **(self.free_constraints.describe() if self.free_constraints is not None else {}),
        }

    # ---------------------------------------------------------------- workspace
    def workspace_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Intersection over legs of (bounding box of the elbow arc) grown by the distal length."""
        lo, hi = np.full(2, -np.inf), np.full(2, np.inf)
        for j in range(2):
            t_lo, t_hi = self.joint_limits[j]
            angles = [t_lo, t_hi]
            if is_full_turn(t_lo, t_hi):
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
            theta, within = joint_in_limits(phi - mode[j] * gamma, *self.joint_limits[j], LIMIT_TOL)
            joints[:, j] = np.where(usable, theta, np.nan)
            in_limits[:, j] = usable & within
        return IKResult(joints=joints, reach=reach, in_limits=in_limits, violated=self._violated(points, joints))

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
        raw = phi - signs * gamma  # (modes, k, legs)
        theta, within = np.empty_like(raw), np.empty(raw.shape, dtype=bool)
        for j in range(2):  # the limit logic of `inverse_kinematics` (full turns: no wall)
            theta[..., j], within[..., j] = joint_in_limits(raw[..., j], *self.joint_limits[j], LIMIT_TOL)
        joints = np.where(reach, theta, np.nan)
        in_limits = reach & within
        psi = phi + signs * eps
        det = 4 * self.distal[0] * self.distal[1] * np.sin(psi[..., 1] - psi[..., 0])
        det = np.where(reach.all(axis=1), det, np.nan)
        iks = [
            IKResult(joints=joints[m], reach=reach, in_limits=in_limits[m], violated=self._violated(p, joints[m]))
            for m in range(len(signs))
        ]
        return iks, det

    def all_modes_small(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """`all_modes` of a few points as arrays (valid, joints, det A), each [point, mode]:
        compiled (five_bar_small.py), bit for bit the same values. None with free-configuration
        constraints."""
        if self.free_constraints is not None:
            return None
        from .five_bar_small import all_modes_small  # numba, loaded on first use

        return all_modes_small(points, *self._small_args)

    @cached_property
    def _small_args(self) -> tuple[np.ndarray, ...]:
        full = np.array([is_full_turn(lo, hi) for lo, hi in self.joint_limits.tolist()])
        modes = np.asarray(self.modes, dtype=np.int64)
        return self.bases, self.proximal, self.distal, self.joint_limits, full, modes

    # ------------------------------------------------------- free configurations
    def _violated(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray | None:
        """Exact constraint check of each configuration (NaN joints: none, -1)."""
        if self.free_constraints is None:
            return None
        out = np.full(len(points), -1, dtype=np.int64)
        rows = np.flatnonzero(np.isfinite(joints).all(axis=1))
        if len(rows):
            p, e = points[rows], self.elbows(joints[rows])
            pts = np.stack([self.bases[0] + 0 * p, e[:, 0], self.bases[1] + 0 * p, e[:, 1], p], axis=1)
            u, v = p - e[:, 0], p - e[:, 1]
            ang = np.arctan2(_cross(u, v), (u * v).sum(axis=1))[:, None]
            out[rows] = self.free_constraints.violated(free.LinkBoxes(pts, pts, ang, ang))
        return out

    def link_boxes(self, lo: np.ndarray, hi: np.ndarray, mode: WorkingMode) -> free.LinkBoxes:
        """Boxes of A_j, E_j, P over each cell; E_j from theta_j's interval, intersected with
        P - b_j (cos psi_j, sin psi_j); the passive angle at P is psi_2 - psi_1."""
        lo, hi = np.asarray(lo, dtype=float).reshape(-1, 2), np.asarray(hi, dtype=float).reshape(-1, 2)
        return self._boxes(lo, hi, [self._leg_intervals(lo, hi, j, mode[j])[2:] for j in range(2)])

    def _boxes(self, lo: np.ndarray, hi: np.ndarray, angles: list[tuple[np.ndarray, ...]], rows: Any = None) -> Any:
        """LinkBoxes from the (theta_lo, theta_hi, psi_lo, psi_hi) of each leg (over `rows` of them)."""
        pts_lo = np.empty((len(lo), 5, 2))
        pts_hi = np.empty((len(lo), 5, 2))
        psi = []
        for j in range(2):
            t_lo, t_hi, p_lo, p_hi = angles[j] if rows is None else (x[rows] for x in angles[j])
            a, b = self.proximal[j], self.distal[j]
            e_lo, e_hi = free.elbow_box(self.bases[j], a, b, (t_lo, t_hi), (p_lo, p_hi), lo, hi)
            pts_lo[:, 2 * j], pts_hi[:, 2 * j] = self.bases[j], self.bases[j]
            pts_lo[:, 2 * j + 1], pts_hi[:, 2 * j + 1] = e_lo, e_hi
            psi.append((p_lo, p_hi))
        pts_lo[:, 4], pts_hi[:, 4] = lo, hi
        passive_lo = (psi[1][0] - psi[0][1])[:, None]
        passive_hi = (psi[1][1] - psi[0][0])[:, None]
        return free.LinkBoxes(pts_lo, pts_hi, passive_lo, passive_hi)

    def _leg_intervals(self, lo: np.ndarray, hi: np.ndarray, j: int, s: np.ndarray | int) -> tuple[np.ndarray, ...]:
        """Leg j over each cell, branch sign s (one, or one per cell): reach status (ALL/PARTIAL/NONE), the lower
        bound of r = |P - A_j|, and theta_j's and psi_j's intervals over the reachable part."""
        a, b = self.proximal[j], self.distal[j]
        base = self.bases[j]
        center = 0.5 * (lo + hi)
        corners = np.stack([lo, np.stack([hi[:, 0], lo[:, 1]], 1), hi, np.stack([lo[:, 0], hi[:, 1]], 1)], axis=1)
        gap = np.maximum(np.maximum(lo - base, base - hi), 0.0)  # differences: correctly rounded
        r_lo = np.hypot(gap[:, 0], gap[:, 1]) * (1.0 - PAD)  # hypot: within an ulp, so a relative pad
        far = np.maximum(np.abs(lo - base), np.abs(hi - base))
        r_hi = np.hypot(far[:, 0], far[:, 1]) * (1.0 + PAD)
        # direction range: attained at the corners when the cell does not hold the base
        phi_c = np.arctan2(center[:, 1] - base[1], center[:, 0] - base[0])
        ang = np.arctan2(corners[..., 1] - base[1], corners[..., 0] - base[0]) - phi_c[:, None]
        ang = np.mod(ang + np.pi, 2 * np.pi) - np.pi
        holds_base = r_lo <= PAD
        phi_lo = np.where(holds_base, phi_c - np.pi, phi_c + ang.min(axis=1)) - PAD
        phi_hi = np.where(holds_base, phi_c + np.pi, phi_c + ang.max(axis=1)) + PAD
        cg_lo, cg_hi = _cos_range(r_lo, r_hi, a, b)
        ce_lo, ce_hi = _cos_range(r_lo, r_hi, b, a)
        (strict, never), (strict_e, never_e) = (arm_status(c_lo, c_hi, holds_base)
                                                for c_lo, c_hi in ((cg_lo, cg_hi), (ce_lo, ce_hi)))
        strict, never = strict & strict_e, never | never_e
        reach = np.where(strict, ALL, np.where(never, NONE, PARTIAL)).astype(np.int8)
        g_lo, g_hi = angle_range(cg_lo, cg_hi)
        e_lo, e_hi = angle_range(ce_lo, ce_hi)
        t_lo, t_hi = arm_angle_range(phi_lo, phi_hi, g_lo, g_hi, s)
        p_lo, p_hi = arm_angle_range(phi_lo, phi_hi, e_lo, e_hi, -s)  # psi = delta + s eps
        return reach, r_lo, t_lo, t_hi, p_lo, p_hi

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

    def reach_margin(self, points: np.ndarray, leg: int | None = None) -> np.ndarray:
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        legs = range(2) if leg is None else [leg]
        out = np.empty((len(p), len(legs)))
        for col, j in enumerate(legs):
            r = np.hypot(*(p - self.bases[j]).T)
            a, b = self.proximal[j], self.distal[j]
            out[:, col] = np.minimum(a + b - r, r - abs(a - b))
        return out

    def reach_on_segment(self, p0: np.ndarray, p1: np.ndarray, leg: int) -> np.ndarray:
        """Per straight pose segment p0[i] -> p1[i]: leg `leg` reaches all of it, its serial
        singularity included (rr_leg.py: the platform point is P itself)."""
        return rr_leg.reaches_along(self.bases[leg], self.proximal[leg], self.distal[leg], p0, p1)

    def forward_kinematics(self, joints: np.ndarray, sign: int) -> np.ndarray:
        """P of each joint vector with det A of sign `sign` (NaN where the distal circles miss)."""
        return five_bar_folds.forward_kinematics(self, np.asarray(joints, dtype=float).reshape(-1, 2), sign)

    def constraint_boxes(self, lo: np.ndarray, hi: np.ndarray, mode: Any, gradients: bool = False) -> ConstraintBoxes:
        """Both legs' reach and joint limits and det A's sine over boxes of P, with gradients
        (five_bar_constraints.py): what the connectedness proof reads."""
        lo = np.asarray(lo, dtype=float).reshape(-1, 2)
        value, grad, extra = five_bar_boxes(self, lo, np.asarray(hi, dtype=float).reshape(-1, 2), mode, gradients)
        return ConstraintBoxes(value, grad, extra, FIVE_BAR_CLOSED)

    def constraint_margins(self, points: np.ndarray, mode: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return five_bar_margins(self, points, mode)

    def fold_bridges(self, max_gap: float) -> list[JointBridge]:
        """Joins through legs folded on a singular circle of radius <= max_gap about their base,
        proven in joint space (five_bar_folds.py). The proof does not cover obstacles, link
        collisions or passive limits along the path, so a design with any of them gets none
        (conservative: a join may be missed, never invented)."""
        if self.free_constraints is not None:
            return []
        return five_bar_folds.fold_bridges(self, max_gap)

    def fold_path_enclosure(
        self, lo: np.ndarray, hi: np.ndarray, mode: WorkingMode, leg: int, psi_lo: np.ndarray, psi_hi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Over point boxes where leg `leg` is held by its own joint (its distal direction known to
        lie in [psi_lo, psi_hi]): (the other leg reaches strictly within its limits, det A sign)."""
        k = 1 - leg
        reach, _, t_lo, t_hi, p_lo, p_hi = self._leg_intervals(lo, hi, k, mode[k])
        ok = (reach == ALL) & (interval_in_limits(t_lo, t_hi, *self.joint_limits[k]) == ALL)
        psi = [(psi_lo - PAD, psi_hi + PAD), (p_lo, p_hi)]
        if leg == 1:
            psi.reverse()
        return ok, sine_sign(psi[1][0] - psi[0][1], psi[1][1] - psi[0][0])

    def fold_segments(self, fold: np.ndarray, ends: np.ndarray, mode: WorkingMode, leg: int, sign: int) -> np.ndarray:
        """Straight segments from P on the base of leg `leg`, folded (a = b), to ends[i], proven
        regular in `mode` with det A of `sign` but for the fold itself (rr_leg.prove_fold_segments,
        as the 3-RRR's). None proven with free constraints (obstacles, collisions, passive limits:
        the proof does not cover them), as for the fold bridges."""
        fold = np.asarray(fold, dtype=float)
        ends = np.asarray(ends, dtype=float).reshape(-1, 2)
        a = self.proximal[leg]
        if self.free_constraints is not None or np.abs(fold - self.bases[leg]).max() > 1e-12 * (1 + a):
            return np.zeros(len(ends), dtype=bool)
        scale = 1.0 + np.abs(self.bases).max() + self.proximal.sum() + self.distal.sum()

        def enclosure(lo: np.ndarray, hi: np.ndarray, psi_lo: np.ndarray, psi_hi: np.ndarray) -> tuple:
            return self.fold_path_enclosure(lo, hi, mode, leg, psi_lo, psi_hi)

        return rr_leg.prove_fold_segments(self.bases[leg], a, self.distal[leg], mode[leg], self.joint_limits[leg],
                                          ends, fold, ends, sign, enclosure, scale)  # fmt: skip

    # ------------------------------------------------------------- enclosures
    def enclose_modes(self, lo: np.ndarray, hi: np.ndarray, modes: np.ndarray) -> CellEnclosure:
        """`enclose` with a working mode per box (modes: (k, 2) branch signs): one call for the
        boxes of every mode (a plan's straight segments are bisected in both modes together), the
        same arithmetic elementwise."""
        return self.enclose(lo, hi, np.asarray(modes).reshape(-1, 2))

    def enclose(self, lo: np.ndarray, hi: np.ndarray, mode: WorkingMode | np.ndarray) -> CellEnclosure:
        lo = np.asarray(lo, dtype=float).reshape(-1, 2)
        hi = np.asarray(hi, dtype=float).reshape(-1, 2)
        k = len(lo)
        signs = np.broadcast_to(np.asarray(mode), (k, 2))  # one mode, or one per box
        reach = np.empty((k, 2), dtype=np.int8)
        limits = np.empty((k, 2), dtype=np.int8)
        psi, theta = [], []
        for j in range(2):
            a, b = self.proximal[j], self.distal[j]
            reach[:, j], r_lo, t_lo, t_hi, p_lo, p_hi = self._leg_intervals(lo, hi, j, signs[:, j])
            psi.append((p_lo, p_hi))
            theta.append((t_lo, t_hi))
            limits[:, j] = interval_in_limits(t_lo, t_hi, *self.joint_limits[j])
            limits[reach[:, j] == NONE, j] = NONE
            # a transition cell needs a connected reachable part: an inner reach circle not much
            # larger than the cell may cut it in two, so claim nothing over such a cell
            diag = np.hypot(*(hi - lo).T)
            cut = (reach[:, j] == PARTIAL) & (r_lo < abs(a - b) + diag) & (abs(a - b) < 4 * diag)
            limits[cut & (limits[:, j] == ALL), j] = PARTIAL
        det_sign = sine_sign(psi[1][0] - psi[0][1], psi[1][1] - psi[0][0])
        enc = CellEnclosure(reach=reach, limits=limits, det_sign=det_sign)
        if self.free_constraints is None:
            return enc
        rows = np.flatnonzero(~((reach == NONE).any(axis=1) | (limits == NONE).any(axis=1)))
        boxes = self._boxes(lo[rows], hi[rows], [(*t, *p) for t, p in zip(theta, psi, strict=True)], rows)
        return self.free_constraints.enclose(enc, boxes, rows)


PAPER_DESIGN: dict[str, Any] = {
    "kind": "five-bar",
    "bases": [[0.0, 0.0], [7.0, 0.0]],
    "proximal": [8.0, 8.0],
    "distal": [5.0, 5.0],
    "joint_limits": [[0.0, np.pi], [0.0, np.pi]],
}


class FiveBarDesign(BaseModel):
    """Two bases, proximal then distal length per leg, closed joint limits in radians
    (|limit| <= 1000; a span of 2 pi, within 1e-9, is a full-turn joint without limits);
    optional free-configuration constraints (obstacles, link_radius, link_collisions,
    passive_limits: the signed angle at P from P - E_1 to P - E_2, within (-pi, pi])."""

    model_config = ConfigDict(extra="forbid")
    pose_dim: ClassVar[int] = 2  # (x, y)
    kind: Literal["five-bar"] = "five-bar"
    bases: tuple[tuple[Coordinate, Coordinate], tuple[Coordinate, Coordinate]]
    proximal: tuple[Positive, Positive]
    distal: tuple[Positive, Positive]
    joint_limits: tuple[tuple[Finite, Finite], tuple[Finite, Finite]]
    link_radius: NonNegative = 0.0
    link_collisions: bool = False
    passive_limits: tuple[Finite, Finite] | None = None
    obstacles: list[ObstacleField] = []

    @field_validator("passive_limits")
    @classmethod
    def _passive(cls, v: Any) -> Any:
        if v is not None:
            lo, hi = v
            if not (-math.pi < lo < hi <= math.pi + 1e-12):
                raise ValueError(f"needs -pi < lower < upper <= pi, got [{lo}, {hi}]")
        return v

    @field_validator("obstacles")
    @classmethod
    def _clear_of_bases(cls, v: list[Any], info: ValidationInfo) -> list[Any]:
        return check_obstacles(v, info.data.get("bases"), info.data.get("link_radius", 0.0))

    @field_validator("joint_limits")
    @classmethod
    def _limits(cls, v: Any) -> Any:
        check_joint_limits(v)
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
        extra = self.model_dump(include={"obstacles", "link_radius", "link_collisions", "passive_limits"})
        return FiveBar(self.bases, self.proximal, self.distal, self.joint_limits, extra)
