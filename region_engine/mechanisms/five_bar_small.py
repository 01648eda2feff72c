"""The five-bar's inverse kinematics of every working mode for a few points, compiled.

A point-to-point request of ten points is bound by per-call costs: numpy's (~1 us per
operation on a 20-element array, some 40 operations in `FiveBar.all_modes`) or the
interpreter's (a plain-Python loop is no faster). Here the arithmetic runs in four numba
kernels and the four transcendental functions stay numpy's (its SIMD arctan2, arccos and
sin may differ from libm's in the last bit), each called once on the whole batch, so every
value is `all_modes`'s bit for bit (tests/test_fast_paths.py). Imported on first use;
compiled once and cached on disk (`region_engine.compiled`).
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import kernel
from .small_limits import in_limits


@kernel
def _offsets(points: np.ndarray, bases: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(dx, dy) of every point from each base: leg 1's points, then leg 2's (contiguous)."""
    k = points.shape[0]
    dx, dy = np.empty(2 * k), np.empty(2 * k)
    for j in range(2):
        for i in range(k):
            dx[j * k + i] = points[i, 0] - bases[j, 0]
            dy[j * k + i] = points[i, 1] - bases[j, 1]
    return dx, dy


@kernel
def _triangles(r: np.ndarray, proximal: np.ndarray, distal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(clipped cosines: the proximal angles' then the distal angles', reach) per leg and point."""
    n = r.shape[0]
    k = n // 2
    clipped, reach = np.empty(2 * n), np.empty(n, dtype=np.bool_)
    for m in range(n):
        a, b, ri = proximal[m // k], distal[m // k], r[m]
        den_g, den_e = 2 * a * ri, 2 * b * ri
        cg = (a * a + ri * ri - b * b) / den_g if den_g != 0.0 else math.nan  # r = 0: unreachable
        ce = (b * b + ri * ri - a * a) / den_e if den_e != 0.0 else math.nan
        clipped[m] = -1.0 if cg < -1.0 else 1.0 if cg > 1.0 else cg  # np.clip (NaN stays NaN)
        clipped[n + m] = -1.0 if ce < -1.0 else 1.0 if ce > 1.0 else ce
        reach[m] = ri > 0 and abs(cg) < 1
    return clipped, reach


@kernel
def _branches(
    phi: np.ndarray, ang: np.ndarray, reach: np.ndarray, limits: np.ndarray, full: np.ndarray, modes: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(valid, joints, psi2 - psi1) per point and mode: the limit logic of `joint_in_limits` (small_limits.py)."""
    n = phi.shape[0]
    k, w = n // 2, modes.shape[0]
    theta, within, psi = np.empty((2, n)), np.empty((2, n), dtype=np.bool_), np.empty((2, n))
    for c in range(2):  # branch sign +1, then -1
        sign = 1.0 - 2.0 * c
        for m in range(n):
            theta[c, m], within[c, m] = in_limits(phi[m] - sign * ang[m], limits[m // k, 0], limits[m // k, 1],
                                                  full[m // k])  # fmt: skip
            if not reach[m]:
                theta[c, m] = math.nan
            within[c, m] = reach[m] and within[c, m]
            psi[c, m] = phi[m] + sign * ang[n + m]
    valid, joints, psi_d = np.empty((k, w), dtype=np.bool_), np.empty((k, w, 2)), np.empty((k, w))
    for i in range(k):
        both = reach[i] and reach[k + i]
        for s in range(w):
            c0, c1 = (1 - modes[s, 0]) // 2, (1 - modes[s, 1]) // 2
            valid[i, s] = both and within[c0, i] and within[c1, k + i]
            joints[i, s, 0], joints[i, s, 1] = theta[c0, i], theta[c1, k + i]
            psi_d[i, s] = psi[c1, k + i] - psi[c0, i]
    return valid, joints, psi_d


@kernel
def _det(sines: np.ndarray, reach: np.ndarray, scale: float) -> np.ndarray:
    k, w = sines.shape
    det = np.empty((k, w))
    for i in range(k):
        both = reach[i] and reach[k + i]
        for s in range(w):
            det[i, s] = scale * sines[i, s] if both else math.nan
    return det


def all_modes_small(
    points: np.ndarray,
    bases: np.ndarray,
    proximal: np.ndarray,
    distal: np.ndarray,
    limits: np.ndarray,
    full: np.ndarray,
    modes: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(valid (k, W), joints (k, W, 2), det A (k, W)) of `FiveBar.all_modes` for (k, 2) points; `full`: which
    joints turn fully, `modes`: (W, 2) branch signs."""
    dx, dy = _offsets(points, bases)
    r, phi = np.hypot(dx, dy), np.arctan2(dy, dx)
    clipped, reach = _triangles(r, proximal, distal)
    valid, joints, psi_d = _branches(phi, np.arccos(clipped), reach, limits, full, modes)
    return valid, joints, _det(np.sin(psi_d), reach, 4.0 * distal[0] * distal[1])
