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
def _legs(points: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """(u, v, h, -h), each (k, legs): D = P + offset_i in leg i's frame (translational.leg_coords:
    numpy sums the three products in order); `frames`: (offset, e, w), each (legs, 3)."""
    k, n = points.shape[0], frames.shape[1]
    out = np.empty((4, k, n))
    for i in range(k):
        for j in range(n):
            d0, d1, d2 = (points[i, 0] + frames[0, j, 0], points[i, 1] + frames[0, j, 1],
                          points[i, 2] + frames[0, j, 2])  # fmt: skip
            out[0, i, j] = d0 * frames[1, j, 0] + d1 * frames[1, j, 1] + d2 * frames[1, j, 2]
            out[1, i, j] = d0 * frames[2, j, 0] + d1 * frames[2, j, 1] + d2 * frames[2, j, 2]
            out[2, i, j], out[3, i, j] = d2, -d2
    return out


@kernel
def _triangles(rho: np.ndarray, v: np.ndarray, a: float, b: float) -> np.ndarray:
    """(cos gamma clipped to [-1, 1], cos gamma) per point and leg: rr_leg.lifted_k and
    arm_solution (NaN where rho = 0: unreachable, joints NaN and no det A, whatever gamma is)."""
    k, n = rho.shape
    out = np.empty((2, k, n))
    for i in range(k):
        for j in range(n):
            r = rho[i, j]
            c = ((a - b) * (a + b) + v[i, j] * v[i, j]) / (2.0 * a) / r + r / (2.0 * a) if r > 0 else math.nan
            out[0, i, j] = -1.0 if c < -1.0 else 1.0 if c > 1.0 else c  # np.clip (NaN stays NaN)
            out[1, i, j] = c
    return out


@kernel
def _modes(
    points: np.ndarray, frames: np.ndarray, a: float, beta: np.ndarray, gamma: np.ndarray, cb: np.ndarray,
    sb: np.ndarray, cg: np.ndarray, sg: np.ndarray, c: np.ndarray, limits: np.ndarray, full: np.ndarray,
    modes: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """(valid, joints, det A) per point and mode (cb, sb, cg, sg: cos and sin of beta and gamma). A leg
    reaches where |cos gamma| < 1, is usable on its serial singularity too (|cos gamma| = 1);
    theta = beta - s gamma; det A's rows B_i - E_i = D_i - a cos theta e_i + a sin theta z."""
    k, n, m = beta.shape[0], beta.shape[1], modes.shape[0]
    valid, joints, det = np.empty((k, m), dtype=np.bool_), np.empty((k, m, n)), np.empty((k, m))
    theta, ok = np.empty((2, n)), np.empty((2, n), dtype=np.bool_)
    rows = np.empty((2, 3, n))  # per branch sign (+1, then -1): the rows B_i - E_i, columns x, y, z
    for i in range(k):
        every = True
        for j in range(n):
            every = every and abs(c[i, j]) < 1  # NaN (rho = 0) compares False
            usable = abs(c[i, j]) <= 1
            for b in range(2):  # each leg's two branches once, not once per mode
                sign = 1.0 - 2.0 * b
                t, within = in_limits(beta[i, j] - sign * gamma[i, j], limits[j, 0], limits[j, 1], full[j])
                theta[b, j], ok[b, j] = t if usable else math.nan, usable and within
                cos_t = cb[i, j] * cg[i, j] + sign * sb[i, j] * sg[i, j]
                sin_t = sb[i, j] * cg[i, j] - sign * cb[i, j] * sg[i, j]
                rows[b, 0, j] = (points[i, 0] + frames[0, j, 0]) - a * cos_t * frames[1, j, 0]
                rows[b, 1, j] = (points[i, 1] + frames[0, j, 1]) - a * cos_t * frames[1, j, 1]
                rows[b, 2, j] = (points[i, 2] + frames[0, j, 2]) + a * sin_t
        for s in range(m):
            b0, b1, b2 = (1 - modes[s, 0]) // 2, (1 - modes[s, 1]) // 2, (1 - modes[s, 2]) // 2
            valid[i, s] = every and ok[b0, 0] and ok[b1, 1] and ok[b2, 2]
            joints[i, s, 0], joints[i, s, 1], joints[i, s, 2] = theta[b0, 0], theta[b1, 1], theta[b2, 2]
            x0, y0, z0 = rows[b0, 0, 0], rows[b0, 1, 0], rows[b0, 2, 0]
            x1, y1, z1 = rows[b1, 0, 1], rows[b1, 1, 1], rows[b1, 2, 1]
            x2, y2, z2 = rows[b2, 0, 2], rows[b2, 1, 2], rows[b2, 2, 2]
            det[i, s] = (
                x0 * (y1 * z2 - z1 * y2) - y0 * (x1 * z2 - z1 * x2) + z0 * (x1 * y2 - y1 * x2)
            ) if every else math.nan  # fmt: skip
    return valid, joints, det


def all_modes_small(
    points: np.ndarray, frames: np.ndarray, a: float, b: float, limits: np.ndarray, full: np.ndarray,
    modes: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """(valid (k, W), joints (k, W, 3), det A (k, W)) of `Delta.all_modes` for (k, 3) points;
    `frames`: the platform's (offset, e, w), (3, legs, 3); `full`: which joints turn fully; `modes`:
    (W, 3) branch signs."""
    p = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    u, v, h, nh = _legs(p, frames)
    rho, beta = np.hypot(u, h), np.arctan2(nh, u)
    clipped, c = _triangles(rho, v, a, b)
    gamma = np.arccos(clipped)
    cb, sb, cg, sg = np.cos(beta), np.sin(beta), np.cos(gamma), np.sin(gamma)
    return _modes(p, frames, a, beta, gamma, cb, sb, cg, sg, c, limits, full, modes)
