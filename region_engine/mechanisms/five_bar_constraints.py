"""The five-bar's constraint enclosures over boxes of P, with their gradients: two revolute arms
with a rod (leg_constraints.revolute_columns) whose platform point is the pose itself, and det A =
4 b_1 b_2 sin(psi_2 - psi_1). What the connectedness proof (paving/retraction.py) reads through
`constraint_boxes`: the five-bar is one more instance of the generic proof.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .constraints import free_extra
from .leg_constraints import (
    add,
    mean_value,
    point_leg,
    revolute_legs,
    revolute_margins,
    rows_of,
    scale,
    triangle_eps,
    unique_boxes,
)
from .mechanism import ALL, PARTIAL
from .planar3 import cos_range, sin_range

FIVE_BAR_CLOSED = np.array([False, False, True, True] * 2 + [False])  # strict reach, closed limits, det A != 0


def five_bar_boxes(mech: Any, lo: np.ndarray, hi: np.ndarray, mode: Any, gradients: bool) -> tuple[np.ndarray, ...]:
    """(value (k, 9, 2), grad (k, 9, 2, 2) or None, extra): per leg r - |a - b|, a + b - r, theta -
    L, U - theta, then sin(psi_2 - psi_1) (det A / (4 b_1 b_2)), intersected with its mean-value
    form in P. extra: every leg's box away from its base, and, with free-configuration
    constraints, every configuration of the box free (`enclose`'s free status)."""
    k = len(lo)
    signs = np.broadcast_to(np.asarray(mode, dtype=float), (k, 2))
    first, inv = unique_boxes(lo, hi, signs)
    legs = [point_leg(lo[first], hi[first], mech.bases[j]) for j in range(2)]
    if inv is not None:
        legs = [rows_of(leg, inv) for leg in legs]
    value = np.empty((k, 9, 2))
    grad = np.zeros((k, 9, 2, 2)) if gradients else None
    psi, dpsi = revolute_legs(mech, legs, signs, value, grad)
    d_lo, d_hi = psi[1][0] - psi[0][1], psi[1][1] - psi[0][0]
    g = np.stack(sin_range(d_lo, d_hi), axis=1)
    if gradients:
        diff = add(dpsi[1], -dpsi[0][..., ::-1])
        grad[:, 8] = scale(diff, *cos_range(d_lo, d_hi))
        g = np.stack(mean_value(g[:, 0], g[:, 1], _centre(mech, lo, hi, signs), grad[:, 8], 0.5 * (hi - lo), 1.0), 1)
    value[:, 8] = g
    extra = np.where(legs[0].holds | legs[1].holds, PARTIAL, ALL).astype(np.int8)
    return value, grad, free_extra(mech, lo, hi, np.ascontiguousarray(signs, dtype=np.int64), extra)


def _centre(mech: Any, lo: np.ndarray, hi: np.ndarray, signs: np.ndarray) -> np.ndarray:
    """sin(psi_2 - psi_1) at the box centres (NaN where a leg does not reach strictly)."""
    c = 0.5 * (lo + hi)
    d = c[:, None, :] - mech.bases[None]
    r = np.hypot(d[..., 0], d[..., 1])
    psi = np.arctan2(d[..., 1], d[..., 0]) + triangle_eps(r, mech.proximal[None], mech.distal[None], signs)
    return np.sin(psi[:, 1] - psi[:, 0])


def five_bar_margins(mech: Any, points: np.ndarray, mode: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact margins of five_bar_boxes' columns (leg_constraints.revolute_margins per leg) and det
    A (NaN where a leg does not reach) valid beyond det_tolerance, invalid at or below 0."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    ik = mech.inverse_kinematics(p, mode)
    d = p[:, None, :] - mech.bases[None]
    r = np.hypot(d[..., 0], d[..., 1])
    legs, above, below = revolute_margins(r, ik.joints, mech.proximal, mech.distal, mech.joint_limits)
    det = np.where(ik.reach.all(axis=1), mech.det_a(p, np.nan_to_num(ik.joints)), np.nan)
    return (np.concatenate([legs, det[:, None]], axis=1), np.append(above, mech.det_tolerance),
            np.append(below, 0.0))  # fmt: skip
