"""The 3-RPR's inverse kinematics (its one working mode) for many points, compiled.

A plan densifies a 3-RPR path through ~20,000 poses in a few rounds; numpy's `inverse_kinematics`
and `det_a` work the platform points out twice and spend ~15 ms a plan in some 60 array passes.
Here the arithmetic runs in two numba kernels and the transcendental functions (cos, sin, hypot)
stay numpy's, each called on an array of the shape `ThreeRPR.all_modes` gives it (its SIMD loops
may differ from libm's in the last bit), so every value is `all_modes`'s bit for bit: the same
operations in the same order (tests/test_three_rpr_small.py). Imported on first use; compiled
once and cached on disk (`region_engine.compiled`).
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import kernel


@kernel
def _legs(points: np.ndarray, c: np.ndarray, s: np.ndarray, platform: np.ndarray, bases: np.ndarray) -> np.ndarray:
    """(u_x, u_y, r_x, r_y), each (k, 3): r_i = R(phi) c_i (planar3.Platform.attachment), u_i =
    B_i - A_i with B_i = P + r_i."""
    k = points.shape[0]
    out = np.empty((4, k, 3))
    for i in range(k):
        for j in range(3):
            rx = c[i, 0] * platform[j, 0] - s[i, 0] * platform[j, 1]
            ry = s[i, 0] * platform[j, 0] + c[i, 0] * platform[j, 1]
            out[0, i, j] = (points[i, 0] + rx) - bases[j, 0]
            out[1, i, j] = (points[i, 1] + ry) - bases[j, 1]
            out[2, i, j], out[3, i, j] = rx, ry
    return out


@kernel
def _modes(
    points: np.ndarray, legs: np.ndarray, rho: np.ndarray, limits: np.ndarray, tol: float, periodic: bool,
    orientation: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """(valid, joints, det A), each [point, mode] (one mode): `inverse_kinematics` (rho within the
    limits padded by tol, the orientation within its limits) and `det_a` (planar3.det_rows: the
    sum of m_i (u_j x u_k) over the cyclic (i, j, k), from 0), NaN where a leg has rho = 0."""
    k = points.shape[0]
    valid, joints, det = np.empty((k, 1), dtype=np.bool_), np.empty((k, 1, 3)), np.empty((k, 1))
    for i in range(k):
        phi = points[i, 2]
        o_ok = periodic or ((phi >= orientation[0] - 1e-12) and (phi <= orientation[1] + 1e-12))
        every, ok = True, True
        for j in range(3):
            r = rho[i, j]
            reach = r > 0
            every = every and reach
            ok = ok and reach and (r >= limits[j, 0] - tol) and (r <= limits[j, 1] + tol) and o_ok
            joints[i, 0, j] = r if reach else math.nan
        valid[i, 0] = ok
        total = 0.0
        for a, b, d in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
            m = legs[2, i, a] * legs[1, i, a] - legs[3, i, a] * legs[0, i, a]  # r_a x u_a
            x = legs[0, i, b] * legs[1, i, d] - legs[1, i, b] * legs[0, i, d]  # u_b x u_d
            total = total + m * x
        det[i, 0] = total if every else math.nan
    return valid, joints, det


def all_modes_small(
    points: np.ndarray, platform: np.ndarray, bases: np.ndarray, limits: np.ndarray, tol: float, periodic: bool,
    orientation: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """(valid (k, 1), joints (k, 1, 3), det A (k, 1)) of `ThreeRPR.all_modes` for (k, 3) poses."""
    p = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    c, s = np.cos(p[:, 2:3]), np.sin(p[:, 2:3])
    legs = _legs(p, c, s, platform, bases)
    rho = np.hypot(legs[0], legs[1])
    return _modes(p, legs, rho, limits, tol, periodic, orientation)
