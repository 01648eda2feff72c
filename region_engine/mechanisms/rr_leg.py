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

import numpy as np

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
