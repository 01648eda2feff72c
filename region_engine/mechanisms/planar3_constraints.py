"""Constraint enclosures of planar 3-DOF parallel manipulators over pose boxes, with their
gradients: what the generic connectedness proof (paving/retraction.py) reads through
`constraint_boxes`.

Per leg the planar platform gives B_i over the box (planar3.Platform.attachment_boxes) and the
derivatives of r_i^2 = |B_i - A_i|^2 and of the direction delta_i of B_i - A_i in (x, y, phi)
(`leg_boxes`): dB/dx = (1, 0), dB/dy = (0, 1), dB/dphi = J R(phi) c_i. Each leg kind turns them
into its columns (leg_constraints.py for the revolute arm with a rod):

- prismatic (3-RPR): rho_i - lo_i >= 0, hi_i - rho_i >= 0; leg direction psi_i = delta_i;
- revolute arm with a rod (3-RRR): reach, the actuated angle within its limits, the distal
  direction psi_i = delta_i + s eps_i (leg_constraints.revolute_columns).

The last column is g (det A = l_1 l_2 l_3 g, l_i > 0), enclosed as `enclose` does (planar3's
centred form, in the leg directions), intersected with the mean-value form in the pose, with
dg = sum_i dg/dpsi_i dpsi_i + dg/dphi dphi.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .constraints import free_extra
from .intervals import LIMIT_TOL, sine_sign
from .leg_constraints import (
    UNBOUNDED,
    Interval,
    LegBox,
    add,
    mean_value,
    no_nan,
    revolute_legs,
    rows_of,
    scale,
    stack,
    triangle_eps,
    unique_boxes,
)
from .leg_constraints import revolute_margins as leg_margins
from .mechanism import ALL, NONE, PARTIAL
from .planar3 import det_rows, direction_range, distance_range, g_enclosure, imul

PRISMATIC_CLOSED = np.array([True] * 6 + [False])  # leg lengths within closed limits; det A != 0
REVOLUTE_CLOSED = np.array([False, False, True, True] * 3 + [False])  # strict reach, closed angle limits


def leg_boxes(plat: Any, lo: np.ndarray, hi: np.ndarray, signed_phi: bool = False) -> list[LegBox]:
    """Per leg, r, delta and their derivatives over the pose boxes. d r^2 / dphi = 2 (R c_i) x
    (O - A_i): its sign from the exact angle range (sine_sign); with `signed_phi` only that sign
    ([1, 1], [-1, -1], [-1, 1] unproven, [0, 0] for c_i = 0), else the interval product
    intersected with that sign (the revolute leg's chain rule needs the magnitude)."""
    out = []
    for i, (b_lo, b_hi, cos, sin) in enumerate(plat.attachment_ranges(lo, hi)):
        base = plat.bases[i]
        u_lo, u_hi = b_lo - base, b_hi - base
        a_lo, a_hi = lo[:, 2] + plat.c_angle[i], hi[:, 2] + plat.c_angle[i]
        n = plat.c_norm[i]
        rx = [n * v for v in cos]  # R(phi) c_i
        ry = [n * v for v in sin]
        t_lo, t_hi, o_holds = direction_range(lo[:, :2], hi[:, :2], base)
        s = sine_sign(t_lo - a_hi, t_hi - a_lo)  # sign of (R c_i) x (O - A_i)
        s[o_holds] = 0
        if signed_phi:
            phi = np.where(s[:, None] == 0, [-1.0, 1.0], s[:, None])
        else:
            w_lo, w_hi = lo[:, :2] - base, hi[:, :2] - base  # O - A_i
            p1, p2 = imul(*rx, w_lo[:, 1], w_hi[:, 1]), imul(*ry, w_lo[:, 0], w_hi[:, 0])
            phi = np.stack([2 * (p1[0] - p2[1]), 2 * (p1[1] - p2[0])], axis=1)
            phi[:, 0] = np.where(s > 0, np.maximum(phi[:, 0], 0.0), phi[:, 0])
            phi[:, 1] = np.where(s < 0, np.minimum(phi[:, 1], 0.0), phi[:, 1])
        phi = np.where(n == 0, 0.0, phi)  # c_i = 0: r_i does not depend on phi
        dr2 = np.stack([np.stack([2 * u_lo[:, 0], 2 * u_hi[:, 0]], 1), np.stack([2 * u_lo[:, 1], 2 * u_hi[:, 1]], 1),
                        phi], axis=1)  # fmt: skip
        r_lo, r_hi = distance_range(b_lo, b_hi, base)
        d_lo, d_hi, holds = direction_range(b_lo, b_hi, base)
        holds = holds | (r_lo <= 0)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            inv = (1.0 / r_hi**2, np.where(holds, np.inf, 1.0 / np.where(holds, 1.0, r_lo) ** 2))
            d1, d2 = imul(u_lo[:, 0], u_hi[:, 0], *rx), imul(u_lo[:, 1], u_hi[:, 1], *ry)
            ddelta = stack(imul(-u_hi[:, 1], -u_lo[:, 1], *inv), imul(u_lo[:, 0], u_hi[:, 0], *inv),
                            imul(d1[0] + d2[0], d1[1] + d2[1], *inv))  # fmt: skip
        ddelta[holds] = UNBOUNDED
        no_nan(ddelta)
        out.append(LegBox((r_lo, r_hi), (d_lo, d_hi), holds, dr2, ddelta))
    return out


def det_column(
    plat: Any, legs: list[LegBox], psi: list[Interval], dpsi: list[np.ndarray], lo: np.ndarray, hi: np.ndarray,
    gradients: bool, centre: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:  # fmt: skip
    """g over the boxes ((k, 2)) and its gradient in (x, y, phi) ((k, 3, 2)) from the leg
    directions psi_i and their gradients dpsi_i (k, 3, 2). g is `enclose`'s enclosure (centred in
    the leg directions), intersected, with gradients and g's exact value at the box centres
    (`centre`, NaN where unknown), with the mean-value form in the pose: g(c) + grad g . (X - c).
    The first ignores how psi_i and phi vary together over the box; the second follows them, so
    it is the tighter one over cells large against the legs (and wherever psi_i varies fast)."""
    if not gradients:
        return np.stack(g_enclosure(psi, lo[:, 2], hi[:, 2], plat), axis=1), None
    g, grads = g_enclosure(psi, lo[:, 2], hi[:, 2], plat, with_gradient=True)
    g = np.stack(g, axis=1)
    out = np.zeros((len(lo), 3, 2))
    out[:, 2] = np.stack(grads[3], axis=1)
    for i in range(3):
        out = add(out, scale(dpsi[i], *grads[i]))
    out = no_nan(out)
    if centre is not None:
        g = np.stack(mean_value(g[:, 0], g[:, 1], centre, out, 0.5 * (hi - lo), plat.c_norm.sum()), axis=1)
    return g, out


def centre_g(plat: Any, lo: np.ndarray, hi: np.ndarray, eps: Any = None) -> np.ndarray:
    """g at the box centres, exactly: det A with unit leg directions u_i = (cos psi_i, sin psi_i),
    psi_i = delta_i (+ s_i eps_i: `eps(r)` (k, 3) gives s_i eps_i from the distances r, NaN where a
    leg does not reach), delta_i the direction of B_i - A_i at the centre."""
    c = 0.5 * (lo + hi)
    b, r = plat.attachment(c)
    d = b - plat.bases[None]
    delta = np.arctan2(d[..., 1], d[..., 0])
    dist = np.hypot(d[..., 0], d[..., 1])
    psi = delta if eps is None else delta + eps(dist)
    u = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
    g = det_rows(u, r)
    return np.where(np.isfinite(g) & (dist > 0).all(axis=1), g, np.nan)


def orientation_extra(plat: Any, lo: np.ndarray, hi: np.ndarray, legs: list[LegBox]) -> np.ndarray:
    """ALL / PARTIAL / NONE of the conditions outside the columns: phi within the orientation
    limits, and every leg's B_i box away from A_i (its direction, and the columns' gradients,
    defined)."""
    o_all, o_none = plat.orientation_status(lo[:, 2], hi[:, 2])
    away = np.logical_and.reduce([~leg.holds for leg in legs])
    return np.where(o_none, NONE, np.where(o_all & away, ALL, PARTIAL)).astype(np.int8)


# ----------------------------------------------------------------------- prismatic legs (3-RPR)
def prismatic_boxes(mech: Any, lo: np.ndarray, hi: np.ndarray, gradients: bool) -> tuple[np.ndarray, ...]:
    """(value (k, 7, 2), grad (k, 7, 3, 2) or None, extra): rho_i - lo_i, hi_i - rho_i per leg,
    then g; the gradients of the rho columns are those of rho_i^2 (same sign) by their sign only
    in phi."""
    legs = leg_boxes(mech.plat, lo, hi, signed_phi=True)
    k = len(lo)
    value = np.empty((k, 7, 2))
    grad = np.empty((k, 7, 3, 2)) if gradients else None
    for i, leg in enumerate(legs):
        l_lo, l_hi = mech.joint_limits[i]
        r_lo, r_hi = leg.r
        value[:, 2 * i] = np.stack([r_lo - l_lo, r_hi - l_lo], axis=1)
        value[:, 2 * i + 1] = np.stack([l_hi - r_hi, l_hi - r_lo], axis=1)
        if gradients:
            grad[:, 2 * i] = leg.dr2
            grad[:, 2 * i + 1] = -leg.dr2[..., ::-1]
    centre = centre_g(mech.plat, lo, hi) if gradients else None
    g, dg = det_column(mech.plat, legs, [leg.delta for leg in legs], [leg.ddelta for leg in legs], lo, hi, gradients,
                       centre)  # fmt: skip
    value[:, 6] = g
    if gradients:
        grad[:, 6] = dg
    return value, grad, free_extra(mech, lo, hi, (), orientation_extra(mech.plat, lo, hi, legs))


def prismatic_margins(mech: Any, points: np.ndarray, mode: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact margins of prismatic_boxes' columns (leg lengths, then det A) and their tolerances:
    valid beyond LIMIT_TOL and det_tolerance, invalid beyond twice LIMIT_TOL (the IK rounds rho
    on its own) or at det A <= 0."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    ik = mech.inverse_kinematics(p, mode)
    rho = ik.joints
    lim = mech.joint_limits
    margin = np.empty((len(p), 7))
    margin[:, 0:6:2] = rho - lim[:, 0]
    margin[:, 1:6:2] = lim[:, 1] - rho
    margin[:, 6] = mech.det_a(p, np.nan_to_num(rho))
    above = np.array([LIMIT_TOL] * 6 + [mech.det_tolerance])
    below = np.array([-2 * LIMIT_TOL] * 6 + [0.0])
    return margin, above, below


# ----------------------------------------------------------------------- revolute arms with a rod (3-RRR)
def revolute_boxes(mech: Any, lo: np.ndarray, hi: np.ndarray, mode: Any, gradients: bool) -> tuple[np.ndarray, ...]:
    """(value (k, 13, 2), grad (k, 13, 3, 2) or None, extra) in working mode `mode` (one per call
    or (k, 3) per box): per leg r - |a - b|, a + b - r, theta - L, U - theta, then g. The angle's
    columns describe the reachable part of the box (as `enclose`'s limits do); their gradients,
    and g's, are unbounded where the triangle's height h may vanish."""
    k = len(lo)
    signs = np.broadcast_to(np.asarray(mode, dtype=float), (k, 3))
    first, inv = unique_boxes(lo, hi, signs)  # boxes asked in several modes: the legs once each
    legs = leg_boxes(mech.plat, lo[first], hi[first])
    if inv is not None:
        legs = [rows_of(leg, inv) for leg in legs]
    value = np.empty((k, 13, 2))
    grad = np.zeros((k, 13, 3, 2)) if gradients else None
    psi, dpsi = revolute_legs(mech, legs, signs, value, grad)
    centre = _revolute_centres(mech, lo, hi, signs) if gradients else None
    g, dg = det_column(mech.plat, legs, psi, dpsi, lo, hi, gradients, centre)
    value[:, 12] = g
    if gradients:
        grad[:, 12] = dg
    extra = orientation_extra(mech.plat, lo, hi, legs)
    return value, grad, free_extra(mech, lo, hi, np.asarray(signs, dtype=np.int64), extra)


def _revolute_centres(mech: Any, lo: np.ndarray, hi: np.ndarray, signs: np.ndarray) -> np.ndarray:
    """centre_g for boxes each in its own working mode (signs (k, 3)): s_i eps_i from the elbow
    triangle at the centre's distances (NaN where a leg does not reach strictly)."""
    return centre_g(mech.plat, lo, hi, lambda r: triangle_eps(r, mech.proximal[None], mech.distal[None], signs))


def revolute_margins(mech: Any, points: np.ndarray, mode: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact margins of revolute_boxes' columns: each leg's (leg_constraints.revolute_margins), and
    det A (NaN where a leg does not reach: neither valid nor invalid by it) valid beyond
    det_tolerance, invalid at or below 0."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    ik = mech.inverse_kinematics(p, mode)
    b_pts, _ = mech.plat.attachment(p)
    d = b_pts - mech.bases[None]
    r = np.hypot(d[..., 0], d[..., 1])
    legs, above, below = leg_margins(r, ik.joints, mech.proximal, mech.distal, mech.joint_limits)
    det = np.where(ik.reach.all(axis=1), mech.det_a(p, np.nan_to_num(ik.joints)), np.nan)
    return (np.concatenate([legs, det[:, None]], axis=1), np.append(above, mech.det_tolerance),
            np.append(below, 0.0))  # fmt: skip
