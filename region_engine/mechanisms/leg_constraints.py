"""Constraint enclosures of one leg over boxes of its platform point, with their derivatives in the
pose, whatever the platform: what the connectedness proof (paving/retraction.py) reads, through a
mechanism's `constraint_boxes`, for every mechanism built of such legs.

A leg's platform point B (the five-bar's P; a planar platform's B_i = O + R(phi) c_i) gives r =
|B - A| and the direction delta of B - A with their derivatives in the pose (`LegBox`: d r^2 =
2 u . dB, d delta = (u x dB) / r^2; the platform supplies dB). A revolute arm with a rod
(`revolute_columns`: the five-bar's legs, the 3-RRR's) turns them into its columns: reach
r - |a - b| > 0, a + b - r > 0; the actuated angle theta = delta - s gamma within its limits, two
columns on the one lifting of [L, U] (mod 2 pi) that holds every valid angle of the box's range
(`angle_columns`); and the distal direction psi = delta + s eps, which det A reads. In the elbow
triangle gamma'(r) = -b cos(eps) / (r h) and eps'(r) = -a cos(gamma) / (r h), h = a sin gamma =
b sin eps the elbow's height over A B: unbounded on the serial singularities (h = 0), where a
derivative interval is infinite at one end; it proves monotonicity still when it keeps one sign
(the singular term dominating), else the retraction fails and the cell splits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .intervals import LIMIT_TOL, REL_PAD, TWO_PI, is_full_turn
from .planar3 import PAD, direction_range, distance_range, imul
from .rr_leg import angle_range, arm_angle_range, triangle_cos_range

Interval = tuple[np.ndarray, np.ndarray]
UNBOUNDED = (-np.inf, np.inf)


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


def stack(*parts: Interval) -> np.ndarray:
    """(k, len(parts), 2) from intervals."""
    return np.stack([np.stack(np.broadcast_arrays(*p), axis=-1) for p in parts], axis=1)


def xmul(a_lo: Any, a_hi: Any, b_lo: Any, b_hi: Any) -> Interval:
    """Interval product where an end may be infinite (a derivative unbounded next to a serial
    singularity, of one sign): 0 times an infinite end is 0 (the values are finite: the product
    set of [0, 1] and [1, inf) is [0, inf))."""
    with np.errstate(invalid="ignore"):
        p = [a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi]
    p = [np.where(np.isnan(q), 0.0, q) for q in p]
    return np.minimum(np.minimum(p[0], p[1]), np.minimum(p[2], p[3])), np.maximum(np.maximum(p[0], p[1]),
                                                                                  np.maximum(p[2], p[3]))


def scale(iv: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Intervals iv (k, j, 2) times [lo, hi] (k,) per box (ends may be infinite: xmul)."""
    a, b = xmul(iv[..., 0], iv[..., 1], lo[:, None], hi[:, None])
    return np.stack([a, b], axis=-1)


def add(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.stack([a[..., 0] + b[..., 0], a[..., 1] + b[..., 1]], axis=-1)


def no_nan(iv: np.ndarray) -> np.ndarray:
    """Intervals (..., 2) with an end NaN (inf times 0) made unbounded, in place."""
    iv[np.isnan(iv).any(axis=-1)] = UNBOUNDED
    return iv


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


def revolute_columns(
    leg: LegBox, a: float, b: float, s: np.ndarray, limits: np.ndarray, gradients: bool
) -> tuple[np.ndarray, np.ndarray | None, Interval, np.ndarray | None]:
    """A revolute arm with a rod (proximal a, distal b, branch signs s (k,)) over k boxes of its
    platform point: (columns (k, 4, 2): r - |a - b|, a + b - r, theta - L, U - theta; their
    gradients (k, 4, dim, 2) or None; the distal direction psi's interval; psi's gradient). The
    angle's columns describe the reachable part of the box (as `enclose`'s limits do); the
    derivatives through the triangle are infinite at one end where its height h may vanish."""
    k = len(s)
    value = np.empty((k, 4, 2))
    r_lo, r_hi = leg.r
    value[:, 0] = np.stack([r_lo - abs(a - b), r_hi - abs(a - b)], axis=1)
    value[:, 1] = np.stack([a + b - r_hi, a + b - r_lo], axis=1)
    cg, ce = triangle_cos_range(*leg.r, a, b), triangle_cos_range(*leg.r, b, a)
    d_lo, d_hi = leg.delta
    t_lo, t_hi = arm_angle_range(d_lo, d_hi, *angle_range(*cg), s)
    value[:, 2:4], ok = angle_columns(t_lo, t_hi, *limits)
    psi = arm_angle_range(d_lo, d_hi, *angle_range(*ce), -s)  # psi = delta + s eps
    if not gradients:
        return value, None, psi, None
    grad = np.zeros((k, 4, *leg.dr2.shape[1:]))
    grad[:, 0] = leg.dr2
    grad[:, 1] = -leg.dr2[..., ::-1]
    h_lo, h_hi = _height(cg, ce, a, b)
    # 1 / (2 r^2 h) is unbounded where h may vanish (a serial singularity in the box): the
    # derivatives are then infinite at one end, yet may keep one sign (the singular term
    # dominates there), which is all the retraction reads
    bounded = (h_lo > 0) & (r_lo > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv = (1.0 / (2.0 * r_hi**2 * h_hi), np.where(bounded, 1.0 / (2.0 * r_lo**2 * h_lo), np.inf))
        kt = xmul(b * np.clip(ce[0], -1, 1), b * np.clip(ce[1], -1, 1), *inv)  # b cos(eps) / (2 r^2 h)
        ke = xmul(a * np.clip(cg[0], -1, 1), a * np.clip(cg[1], -1, 1), *inv)  # a cos(gamma) / (2 r^2 h)
        dtheta = add(leg.ddelta, scale(leg.dr2, *xmul(s, s, *kt)))
        dpsi = add(leg.ddelta, scale(leg.dr2, *xmul(-s, -s, *ke)))
    for d in (dtheta, dpsi):
        d[leg.holds | (r_lo <= 0)] = UNBOUNDED
        no_nan(d)
    grad[:, 2] = dtheta
    grad[:, 3] = -dtheta[..., ::-1]
    grad[~ok, 2:4] = UNBOUNDED
    if is_full_turn(*limits):
        grad[:, 2:4] = 0.0
    return value, grad, psi, dpsi


def rows_of(leg: LegBox, rows: np.ndarray) -> LegBox:
    """The leg over the boxes `rows` (unique_boxes' inverse: back to one row per asked box)."""
    return LegBox((leg.r[0][rows], leg.r[1][rows]), (leg.delta[0][rows], leg.delta[1][rows]), leg.holds[rows],
                  leg.dr2[rows], leg.ddelta[rows])  # fmt: skip


def revolute_legs(
    mech: Any, legs: list[LegBox], signs: np.ndarray, value: np.ndarray, grad: np.ndarray | None
) -> tuple[list[Interval], list[np.ndarray]]:
    """Every leg's `revolute_columns` written into its four columns of `value` (and `grad`, when
    given): (the distal directions' intervals, their gradients when `grad` is given)."""
    psi, dpsi = [], []
    for j, leg in enumerate(legs):
        value[:, 4 * j : 4 * j + 4], g_j, psi_j, dpsi_j = revolute_columns(
            leg, mech.proximal[j], mech.distal[j], signs[:, j], mech.joint_limits[j], grad is not None
        )
        psi.append(psi_j)
        if grad is not None:
            grad[:, 4 * j : 4 * j + 4] = g_j
            dpsi.append(dpsi_j)
    return psi, dpsi


def triangle_eps(r: np.ndarray, a: Any, b: Any, s: np.ndarray) -> np.ndarray:
    """s eps at exact distances r (the distal link's angle from B - A in the elbow triangle), NaN
    where the leg does not reach strictly (|a - b| < r < a + b)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ce = (b * b + r * r - a * a) / (2 * b * r)
    return np.where((r > np.abs(a - b)) & (r < a + b), s * np.arccos(np.clip(ce, -1, 1)), np.nan)


def revolute_margins(
    r: np.ndarray, theta: np.ndarray, a: np.ndarray, b: np.ndarray, limits: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(margins (k, 4 legs), valid above, invalid below) of revolute_columns' columns at exact
    poses, legs' distances r (k, legs) and actuated angles theta (NaN where unreached): reach
    valid beyond 1e-12 of the leg's size, angles beyond LIMIT_TOL, invalid beyond twice."""
    legs = r.shape[1]
    margin = np.empty((len(r), 4 * legs))
    above, below = np.empty(4 * legs), np.empty(4 * legs)
    for i in range(legs):
        tol = 1e-12 * (a[i] + b[i])
        margin[:, 4 * i] = r[:, i] - abs(a[i] - b[i])
        margin[:, 4 * i + 1] = a[i] + b[i] - r[:, i]
        margin[:, 4 * i + 2 : 4 * i + 4] = angle_margins(theta[:, i], *limits[i])
        above[4 * i : 4 * i + 2], below[4 * i : 4 * i + 2] = tol, -2 * tol
        above[4 * i + 2 : 4 * i + 4], below[4 * i + 2 : 4 * i + 4] = LIMIT_TOL, -2 * LIMIT_TOL
    return margin, above, below


def point_leg(lo: np.ndarray, hi: np.ndarray, base: np.ndarray) -> LegBox:
    """A leg whose platform point is the pose itself (a planar point, the five-bar's P) over boxes
    (k, 2): r, delta and their derivatives, d r^2 = 2 u, d delta = (-u_y, u_x) / r^2."""
    u_lo, u_hi = lo - base, hi - base
    r_lo, r_hi = distance_range(lo, hi, base)
    d_lo, d_hi, holds = direction_range(lo, hi, base)
    holds = holds | (r_lo <= 0)
    dr2 = np.stack([np.stack([2 * u_lo[:, d], 2 * u_hi[:, d]], 1) for d in range(2)], axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv = (1.0 / r_hi**2, np.where(holds, np.inf, 1.0 / np.where(holds, 1.0, r_lo) ** 2))
        ddelta = stack(imul(-u_hi[:, 1], -u_lo[:, 1], *inv), imul(u_lo[:, 0], u_hi[:, 0], *inv))
    ddelta[holds] = UNBOUNDED
    no_nan(ddelta)
    return LegBox((r_lo, r_hi), (d_lo, d_hi), holds, dr2, ddelta)


