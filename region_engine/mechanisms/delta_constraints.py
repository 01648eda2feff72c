"""The Delta's enclosures over pose boxes beyond the legs' reach and limits: det A by a centred
form, and the constraint columns (with gradients in P) that the connectedness proof reads.

det A = u_1 . (u_2 x u_3), rows u_i = B_i - E_i = P + (r - R) e_i - a cos theta_i e_i + a sin
theta_i z, is a smooth function of (P, theta_1, theta_2, theta_3). Over a cell every configuration
lies in the box (cell) x (the arm angles' intervals), so the mean-value theorem over that box gives
det A(centre) +- sum |d det A| half-widths, the partial derivatives enclosed naturally: d det A /
dP = C_1 + C_2 + C_3 (the cofactor rows C_i, C_1 = u_2 x u_3, ...) and d det A / d theta_i = C_i .
a (sin theta_i e_i + cos theta_i z). Intersected with the natural extension, its overestimate falls
with the square of the cell; the arm angles stay bounded through the serial singularities (unlike
their derivatives), so cells crossed by one get a det A sign.

Columns per leg (the reach torus about the arm's axis w_i: B within b of the elbow circle), valid
where > 0: f1 = b^2 - (rho - a)^2 - v^2 (K < rho), f2 = (rho + a)^2 + v^2 - b^2 (K > -rho); the arm
angle's limits theta - L, U - theta (leg_constraints.angle_columns); then det A. Gradients in P:
d rho = (u e_i + h z) / rho, d v^2 = 2 v w_i, d theta = d beta + s d c / sin gamma with d beta =
(h e_i - u z) / rho^2 and d c = (D / a - c d rho) / rho (c = cos gamma = K / rho): unbounded on the
serial singularities (sin gamma = 0), where the retraction fails and the cell splits.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .intervals import LIMIT_TOL, is_full_turn
from .leg_constraints import UNBOUNDED, add, angle_columns, angle_margins, mean_value, no_nan, xmul
from .mechanism import ALL, PARTIAL
from .planar3 import cos_range, imul, sin_range

DELTA_CLOSED = np.array([False, False, True, True] * 3 + [False])  # strict reach, closed limits, det A != 0
REL = 1e-12  # relative padding of the natural extension's products

Interval = tuple[np.ndarray, np.ndarray]


def _iadd(*xs: Interval) -> Interval:
    return sum(x[0] for x in xs), sum(x[1] for x in xs)  # type: ignore[return-value]


def _icross(p: list[Interval], q: list[Interval]) -> list[Interval]:
    def term(i: int, j: int) -> Interval:
        a, b = imul(*p[i], *q[j]), imul(*p[j], *q[i])
        return a[0] - b[1], a[1] - b[0]

    return [term(1, 2), term(2, 0), term(0, 1)]


def _idot(p: list[Interval], q: list[Interval]) -> Interval:
    return _iadd(*(imul(*p[i], *q[i]) for i in range(3)))


def _pad(x: Interval, scale: float) -> Interval:
    m = np.maximum(np.abs(x[0]), np.abs(x[1]))
    return x[0] - REL * (scale + m), x[1] + REL * (scale + m)


def _rows(mech: Any, lo: np.ndarray, hi: np.ndarray, theta: list[Interval]) -> tuple[list, list, list]:
    """Per leg: the row u_i's component intervals, d u_i / d theta_i's, and m_i = u_i - P's (the
    row without the pose: a function of theta_i alone)."""
    a, rows, drows, trig = mech.proximal, [], [], []
    for i, (t_lo, t_hi) in enumerate(theta):
        e = mech.plat.e[i]
        c, s = cos_range(t_lo, t_hi), sin_range(t_lo, t_hi)
        m = (mech.plat.platform_radius - mech.plat.base_radius) - a * c[1], \
            (mech.plat.platform_radius - mech.plat.base_radius) - a * c[0]  # fmt: skip
        row = [(lo[:, d] + e[d] * (m[0] if e[d] >= 0 else m[1]), hi[:, d] + e[d] * (m[1] if e[d] >= 0 else m[0]))
               for d in range(2)]  # fmt: skip
        row.append((lo[:, 2] + a * s[0], hi[:, 2] + a * s[1]))
        row_m = [(e[d] * (m[0] if e[d] >= 0 else m[1]), e[d] * (m[1] if e[d] >= 0 else m[0])) for d in range(2)]
        row_m.append((a * s[0], a * s[1]))
        trig.append(row_m)
        rows.append(row)
        ds = [(a * e[d] * (s[0] if e[d] >= 0 else s[1]), a * e[d] * (s[1] if e[d] >= 0 else s[0])) for d in range(2)]
        ds.append((a * c[0], a * c[1]))
        drows.append(ds)
    return rows, drows, trig


def det_enclosure(
    mech: Any, lo: np.ndarray, hi: np.ndarray, theta: list[Interval], with_grad: bool = False,
    data: list[dict] | None = None,
) -> Any:  # fmt: skip
    """det A's interval over boxes of P with the arm angles in `theta` (one interval per leg):
    the natural extension intersected with the centred form over (P, theta) and, with the legs'
    box `data` (their arm angles' gradients and values at the centre), with the centred form in P
    alone (the total derivative, where every leg's gradient is bounded). With `with_grad`, also
    (k, 3, 2) intervals of the total d det A / dP (unbounded where a leg's is)."""
    rows, drows, ms = _rows(mech, lo, hi, theta)
    cof = [_icross(rows[1], rows[2]), _icross(rows[2], rows[0]), _icross(rows[0], rows[1])]
    scale = mech.scale
    nat = _pad(_idot(rows[0], cof[0]), scale)
    # det(P + m_1, P + m_2, P + m_3) = (P + m_1) . ((m_2 - m_1) x (m_3 - m_1)): the pose once, and
    # the differences of the rows do not move with it (a translation keeps them)
    diff = [[_sub(ms[j][d], ms[0][d]) for d in range(3)] for j in (1, 2)]
    normal = _icross(diff[0], diff[1])  # = C_1 + C_2 + C_3 = d det A / dP at fixed arm angles
    alt = _pad(_idot(rows[0], normal), scale)
    nat = (np.maximum(nat[0], alt[0]), np.minimum(nat[1], alt[1]))
    dp = [_pad(_iadd(cof[0][d], cof[1][d], cof[2][d]), scale) for d in range(3)]
    dp = [(np.maximum(g[0], n[0] - REL * scale), np.minimum(g[1], n[1] + REL * scale)) for g, n in zip(dp, normal,
                                                                                                    strict=True)]
    dt = [_pad(_idot(cof[i], drows[i]), scale) for i in range(3)]
    grad = np.stack([np.stack(g, axis=-1) for g in (*dp, *dt)], axis=1)  # (k, 6, 2)
    half = np.concatenate([0.5 * (hi - lo), np.stack([0.5 * (t[1] - t[0]) for t in theta], axis=1)], axis=1)
    pc = 0.5 * (lo + hi)
    tc = np.stack([0.5 * (t[0] + t[1]) for t in theta], axis=1)
    with np.errstate(invalid="ignore"):
        centre = mech.det_a(pc, tc)
    out = mean_value(nat[0], nat[1], centre, grad, half, scale)
    if data is None:
        return (out, None) if with_grad else out
    total = grad[:, :3].copy()
    for i in range(3):
        dth = _closure_gradient(rows[i], drows[i], data[i]["dtheta"])
        with np.errstate(invalid="ignore"):  # inf - inf: unbounded both ways (NaN, made so below)
            total = add(total, _scale_iv(dth, grad[:, 3 + i]))
    no_nan(total)
    with np.errstate(invalid="ignore"):
        centre = mech.det_a(pc, np.stack([leg["theta_c"] for leg in data], axis=1))
    out = mean_value(out[0], out[1], centre, total, 0.5 * (hi - lo), scale)
    return (out, total) if with_grad else out


def _closure_gradient(row: list[Interval], drow: list[Interval], dtheta: np.ndarray) -> np.ndarray:
    """d theta_i / dP from the closure |u_i|^2 = b^2 (u_i = B_i - E_i): -u_i / (u_i . du_i/dtheta_i),
    over the box, intersected with the triangle's `dtheta` (k, 3, 2); both enclose the one gradient.
    Bounded only where u_i . du_i/dtheta_i (B_ii / -2) excludes 0 over the box and the arm angles'
    intervals: then no configuration of the box is on the leg's serial singularity, so the leg's
    reach cannot change inside the (connected) box, and theta_i is smooth on all of it or absent
    (the centre's exact IK says which): the mean-value form in P holds even where the triangle's
    reach is undecided."""
    den = _idot(row, drow)
    with np.errstate(divide="ignore", invalid="ignore"):
        apart = (den[0] > 0) | (den[1] < 0)
        inv = (np.where(apart, 1.0 / den[1], -np.inf), np.where(apart, 1.0 / den[0], np.inf))
        g = np.stack([np.stack(_neg(imul(*row[d], *inv)), axis=-1) for d in range(3)], axis=1)
    g = no_nan(np.where(apart[:, None, None], g, np.array(UNBOUNDED)))
    out = np.stack([np.maximum(g[..., 0], dtheta[..., 0]), np.minimum(g[..., 1], dtheta[..., 1])], axis=-1)
    return np.where((out[..., :1] > out[..., 1:]), np.nan, out)  # empty: rounding; leave unbounded below


def delta_boxes(mech: Any, lo: np.ndarray, hi: np.ndarray, mode: Any, gradients: bool) -> tuple[Any, ...]:
    """(value (k, 13, 2), grad (k, 13, 3, 2) or None, extra (k,)): per leg f1, f2, theta - L,
    U - theta, then det A. extra: PARTIAL where a leg's box meets its arm's axis (rho = 0, where
    theta is not defined and the columns describe nothing)."""
    k = len(lo)
    signs = np.broadcast_to(np.asarray(mode, dtype=float), (k, 3))
    a, b = mech.proximal, mech.distal
    _, _, theta, data = mech.leg_intervals(lo, hi, mode)
    value = np.empty((k, 13, 2))
    grad = np.zeros((k, 13, 3, 2)) if gradients else None
    for i, leg in enumerate(data):
        rho_lo, rho_hi = leg["rho"]
        v_lo, v_hi = leg["v"]
        v2 = (np.where((v_lo <= 0) & (v_hi >= 0), 0.0, np.minimum(v_lo**2, v_hi**2)), np.maximum(v_lo**2, v_hi**2))
        near = (rho_lo - a, rho_hi - a)
        near2 = (np.where((near[0] <= 0) & (near[1] >= 0), 0.0, np.minimum(near[0] ** 2, near[1] ** 2)),
                 np.maximum(near[0] ** 2, near[1] ** 2))  # fmt: skip
        f1 = _pad((b * b - near2[1] - v2[1], b * b - near2[0] - v2[0]), (a + b) ** 2)
        f2 = _pad(((rho_lo + a) ** 2 + v2[0] - b * b, (rho_hi + a) ** 2 + v2[1] - b * b), (a + b) ** 2)
        value[:, 4 * i] = np.stack(f1, axis=1)
        value[:, 4 * i + 1] = np.stack(f2, axis=1)
        value[:, 4 * i + 2 : 4 * i + 4], ok = angle_columns(*theta[i], *mech.joint_limits[i])
        if not gradients:
            continue
        g = leg_gradients(mech, lo, hi, i, leg, signs[:, i])
        holds, df1, df2, dth = leg["holds"], g["df1"], g["df2"], leg["dtheta"]
        gi = np.zeros((k, 4, 3, 2))
        gi[:, 0] = np.stack([np.stack(g, axis=-1) for g in df1], axis=1)
        gi[:, 1] = np.stack([np.stack(g, axis=-1) for g in df2], axis=1)
        gi[:, 2] = dth
        gi[:, 3] = -dth[..., ::-1]
        gi[~ok, 2:4] = UNBOUNDED
        if is_full_turn(*mech.joint_limits[i]):
            gi[:, 2:4] = 0.0
        gi[holds, 0:2] = UNBOUNDED
        grad[:, 4 * i : 4 * i + 4] = no_nan(gi)
    det, total = det_enclosure(mech, lo, hi, theta, with_grad=True, data=data)
    if gradients:
        grad[:, 12] = total
    value[:, 12] = np.stack(det, axis=1)
    holds_any = np.logical_or.reduce([leg["holds"] for leg in data])
    return value, grad, np.where(holds_any, PARTIAL, ALL).astype(np.int8)


def _clip(x: Interval) -> Interval:
    return np.maximum(x[0], -1.0), np.minimum(x[1], 1.0)


def _scale_const(x: Interval, c: float) -> Interval:
    return (c * x[0], c * x[1]) if c >= 0 else (c * x[1], c * x[0])


def _neg(x: Interval) -> Interval:
    return -x[1], -x[0]


def _sub(x: Interval, y: Interval) -> Interval:
    return x[0] - y[1], x[1] - y[0]


def _scale_iv(iv: np.ndarray, by: np.ndarray) -> np.ndarray:
    """Intervals iv (k, 3, 2) times intervals by (k, 2), per box (ends may be infinite)."""
    p_lo, p_hi = xmul(iv[..., 0], iv[..., 1], by[:, None, 0], by[:, None, 1])
    return np.stack([p_lo, p_hi], axis=-1)


def delta_margins(mech: Any, points: np.ndarray, mode: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact margins of delta_boxes' columns and their tolerances: reach valid beyond 1e-12 (a +
    b)^2, invalid beyond twice; angles beyond LIMIT_TOL; det A (NaN where a leg does not reach)
    valid beyond det_tolerance, invalid at or below 0."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    ik = mech.inverse_kinematics(p, mode)
    u, v, h = mech.plat.leg_coords(p)
    rho = np.hypot(u, h)
    a, b = mech.proximal, mech.distal
    margin = np.empty((len(p), 13))
    above, below = np.empty(13), np.empty(13)
    tol = 1e-12 * (a + b) ** 2
    for i in range(3):
        margin[:, 4 * i] = b * b - (rho[:, i] - a) ** 2 - v[:, i] ** 2
        margin[:, 4 * i + 1] = (rho[:, i] + a) ** 2 + v[:, i] ** 2 - b * b
        margin[:, 4 * i + 2 : 4 * i + 4] = angle_margins(ik.joints[:, i], *mech.joint_limits[i])
        above[4 * i : 4 * i + 2], below[4 * i : 4 * i + 2] = tol, -2 * tol
        above[4 * i + 2 : 4 * i + 4], below[4 * i + 2 : 4 * i + 4] = LIMIT_TOL, -2 * LIMIT_TOL
    margin[:, 12] = np.where(ik.reach.all(axis=1), mech.det_a(p, np.nan_to_num(ik.joints)), np.nan)
    above[12], below[12] = mech.det_tolerance, 0.0
    return margin, above, below


def leg_gradients(mech: Any, lo: np.ndarray, hi: np.ndarray, i: int, leg: dict, s: np.ndarray) -> dict[str, Any]:
    """Interval gradients in P over the boxes of leg i's reach columns f1, f2 (lists of three
    intervals) and of its arm angle theta ((k, 3, 2), unbounded where the box meets the arm's
    axis or the serial singularity), from the leg's box data (Delta.leg_intervals)."""
    k = len(lo)
    a = mech.proximal
    rho_lo, rho_hi = leg["rho"]
    v_lo, v_hi = leg["v"]
    near = (rho_lo - a, rho_hi - a)
    e, w = mech.plat.e[i], mech.plat.w[i]
    holds = leg["holds"]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv = (1.0 / rho_hi, np.where(holds, np.inf, 1.0 / np.where(holds, 1.0, rho_lo)))
        ur = _clip(xmul(*leg["u"], *inv))  # u / rho, h / rho: within [-1, 1]
        hr = _clip(xmul(*leg["h"], *inv))
        drho = [_scale_const(ur, e[0]), _scale_const(ur, e[1]), hr]
        dv2 = [_scale_const(xmul(v_lo, v_hi, 2.0, 2.0), w[0]), _scale_const(xmul(v_lo, v_hi, 2.0, 2.0), w[1]),
               (np.zeros(k), np.zeros(k))]  # fmt: skip
        df1 = [_sub(_neg(xmul(2 * near[0], 2 * near[1], *drho[d])), dv2[d]) for d in range(3)]
        df2 = [_iadd(xmul(2 * (rho_lo + a), 2 * (rho_hi + a), *drho[d]), dv2[d]) for d in range(3)]
        dbeta = [_scale_const(xmul(*hr, *inv), e[0]), _scale_const(xmul(*hr, *inv), e[1]),
                 _neg(xmul(*ur, *inv))]  # fmt: skip
        d_lo, d_hi = mech.plat.offset_box(lo, hi, i)
        c_lo, c_hi = np.clip(leg["cg"][0], -1, 1), np.clip(leg["cg"][1], -1, 1)
        dc = [xmul(*_sub((d_lo[:, d] / a, d_hi[:, d] / a), xmul(c_lo, c_hi, *drho[d])), *inv) for d in range(3)]
        big = np.maximum(np.abs(c_lo), np.abs(c_hi))
        small = np.where((c_lo <= 0) & (c_hi >= 0), 0.0, np.minimum(np.abs(c_lo), np.abs(c_hi)))
        sin_lo, sin_hi = np.sqrt(np.maximum(1 - big**2, 0.0)) * (1 - 1e-12), np.sqrt(1 - small**2) * (1 + 1e-12)
        isin = (1.0 / sin_hi, np.where(sin_lo > 0, 1.0 / np.where(sin_lo > 0, sin_lo, 1.0), np.inf))
        s_i = s
        dtheta = [_iadd(dbeta[d], xmul(*xmul(s_i, s_i, *dc[d]), *isin)) for d in range(3)]
    dth = np.stack([np.stack(g, axis=-1) for g in dtheta], axis=1)
    dth[holds] = UNBOUNDED
    return {"df1": df1, "df2": df2, "dtheta": no_nan(dth)}
