"""The revolute arm with a rod (the five-bar's, the 3-RRR's and, lifted into 3-D, the Delta's
leg): its elbow triangle over intervals, and where it reaches along a straight path of its
platform point.

In the arm's plane the leg is a triangle with sides a (the arm, at the base A), the rod's
length in that plane and r = |Q - A|, Q the platform point in the plane. With k = (a^2 - b'^2) /
(2 a), b' the in-plane rod length, cos gamma = k / r + r / (2 a) at A, and theta = delta - s gamma
(delta the direction of Q - A, s the branch sign). A planar leg has b' = b; the Delta's rod leaves
the plane by v (its offset along the joint axis), b'^2 = b^2 - v^2, so k varies over a cell:
`cos_range` takes a k per box, and every mechanism built of such legs shares it.

The leg (base A, proximal a, distal b) reaches its platform point B exactly when
|a - b| <= |B - A| <= a + b. Along a straight path B(t) = B0 + t (B1 - B0), |B(t) - A|^2 is a convex
quadratic in t: its maximum is at an end, its minimum at an end or at the foot of the
perpendicular from A. So "the leg reaches every point of the path" is decided by the two ends
and that one interior point, with no sampling: what lets a plan end a segment exactly on the
leg's serial singularity (a transition configuration), where no cell enclosure can decide.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .intervals import interval_in_limits
from .mechanism import ALL

PAD = 1e-12  # outward padding per unit of magnitude of every computed bound, against rounding
ROUNDING = 1e-12  # relative to a + b: how far beyond its reach a computed end may lie (a point
# bisected onto the singularity, or computed from its joints, sits within rounding of it)


def reaches_along(base: np.ndarray, a: float, b: float, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """For each path b0[i] -> b1[i] of the platform point (k, 2): the leg reaches all of it (its
    serial singularities included, so a path may end on one, to within ROUNDING)."""
    b0, b1 = np.asarray(b0, dtype=float).reshape(-1, 2), np.asarray(b1, dtype=float).reshape(-1, 2)
    d0, d1 = b0 - base, b1 - base
    r0, r1 = np.hypot(d0[:, 0], d0[:, 1]), np.hypot(d1[:, 0], d1[:, 1])
    step = b1 - b0
    length2 = (step * step).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        foot = -(d0 * step).sum(axis=1) / length2  # t of the point nearest to A on the line
        line = np.abs(d0[:, 0] * step[:, 1] - d0[:, 1] * step[:, 0]) / np.sqrt(length2)
    nearest = np.where((length2 > 0) & (foot > 0) & (foot < 1), line, np.minimum(r0, r1))
    slack = ROUNDING * (a + b)
    return (np.maximum(r0, r1) <= a + b + slack) & (nearest >= abs(a - b) - slack)


def cos_range(r_lo: np.ndarray, r_hi: np.ndarray, a: float, k: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Range of k / r + r / (2 a) over r in [r_lo, r_hi] (r_lo may be 0), one k per box, padded
    relative to the terms' magnitudes (k / r and r / (2 a) each carry a few ulps of rounding).
    Where k > 0 it has one interior minimum at r* = sqrt(2 a k), of value r* / a."""
    k = np.asarray(k, dtype=float)
    r_lo = np.maximum(r_lo, 0.0)

    def f(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        with np.errstate(divide="ignore", invalid="ignore"):
            head = np.where(r > 0, k / np.where(r > 0, r, 1.0), np.where(k != 0, np.copysign(np.inf, k), 0.0))
        tail = r / (2.0 * a)
        return head + tail, PAD * (1.0 + np.abs(head) + tail)

    (f_lo, p_lo), (f_hi, p_hi) = f(r_lo), f(r_hi)
    with np.errstate(invalid="ignore"):  # inf - inf where r = 0: the bound stays infinite
        lo = np.minimum(np.where(np.isfinite(f_lo), f_lo - p_lo, f_lo), np.where(np.isfinite(f_hi), f_hi - p_hi, f_hi))
        hi = np.maximum(np.where(np.isfinite(f_lo), f_lo + p_lo, f_lo), np.where(np.isfinite(f_hi), f_hi + p_hi, f_hi))
    r_star = np.sqrt(np.maximum(2.0 * a * k, 0.0))
    interior = (k > 0) & (r_lo < r_star) & (r_star < r_hi)
    return np.where(interior, r_star / a - PAD * (1.0 + r_star / a), lo), hi


def triangle_cos_range(r_lo: np.ndarray, r_hi: np.ndarray, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact range of (a^2 + r^2 - b^2) / (2 a r) over r in [r_lo, r_hi], padded: the cosine of
    the angle at A of a triangle with sides a (at A), b (opposite) and r (k computed without the
    cancellation of a^2 - b^2)."""
    return cos_range(r_lo, r_hi, a, (a - b) * (a + b) / (2.0 * a))


def arm_status(cg_lo: np.ndarray, cg_hi: np.ndarray, holds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(strict, never) over boxes from cos gamma's range: the leg reaches every point strictly
    (|cos gamma| < 1, the box away from the base), or none."""
    return (cg_lo > -1) & (cg_hi < 1) & ~holds, (cg_lo > 1) | (cg_hi < -1)


def angle_range(cg_lo: np.ndarray, cg_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """gamma = arccos(cos gamma)'s range over the reachable part, padded."""
    return np.arccos(np.clip(cg_hi, -1, 1)) - PAD, np.arccos(np.clip(cg_lo, -1, 1)) + PAD


def arm_angle_range(
    d_lo: np.ndarray, d_hi: np.ndarray, g_lo: np.ndarray, g_hi: np.ndarray, s: np.ndarray | int
) -> tuple[np.ndarray, np.ndarray]:
    """theta = delta - s gamma over boxes: delta in [d_lo, d_hi], gamma in [g_lo, g_hi]."""
    up = np.asarray(s) > 0
    return np.where(up, d_lo - g_hi, d_lo + g_lo), np.where(up, d_hi - g_lo, d_hi + g_hi)


def lifted_k(v2: np.ndarray, a: float, b: float) -> np.ndarray:
    """k = (a^2 - b'^2) / (2 a) of a rod that leaves the arm's plane by v (v2 = v^2): b'^2 = b^2 - v^2."""
    return ((a - b) * (a + b) + v2) / (2.0 * a)


def lifted_k_range(v_lo: np.ndarray, v_hi: np.ndarray, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """lifted_k's range over v in [v_lo, v_hi], padded."""
    sq_lo = np.where((v_lo <= 0) & (v_hi >= 0), 0.0, np.minimum(v_lo * v_lo, v_hi * v_hi))
    sq_hi = np.maximum(v_lo * v_lo, v_hi * v_hi)
    k_lo, k_hi = lifted_k(sq_lo, a, b), lifted_k(sq_hi, a, b)
    pad = PAD * (1.0 + (abs((a - b) * (a + b)) + sq_hi) / (2.0 * a))
    return k_lo - pad, k_hi + pad


def arm_solution(rho: np.ndarray, delta: np.ndarray, k: np.ndarray, a: float, s: Any) -> tuple[np.ndarray, ...]:
    """Point-wise: (cos gamma, reach strictly, theta = delta - s gamma) of a leg whose platform point
    lies at distance rho and direction delta from the base in the arm's plane (k: lifted_k)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        c = k / rho + rho / (2.0 * a)
    reach = (rho > 0) & (np.abs(c) < 1)
    return c, reach, delta - np.asarray(s) * np.arccos(np.clip(c, -1.0, 1.0))


FoldEnclosure = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
MAX_HALVINGS = 12  # pieces of a fold segment down to 1/4096 of it


def prove_fold_segments(
    base: np.ndarray, a: float, b: float, s: int, limits: tuple[float, float], attach: np.ndarray,
    fold: np.ndarray, ends: np.ndarray, sign: int, enclosure: FoldEnclosure, scale: float,
) -> np.ndarray:
    """Straight pose segments from a folded pose `fold` (its leg's B = A, a = b) to ends[i] (the
    pose's other coordinates, an orientation, as the fold's), proven: every pose but the fold a
    regular configuration of the branch s with det A of `sign`. `attach`: B of each end (B moves
    as the pose's position does); `enclosure(lo, hi, psi_lo, psi_hi)` over pose boxes, the leg's
    distal direction known to lie in [psi_lo, psi_hi]: (every other condition proven, det A sign).

    Pieces of r are halved until each one's pose box is proven by `enclosure` and theta's
    interval lies in `limits`; the piece at r = 0 holds the fold itself, theta = delta - s pi / 2."""
    fold = np.asarray(fold, dtype=float)
    ends = np.asarray(ends, dtype=float).reshape(-1, len(fold))
    d = np.asarray(attach, dtype=float).reshape(-1, 2) - base
    r_end = np.hypot(d[:, 0], d[:, 1])
    delta = np.arctan2(d[:, 1], d[:, 0])
    ok = (ends[:, 2:] == fold[2:]).all(axis=1) & (r_end > 0) & (r_end < min(2 * a, 2 * b))
    seg = np.flatnonzero(ok)
    u0, u1 = np.zeros(len(seg)), np.ones(len(seg))
    for _ in range(MAX_HALVINGS + 1):
        if len(seg) == 0:
            break
        p0 = fold + u0[:, None] * (ends[seg] - fold)
        p1 = fold + u1[:, None] * (ends[seg] - fold)
        lo = np.minimum(p0, p1) - 1e-12 * scale
        hi = np.maximum(p0, p1) + 1e-12 * scale
        r0, r1 = u0 * r_end[seg], u1 * r_end[seg]
        g_far, g_near = np.arccos(np.clip(r1 / (2 * a), -1, 1)), np.arccos(np.clip(r0 / (2 * a), -1, 1))
        e_far, e_near = np.arccos(np.clip(r1 / (2 * b), -1, 1)), np.arccos(np.clip(r0 / (2 * b), -1, 1))
        pad = 1e-12 * (1.0 + np.abs(delta[seg]))
        t_lo = np.where(s > 0, delta[seg] - g_near, delta[seg] + g_far) - pad
        t_hi = np.where(s > 0, delta[seg] - g_far, delta[seg] + g_near) + pad
        psi_lo = np.where(s > 0, delta[seg] + e_far, delta[seg] - e_near) - pad
        psi_hi = np.where(s > 0, delta[seg] + e_near, delta[seg] - e_far) + pad
        strict, det = enclosure(lo, hi, psi_lo, psi_hi)
        within = interval_in_limits(t_lo, t_hi, *limits) == ALL
        done = strict & within & (det == sign)
        bad = det == -sign
        ok[seg[bad]] = False
        keep = ~done & ~bad & ok[seg]
        seg, u0, u1 = seg[keep], u0[keep], u1[keep]
        mid = 0.5 * (u0 + u1)
        seg, u0, u1 = np.concatenate([seg, seg]), np.concatenate([u0, mid]), np.concatenate([mid, u1])
    ok[seg] = False  # undecided at the smallest piece
    return ok
