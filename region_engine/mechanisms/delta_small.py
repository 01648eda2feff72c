"""The Delta's inverse kinematics of every working mode for a few points, compiled.

A 10-point request spent ~1.3 ms of its ~1.4 ms in `Delta.all_modes`: some 150 numpy calls on
30-element arrays (24 of them `joint_in_limits`), each ~1 us of overhead. As for the five-bar
(five_bar_small.py), the arithmetic runs in three numba kernels and the transcendental
functions stay numpy's, each called once on an array of the shape `all_modes` gives it (its
SIMD loops may differ from libm's in the last bit), so every value is `all_modes`'s bit for bit:
the same operations in the same order (tests/test_delta_small.py). Imported on first use;
compiled once and cached on disk (`region_engine.compiled`).
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import kernel
from .small_limits import in_limits


@kernel
def _legs(points: np.ndarray, offset: np.ndarray, e: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, ...]:
    """(u, v, h, -h), each (k, legs): D = P + offset_i in leg i's frame (translational.leg_coords:
    numpy sums the three products in order)."""
    k, n = points.shape[0], offset.shape[0]
    u, v, h, nh = np.empty((k, n)), np.empty((k, n)), np.empty((k, n)), np.empty((k, n))
    for i in range(k):
        for j in range(n):
            d0, d1, d2 = points[i, 0] + offset[j, 0], points[i, 1] + offset[j, 1], points[i, 2] + offset[j, 2]
            u[i, j] = d0 * e[j, 0] + d1 * e[j, 1] + d2 * e[j, 2]
            v[i, j] = d0 * w[j, 0] + d1 * w[j, 1] + d2 * w[j, 2]
            h[i, j], nh[i, j] = d2, -d2
    return u, v, h, nh


@kernel
def _triangles(rho: np.ndarray, v: np.ndarray, a: float, b: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cos gamma clipped to [-1, 1], reach strictly, usable) per point and leg: rr_leg.lifted_k and
    arm_solution; usable: reached or on the serial singularity (|cos gamma| = 1)."""
    k, n = rho.shape
    clipped = np.empty((k, n))
    reach, usable = np.empty((k, n), dtype=np.bool_), np.empty((k, n), dtype=np.bool_)
    for i in range(k):
        for j in range(n):
            r = rho[i, j]
            if r > 0:
                c = ((a - b) * (a + b) + v[i, j] * v[i, j]) / (2.0 * a) / r + r / (2.0 * a)
            else:  # unreachable: joints NaN, no det A, whatever gamma is
                c = math.nan
            clipped[i, j] = -1.0 if c < -1.0 else 1.0 if c > 1.0 else c  # np.clip (NaN stays NaN)
            reach[i, j] = r > 0 and abs(c) < 1
            usable[i, j] = r > 0 and abs(c) <= 1
    return clipped, reach, usable


@kernel
def _modes(
    points: np.ndarray, offset: np.ndarray, e: np.ndarray, a: float, beta: np.ndarray, gamma: np.ndarray,
    trig: np.ndarray, reach: np.ndarray, usable: np.ndarray, limits: np.ndarray, full: np.ndarray, modes: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """(valid, joints, det A) per point and mode; `trig`: (4, k, legs) cos beta, sin beta, cos gamma,
    sin gamma. theta = beta - s gamma; det A's rows B_i - E_i = D_i - a cos theta e_i + a sin theta z."""
    k, n, m = beta.shape[0], beta.shape[1], modes.shape[0]
    valid, joints, det = np.empty((k, m), dtype=np.bool_), np.empty((k, m, n)), np.empty((k, m))
    rows = np.empty((3, n))
    for i in range(k):
        every = True
        for j in range(n):
            every = every and reach[i, j]
        for s in range(m):
            ok = every
            for j in range(n):
                sign = float(modes[s, j])
                theta, within = in_limits(beta[i, j] - sign * gamma[i, j], limits[j, 0], limits[j, 1], full[j])
                joints[i, s, j] = theta if usable[i, j] else math.nan
                ok = ok and usable[i, j] and within
                cb, sb, cg, sg = trig[0, i, j], trig[1, i, j], trig[2, i, j], trig[3, i, j]
                cos_t, sin_t = cb * cg + sign * sb * sg, sb * cg - sign * cb * sg
                rows[0, j] = (points[i, 0] + offset[j, 0]) - a * cos_t * e[j, 0]
                rows[1, j] = (points[i, 1] + offset[j, 1]) - a * cos_t * e[j, 1]
                rows[2, j] = (points[i, 2] + offset[j, 2]) + a * sin_t
            valid[i, s] = ok
            x, y, z = rows[0], rows[1], rows[2]
            det[i, s] = (
                x[0] * (y[1] * z[2] - z[1] * y[2]) - y[0] * (x[1] * z[2] - z[1] * x[2])
                + z[0] * (x[1] * y[2] - y[1] * x[2])
            ) if every else math.nan  # fmt: skip
    return valid, joints, det


def all_modes_small(
    points: np.ndarray, offset: np.ndarray, e: np.ndarray, w: np.ndarray, a: float, b: float, limits: np.ndarray,
    full: np.ndarray, modes: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """(valid (k, W), joints (k, W, 3), det A (k, W)) of `Delta.all_modes` for (k, 3) points;
    `offset`, `e`, `w`: the platform's (legs, 3) arrays; `full`: which joints turn fully; `modes`:
    (W, 3) branch signs."""
    p = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    u, v, h, nh = _legs(p, offset, e, w)
    rho, beta = np.hypot(u, h), np.arctan2(nh, u)
    clipped, reach, usable = _triangles(rho, v, a, b)
    gamma = np.arccos(clipped)
    trig = np.stack([np.cos(beta), np.sin(beta), np.cos(gamma), np.sin(gamma)])
    return _modes(p, offset, e, a, beta, gamma, trig, reach, usable, limits, full, modes)
