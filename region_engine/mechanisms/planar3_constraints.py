"""Constraint enclosures of planar 3-DOF legs over pose boxes, with their gradients: what the
generic connectedness proof (paving/retraction.py) reads through `constraint_boxes`.

Per leg the platform gives B_i over the box (planar3.Platform.attachment_boxes) and the
derivatives of r_i^2 = |B_i - A_i|^2 and of the direction delta_i of B_i - A_i in (x, y, phi)
(`leg_boxes`): d r^2 = 2 u . dB, d delta = (u x dB) / r^2, dB/dx = (1, 0), dB/dy = (0, 1),
dB/dphi = J R(phi) c_i. Each leg kind turns them into its columns:

- prismatic (3-RPR): rho_i - lo_i >= 0, hi_i - rho_i >= 0; leg direction psi_i = delta_i;
- revolute arm with a rod (3-RRR): reach r_i - |a_i - b_i| > 0, a_i + b_i - r_i > 0; the actuated
  angle theta_i = delta_i - s gamma_i within its limits (two columns, on one lifting of the
  angle over the box: `angle_columns`); distal direction psi_i = delta_i + s eps_i. In the
  elbow triangle gamma'(r) = -b cos(eps) / (r h) and eps'(r) = -a cos(gamma) / (r h), h = a sin
  gamma = b sin eps the elbow's height over A_i B_i: unbounded on the serial singularities
  (h = 0). There a derivative interval is infinite at one end; it proves monotonicity still when
  it keeps one sign (the singular term dominating), else the retraction fails and the cell splits.

The last column is g (det A = l_1 l_2 l_3 g, l_i > 0), enclosed as `enclose` does (planar3's
centred form), with dg = sum_i dg/dpsi_i dpsi_i + dg/dphi dphi.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .intervals import LIMIT_TOL, REL_PAD, TWO_PI, is_full_turn, sine_sign
from .mechanism import ALL, NONE, PARTIAL
from .planar3 import PAD, cos_range, det_rows, direction_range, distance_range, g_enclosure, imul, sin_range

Interval = tuple[np.ndarray, np.ndarray]
UNBOUNDED = (-np.inf, np.inf)
PRISMATIC_CLOSED = np.array([True] * 6 + [False])  # leg lengths within closed limits; det A != 0
REVOLUTE_CLOSED = np.array([False, False, True, True] * 3 + [False])  # strict reach, closed angle limits


@dataclass(frozen=True)
class LegBox:
    """One leg over k pose boxes: distance r and direction delta of B_i - A_i (with `holds`: the
    box of B_i holds A_i, delta spans a turn), and intervals (k, 3, 2) of d r^2 / dX and
    d delta / dX (NaN-free; unbounded where B_i may reach A_i)."""

    r: Interval
    delta: Interval
    holds: np.ndarray
    dr2: np.ndarray
    ddelta: np.ndarray


def unique_boxes(lo: np.ndarray, hi: np.ndarray, signs: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """(first, inverse): where boxes come with a working mode each (`signs` (k, legs)) and some box
    repeats (one box asked in several modes), the rows of the distinct boxes and, per box, its
    distinct box; else (all rows, None). What depends on the box alone is worked out once."""
    if len(lo) < 2 or not (signs != signs[:1]).any():
        return np.arange(len(lo)), None
    _, first, inv = np.unique(np.concatenate([lo, hi], axis=1), axis=0, return_index=True, return_inverse=True)
    if len(first) == len(lo):
        return np.arange(len(lo)), None
    return first, inv.ravel()


def _stack(*parts: Interval) -> np.ndarray:
    """(k, len(parts), 2) from intervals."""
    return np.stack([np.stack(np.broadcast_arrays(*p), axis=-1) for p in parts], axis=1)


def xmul(a_lo: Any, a_hi: Any, b_lo: Any, b_hi: Any) -> Interval:
    """Interval product where an end may be infinite (a derivative unbounded next to a serial
    singularity, of one sign): 0 times an infinite end is 0 (the values are finite: the product
    set of [0, 1] and [1, inf) is [0, inf))."""
    with np.errstate(invalid="ignore"):
        p = np.stack(np.broadcast_arrays(a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi))
    p = np.where(np.isnan(p), 0.0, p)
    return p.min(axis=0), p.max(axis=0)


def _scale(iv: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Intervals iv (k, j, 2) times [lo, hi] (k,) per box (ends may be infinite: xmul)."""
    a, b = xmul(iv[..., 0], iv[..., 1], lo[:, None], hi[:, None])
    return np.stack([a, b], axis=-1)


def _add(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.stack([a[..., 0] + b[..., 0], a[..., 1] + b[..., 1]], axis=-1)


def _no_nan(iv: np.ndarray) -> np.ndarray:
    """Intervals (..., 2) with an end NaN (inf times 0) made unbounded, in place."""
    iv[np.isnan(iv).any(axis=-1)] = UNBOUNDED
    return iv


def triangle_cos_range(r_lo: np.ndarray, r_hi: np.ndarray, a: float, b: float) -> Interval:
    """Exact range of (a^2 + r^2 - b^2) / (2 a r) over r in [r_lo, r_hi] (r_lo may be 0): the
    cosine of the angle at A of a triangle with sides a (at A), b (opposite) and r, padded."""
    k = (a * a - b * b) / (2.0 * a)

    def f(r: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            head = np.where(r > 0, k / np.where(r > 0, r, 1.0), np.copysign(np.inf, k) if k else 0.0)
        return head + r / (2.0 * a)

    r_lo = np.maximum(r_lo, 0.0)
    f_lo, f_hi = f(r_lo), f(r_hi)
    lo, hi = np.minimum(f_lo, f_hi), np.maximum(f_lo, f_hi)
    if k > 0:  # one interior minimum at r* = sqrt(a^2 - b^2), value r*/a
        r_star = np.sqrt(a * a - b * b)
        lo = np.where((r_lo < r_star) & (r_star < r_hi), r_star / a, lo)
    return lo - PAD, hi + PAD


def leg_boxes(plat: Any, lo: np.ndarray, hi: np.ndarray, signed_phi: bool = False) -> list[LegBox]:
    """Per leg, r, delta and their derivatives over the pose boxes. d r^2 / dphi = 2 (R c_i) x
    (O - A_i): its sign from the exact angle range (sine_sign); with `signed_phi` only that sign
    ([1, 1], [-1, -1], [-1, 1] unproven, [0, 0] for c_i = 0), else the interval product
    intersected with that sign (the revolute leg's chain rule needs the magnitude)."""
    out = []
    for i, (b_lo, b_hi) in enumerate(plat.attachment_boxes(lo, hi)):
        base = plat.bases[i]
        u_lo, u_hi = b_lo - base, b_hi - base
        a_lo, a_hi = lo[:, 2] + plat.c_angle[i], hi[:, 2] + plat.c_angle[i]
        n = plat.c_norm[i]
        rx = [n * v for v in cos_range(a_lo, a_hi)]  # R(phi) c_i
        ry = [n * v for v in sin_range(a_lo, a_hi)]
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
            ddelta = _stack(imul(-u_hi[:, 1], -u_lo[:, 1], *inv), imul(u_lo[:, 0], u_hi[:, 0], *inv),
                            imul(d1[0] + d2[0], d1[1] + d2[1], *inv))  # fmt: skip
        ddelta[holds] = UNBOUNDED
        _no_nan(ddelta)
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
        out = _add(out, _scale(dpsi[i], *grads[i]))
    out = _no_nan(out)
    if centre is not None:
        g = np.stack(mean_value(g[:, 0], g[:, 1], centre, out, 0.5 * (hi - lo), plat.c_norm.sum()), axis=1)
    return g, out


def mean_value(
    lo: np.ndarray, hi: np.ndarray, centre: np.ndarray, grad: np.ndarray, half: np.ndarray, scale: float
) -> Interval:
    """[lo, hi] intersected with centre +- sum_d max|grad_d| half_d (the mean-value theorem over
    a box whose centre value is `centre`: NaN, or an unbounded gradient, leaves [lo, hi]), padded
    for the rounding of the centre's value (1e-10 of `scale`, the function's size)."""
    with np.errstate(invalid="ignore"):
        spread = (np.maximum(np.abs(grad[..., 0]), np.abs(grad[..., 1])) * half).sum(axis=1) + 1e-10 * scale
        spread = np.where(half.max(axis=1) > 0, spread, 1e-10 * scale)
        ok = np.isfinite(centre) & np.isfinite(spread)
    m_lo = np.where(ok, centre - spread, -np.inf)
    m_hi = np.where(ok, centre + spread, np.inf)
    return np.maximum(lo, m_lo), np.minimum(hi, m_hi)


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


def angle_columns(t_lo: np.ndarray, t_hi: np.ndarray, lim_lo: float, lim_hi: float) -> tuple[np.ndarray, np.ndarray]:
    """Columns theta - L >= 0 and U - theta >= 0 of an angle over boxes, [t_lo, t_hi] (k,), on
    the one lifting of the limits [L, U] (mod 2 pi) that holds every valid angle of the range;
    (value (k, 2, 2), ok (k,)): ok False where the range meets two copies of the limits (the
    valid set is then a union, not one arc: no column describes it), values there [-1, 1]. A
    full turn is no limit: both columns [1, 1]."""
    k = len(t_lo)
    if is_full_turn(lim_lo, lim_hi):
        return np.ones((k, 2, 2)), np.ones(k, dtype=bool)
    span = lim_hi - lim_lo
    pad = REL_PAD * (1.0 + max(abs(lim_lo), abs(lim_hi)) + np.maximum(np.abs(t_lo), np.abs(t_hi)))
    with np.errstate(invalid="ignore"):
        off = np.mod(t_lo - lim_lo, TWO_PI)
        w = t_hi - t_lo
        off = np.where(off > span, off - TWO_PI, off)  # the range starts in the gap: the next copy
        ok = np.isfinite(t_lo) & np.isfinite(t_hi) & (w >= 0) & (off + w < TWO_PI - 2 * pad)
    low = np.stack([off - pad, off + w + pad], axis=1)
    high = np.stack([span - off - w - pad, span - off + pad], axis=1)
    val = np.stack([low, high], axis=1)
    val[~ok] = [-1.0, 1.0]
    return val, ok


def angle_margins(theta: np.ndarray, lim_lo: float, lim_hi: float) -> np.ndarray:
    """(k, 2): theta - L and U - theta at exact angles, theta lifted to the copy nearest the
    limits' middle (so at most one is negative, by how far theta lies outside); +inf without limits."""
    if is_full_turn(lim_lo, lim_hi):
        return np.full((len(theta), 2), np.inf)
    mid = 0.5 * (lim_lo + lim_hi)
    t = mid + (np.mod(theta - mid + np.pi, TWO_PI) - np.pi)
    return np.stack([t - lim_lo, lim_hi - t], axis=1)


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
    return value, grad, orientation_extra(mech.plat, lo, hi, legs)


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
def _height(cg: Interval, ce: Interval, a: float, b: float) -> Interval:
    """Range of the elbow's height h = a sin gamma = b sin eps over the cosine ranges (lower
    bound 0 where none is proven): sin = sqrt(1 - cos^2), smallest at the largest |cos|."""

    def abs_range(c: Interval) -> Interval:
        c_lo, c_hi = np.clip(c[0], -1, 1), np.clip(c[1], -1, 1)
        big = np.maximum(np.abs(c_lo), np.abs(c_hi))
        small = np.where((c_lo <= 0) & (c_hi >= 0), 0.0, np.minimum(np.abs(c_lo), np.abs(c_hi)))
        return small, big

    (sg, bg), (se, be) = abs_range(cg), abs_range(ce)
    h_lo = np.maximum(a * np.sqrt(1.0 - bg**2), b * np.sqrt(1.0 - be**2)) * (1 - 1e-12) - PAD
    h_hi = np.minimum(a * np.sqrt(1.0 - sg**2), b * np.sqrt(1.0 - se**2)) * (1 + 1e-12) + PAD
    return np.maximum(h_lo, 0.0), h_hi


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
        legs = [LegBox((leg.r[0][inv], leg.r[1][inv]), (leg.delta[0][inv], leg.delta[1][inv]), leg.holds[inv],
                       leg.dr2[inv], leg.ddelta[inv]) for leg in legs]  # fmt: skip
    value = np.empty((k, 13, 2))
    grad = np.zeros((k, 13, 3, 2)) if gradients else None
    psi, dpsi = [], []
    for i, leg in enumerate(legs):
        a, b, s = mech.proximal[i], mech.distal[i], signs[:, i]
        r_lo, r_hi = leg.r
        value[:, 4 * i] = np.stack([r_lo - abs(a - b), r_hi - abs(a - b)], axis=1)
        value[:, 4 * i + 1] = np.stack([a + b - r_hi, a + b - r_lo], axis=1)
        cg, ce = triangle_cos_range(*leg.r, a, b), triangle_cos_range(*leg.r, b, a)
        h_lo, h_hi = _height(cg, ce, a, b)
        g_lo, g_hi = np.arccos(np.clip(cg[1], -1, 1)) - PAD, np.arccos(np.clip(cg[0], -1, 1)) + PAD
        e_lo, e_hi = np.arccos(np.clip(ce[1], -1, 1)) - PAD, np.arccos(np.clip(ce[0], -1, 1)) + PAD
        d_lo, d_hi = leg.delta
        up = s > 0
        t_lo, t_hi = np.where(up, d_lo - g_hi, d_lo + g_lo), np.where(up, d_hi - g_lo, d_hi + g_hi)
        value[:, 4 * i + 2 : 4 * i + 4], ok = angle_columns(t_lo, t_hi, *mech.joint_limits[i])
        psi.append((np.where(up, d_lo + e_lo, d_lo - e_hi), np.where(up, d_hi + e_hi, d_hi - e_lo)))
        if not gradients:
            continue
        grad[:, 4 * i] = leg.dr2
        grad[:, 4 * i + 1] = -leg.dr2[..., ::-1]
        # 1 / (2 r^2 h) is unbounded where h may vanish (a serial singularity in the box): the
        # derivatives are then infinite at one end, yet may keep one sign (the singular term
        # dominates there), which is all the retraction reads
        bounded = (h_lo > 0) & (r_lo > 0)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            inv = (1.0 / (2.0 * r_hi**2 * h_hi), np.where(bounded, 1.0 / (2.0 * r_lo**2 * h_lo), np.inf))
            kt = xmul(b * np.clip(ce[0], -1, 1), b * np.clip(ce[1], -1, 1), *inv)  # b cos(eps) / (2 r^2 h)
            ke = xmul(a * np.clip(cg[0], -1, 1), a * np.clip(cg[1], -1, 1), *inv)  # a cos(gamma) / (2 r^2 h)
            dtheta = _add(leg.ddelta, _scale(leg.dr2, *xmul(s, s, *kt)))
            dpsi_i = _add(leg.ddelta, _scale(leg.dr2, *xmul(-s, -s, *ke)))
        for d in (dtheta, dpsi_i):
            d[leg.holds | (r_lo <= 0)] = UNBOUNDED
            _no_nan(d)
        grad[:, 4 * i + 2] = dtheta
        grad[:, 4 * i + 3] = -dtheta[..., ::-1]
        grad[~ok, 4 * i + 2 : 4 * i + 4] = UNBOUNDED
        if is_full_turn(*mech.joint_limits[i]):
            grad[:, 4 * i + 2 : 4 * i + 4] = 0.0
        dpsi.append(dpsi_i)
    centre = _revolute_centres(mech, lo, hi, signs) if gradients else None
    g, dg = det_column(mech.plat, legs, psi, dpsi, lo, hi, gradients, centre)
    value[:, 12] = g
    if gradients:
        grad[:, 12] = dg
    return value, grad, orientation_extra(mech.plat, lo, hi, legs)


def _revolute_centres(mech: Any, lo: np.ndarray, hi: np.ndarray, signs: np.ndarray) -> np.ndarray:
    """centre_g for boxes each in its own working mode (signs (k, 3)): s_i eps_i from the elbow
    triangle at the centre's distances (NaN where a leg does not reach strictly)."""
    a, b = mech.proximal[None], mech.distal[None]

    def eps(r: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            ce = (b * b + r * r - a * a) / (2 * b * r)
        return np.where((r > np.abs(a - b)) & (r < a + b), signs * np.arccos(np.clip(ce, -1, 1)), np.nan)

    return centre_g(mech.plat, lo, hi, eps)


def revolute_margins(mech: Any, points: np.ndarray, mode: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact margins of revolute_boxes' columns: reach (a + b - r, r - |a - b|), the actuated
    angles against their limits, det A (NaN where a leg does not reach: neither valid nor
    invalid by it); valid beyond 1e-12 of the leg's size and LIMIT_TOL, invalid beyond twice."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    ik = mech.inverse_kinematics(p, mode)
    b_pts, _ = mech.plat.attachment(p)
    d = b_pts - mech.bases[None]
    r = np.hypot(d[..., 0], d[..., 1])
    a, b = mech.proximal, mech.distal
    margin = np.empty((len(p), 13))
    scale = 1e-12 * (a + b)
    above, below = np.empty(13), np.empty(13)
    for i in range(3):
        margin[:, 4 * i] = r[:, i] - abs(a[i] - b[i])
        margin[:, 4 * i + 1] = a[i] + b[i] - r[:, i]
        margin[:, 4 * i + 2 : 4 * i + 4] = angle_margins(ik.joints[:, i], *mech.joint_limits[i])
        above[4 * i : 4 * i + 2], below[4 * i : 4 * i + 2] = scale[i], -2 * scale[i]
        above[4 * i + 2 : 4 * i + 4], below[4 * i + 2 : 4 * i + 4] = LIMIT_TOL, -2 * LIMIT_TOL
    reach = ik.reach.all(axis=1)
    margin[:, 12] = np.where(reach, mech.det_a(p, np.nan_to_num(ik.joints)), np.nan)
    above[12], below[12] = mech.det_tolerance, 0.0
    return margin, above, below
