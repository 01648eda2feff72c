"""The revolute arm with a rod (the five-bar's and the 3-RRR's leg): where it reaches along a
straight path of its platform point.

The leg (base A, proximal a, distal b) reaches its platform point B exactly when
|a - b| <= |B - A| <= a + b. Along a straight path B(t) = B0 + t (B1 - B0), |B(t) - A|^2 is a convex
quadratic in t: its maximum is at an end, its minimum at an end or at the foot of the
perpendicular from A. So "the leg reaches every point of the path" is decided by the two ends
and that one interior point, with no sampling: what lets a plan end a segment exactly on the
leg's serial singularity (a transition configuration), where no cell enclosure can decide.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .intervals import interval_in_limits
from .mechanism import ALL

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
