"""Connected valid parts of 3-RPR cells: the certificate that lets a crossed cell stay a leaf.

A cell the enclosures leave undecided (every leg reaching, some constraint neither proven
satisfied nor violated over it) is a leaf all the same when, for each sign s of det A, the
cell's valid part {rho_i >= lo_i, rho_i <= hi_i, s g > 0} is proven connected, and whether it
is empty is known. The proof (`retracting_corner`): for some order of the axes, every
constraint undecided over the cell is monotone along the first axis with its valid side
growing toward one common face; every one still undecided on that face is monotone along the
second axis toward one common edge; and every one still undecided on the edge along the third
toward one common end K. Sliding a valid pose toward the face, then the edge, then K keeps it
valid (the constraints proven over a face stay proven there), so the part retracts onto the
point K within itself: it is connected, and non-empty exactly when K is valid, one exact pose
evaluation (`_corner_status`: K must be valid, or invalid, by more than the IK's tolerances;
a K on a limit surface or on det A = 0 leaves the cell unproven, since the part could be
flat). Monotonicity comes from interval enclosures of the partial derivatives of rho_i^2 and
of g (det A = rho_1 rho_2 rho_3 g), `pose_gradients`.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from .intervals import LIMIT_TOL, sine_sign
from .mechanism import ALL, NONE, PARTIAL
from .planar3 import (
    cos_range,
    det_rows,
    direction_range,
    distance_range,
    g_enclosure,
    g_gradient,
    g_sign,
    imul,
    sin_range,
)

DET = 6  # constraint columns: 2i rho_i >= lo_i, 2i + 1 rho_i <= hi_i (legs i = 0-2), 6 s g > 0
CHUNK = 4000  # cells per certificate call (bounded temporaries)


def pose_gradients(mech: Any, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Intervals (k, 4, 3, 2) of the partial derivatives in (x, y, phi) of rho_1^2, rho_2^2,
    rho_3^2 and g over pose boxes (planar3's enclosures); for d rho_i^2 / dphi only its sign
    is kept: [1, 1], [-1, -1], [0, 0] when c_i = 0, or [-1, 1] when unproven."""
    plat, k = mech.plat, len(lo)
    out = np.zeros((k, 4, 3, 2))
    boxes = plat.attachment_boxes(lo, hi)
    psi = [direction_range(b_lo, b_hi, mech.bases[i])[:2] for i, (b_lo, b_hi) in enumerate(boxes)]
    grads = g_gradient(psi, lo[:, 2], hi[:, 2], plat)
    out[:, 3, 2] = np.stack(grads[3], axis=1)
    for i, (b_lo, b_hi) in enumerate(boxes):
        u_lo, u_hi = b_lo - mech.bases[i], b_hi - mech.bases[i]
        a_lo, a_hi = lo[:, 2] + plat.c_angle[i], hi[:, 2] + plat.c_angle[i]
        rx = [plat.c_norm[i] * v for v in cos_range(a_lo, a_hi)]  # R(phi) c_i
        ry = [plat.c_norm[i] * v for v in sin_range(a_lo, a_hi)]
        # d rho_i^2 = 2 u . du, u = O - A_i + R c_i: du/dx = (1, 0), du/dy = (0, 1), and
        # u . (J R c_i) = (R c_i) x (O - A_i) = |c_i| |O - A_i| sin(theta - phi - alpha_i)
        out[:, i, 0] = np.stack([2 * u_lo[:, 0], 2 * u_hi[:, 0]], axis=1)
        out[:, i, 1] = np.stack([2 * u_lo[:, 1], 2 * u_hi[:, 1]], axis=1)
        t_lo, t_hi, holds = direction_range(lo[:, :2], hi[:, :2], mech.bases[i])
        s = sine_sign(t_lo - a_hi, t_hi - a_lo)
        s[holds] = 0
        s = np.where(plat.c_norm[i] == 0, 0.0, s)  # c_i = 0: rho_i does not depend on phi
        out[:, i, 2] = np.where(plat.c_norm[i] == 0, 0.0, np.where(s[:, None] == 0, [-1.0, 1.0], s[:, None]))
        # psi_i = atan2(u): dpsi = (u x du) / rho^2
        r_lo, r_hi = distance_range(b_lo, b_hi, mech.bases[i])
        inv = (1.0 / r_hi**2, 1.0 / np.maximum(r_lo, 1e-300) ** 2)
        d1, d2 = imul(u_lo[:, 0], u_hi[:, 0], *rx), imul(u_lo[:, 1], u_hi[:, 1], *ry)
        for axis, part in enumerate(
            (
                imul(-u_hi[:, 1], -u_lo[:, 1], *inv),
                imul(u_lo[:, 0], u_hi[:, 0], *inv),
                imul(d1[0] + d2[0], d1[1] + d2[1], *inv),
            )
        ):
            term = imul(grads[i][0], grads[i][1], *part)
            out[:, 3, axis] += np.stack(term, axis=1)
    return out


def constraint_status(mech: Any, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(legs, det_sign, reach) over pose boxes, as `ThreeRPR.enclose` proves them but per limit:
    legs (k, 6) ALL / PARTIAL / NONE for rho_i >= lo_i (column 2i) and rho_i <= hi_i (2i + 1)
    (`enclose`'s PARTIAL does not say which limit crosses); det_sign g's proven sign (0:
    undecided); reach: every leg proven away from its base and the orientation within limits."""
    legs = np.empty((len(lo), 6), dtype=np.int8)
    reach, psi = mech.plat.orientation_status(lo[:, 2], hi[:, 2])[0].copy(), []
    for i, (b_lo, b_hi) in enumerate(mech.plat.attachment_boxes(lo, hi)):
        r_lo, r_hi = distance_range(b_lo, b_hi, mech.bases[i])
        d_lo, d_hi, holds = direction_range(b_lo, b_hi, mech.bases[i])
        psi.append((d_lo, d_hi))
        reach &= ~holds & (r_lo > 0)
        l_lo, l_hi = mech.joint_limits[i]
        legs[:, 2 * i] = np.where(r_lo >= l_lo, ALL, np.where(r_hi < l_lo, NONE, PARTIAL))
        legs[:, 2 * i + 1] = np.where(r_hi <= l_hi, ALL, np.where(r_lo > l_hi, NONE, PARTIAL))
    return legs, g_sign(*g_enclosure(psi, lo[:, 2], hi[:, 2], mech.plat)), reach


def status_of(mech: Any, lo: np.ndarray, hi: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """(k, 7) ALL / PARTIAL / NONE of the 6 leg limits and of sign * g > 0."""
    legs, det, _ = constraint_status(mech, lo, hi)
    det_status = np.where(det == 0, PARTIAL, np.where(det == sign, ALL, NONE)).astype(np.int8)
    return np.concatenate([legs, det_status[:, None]], axis=1)


def valid_side(grad: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """Intervals (k, 7, 2) of the derivatives, along one axis, of functions f_c valid where
    f_c <= 0 (< 0 for g): lo_i^2 - rho_i^2, rho_i^2 - hi_i^2 and -sign g, from `pose_gradients`'
    (k, 4, 2) along that axis."""
    out = np.empty((len(grad), 7, 2))
    out[:, 0:6:2] = -grad[:, :3, ::-1]
    out[:, 1:6:2] = grad[:, :3]
    out[:, DET] = np.where(sign[:, None] > 0, -grad[:, 3, ::-1], grad[:, 3])
    return out


def retracting_corner(
    mech: Any, lo: np.ndarray, hi: np.ndarray, active: np.ndarray, sign: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(proven, empty, corner, order) for the valid part of det A sign `sign` (k,) of each cell,
    `active` (k, 7) its undecided constraints: proven, the module's retraction holds for some axis
    order; empty, a constraint proven violated on the face or edge the part retracts to; corner
    (k, 3), the point K it retracts to, and order (k, 3), the axes slid along, first to last (where
    proven and not empty): a valid pose X of the cell slides to K[order[0]] along order[0], then
    along order[1], then order[2], valid all the way."""
    k = len(lo)
    proven, empty = np.zeros(k, dtype=bool), np.zeros(k, dtype=bool)
    corner = np.full((k, 3), np.nan)
    axes = np.full((k, 3), -1, dtype=np.int64)
    grad0 = pose_gradients(mech, lo, hi)
    for order in itertools.permutations(range(3)):
        live = np.flatnonzero(~proven)  # cells still retracting in this order (failed ones dropped)
        if len(live) == 0:
            break
        b_lo, b_hi, act = lo[live].copy(), hi[live].copy(), active[live].copy()
        for stage, axis in enumerate(order):
            if stage:
                status = status_of(mech, b_lo, b_hi, sign[live])
                gone = (act & (status == NONE)).any(axis=1)  # nothing valid on the face: empty
                proven[live[gone]] = empty[live[gone]] = True
                keep = ~gone
                live, b_lo, b_hi, act = live[keep], b_lo[keep], b_hi[keep], act[keep] & (status[keep] != ALL)
            grad = grad0[live] if stage == 0 else pose_gradients(mech, b_lo, b_hi)
            d = valid_side(grad[:, :, axis], sign[live])
            up, down = (~act | (d[..., 0] >= 0)), (~act | (d[..., 1] <= 0))  # f_c weakly increasing / decreasing
            to_lo = up.all(axis=1)  # every undecided f_c decreases toward the low end
            ok = to_lo | down.all(axis=1)
            b_lo[:, axis] = b_hi[:, axis] = np.where(to_lo, b_lo[:, axis], b_hi[:, axis])
            live, b_lo, b_hi, act = live[ok], b_lo[ok], b_hi[ok], act[ok]
        proven[live] = True
        corner[live] = b_lo
        axes[live] = order
    return proven, empty, corner, axes


def retractions(mech: Any, lo: np.ndarray, hi: np.ndarray, sign: np.ndarray) -> tuple[np.ndarray, ...]:
    """(ok, corner, order) per cell for its valid part of det A sign sign[i]: ok where the part is
    proven connected and non-empty (as connected_parts), with `retracting_corner`'s K and axis
    order: the proven path of any valid pose of the cell to K (what a plan crosses a part by)."""
    legs, det, reach = constraint_status(mech, lo, hi)
    reach &= ~(legs == NONE).any(axis=1) & (det != -sign)
    active = np.concatenate([legs == PARTIAL, (det == 0)[:, None]], axis=1)
    proven, empty, corner, order = retracting_corner(mech, lo, hi, active, sign)
    ok = reach & proven & ~empty
    good = np.flatnonzero(ok)
    ok[good] = _corner_status(mech, corner[good], sign[good]) == 1
    return ok, corner, order


def connected_parts(mech: Any, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(status, corner): status (k, 2) int8, per sign (+, -) of det A: 1 when the cell's valid
    part of that sign is proven connected and non-empty, 0 when proven empty, -1 when unproven;
    corner (k, 2, 3): where status is 1, the valid pose K the part retracts to (NaN elsewhere)."""
    out = np.full((len(lo), 2), -1, dtype=np.int8)
    corners = np.full((len(lo), 2, 3), np.nan)
    for start in range(0, len(lo), CHUNK):
        c_lo, c_hi = lo[start : start + CHUNK], hi[start : start + CHUNK]
        legs, det, reach = constraint_status(mech, c_lo, c_hi)
        reach &= ~(legs == NONE).any(axis=1)
        block, at = out[start : start + CHUNK], corners[start : start + CHUNK]
        for col, s in enumerate((1, -1)):
            block[det == -s, col] = 0  # det A proven of the other sign: no part of this one
            rows = np.flatnonzero(reach & (det != -s))
            if len(rows) == 0:
                continue
            active = np.concatenate([legs[rows] == PARTIAL, (det[rows] == 0)[:, None]], axis=1)
            proven, empty, corner, _ = retracting_corner(mech, c_lo[rows], c_hi[rows], active, np.full(len(rows), s))
            status = np.where(proven, 0, -1).astype(np.int8)
            check = np.flatnonzero(proven & ~empty)
            if len(check):
                status[check] = _corner_status(mech, corner[check], s)
            block[rows, col] = status
            got = status == 1
            at[rows[got], col] = corner[got]
    return out, corners


def _corner_status(mech: Any, poses: np.ndarray, s: int | np.ndarray) -> np.ndarray:
    """Per retraction corner K: 1 when K is valid with margins (every leg beyond LIMIT_TOL inside
    its limits, s det A above det_tolerance): the part then holds a neighbourhood of K in the
    cell, a set of positive volume; 0 when K is invalid beyond them (a constraint violated at K
    was undecided through all three retractions, since K lies on every face and edge where one
    was proven, so it is smallest at K over the whole cell: no pose of the cell is valid, even to
    the IK's tolerances; for det A, s g is largest at K and the rho_i are positive); -1 in
    between (K on a limit or on det A = 0: the cell is split). The IK rounds rho on its own, so
    the empty side keeps twice LIMIT_TOL."""
    _, u, r = mech._legs(poses)
    rho = np.hypot(u[..., 0], u[..., 1])
    margin = np.minimum(rho - mech.joint_limits[:, 0], mech.joint_limits[:, 1] - rho)
    d = s * det_rows(u, r)
    strict = (margin > LIMIT_TOL).all(axis=1) & (d > mech.det_tolerance)
    out = (margin < -2 * LIMIT_TOL).any(axis=1) | (d <= 0)
    return np.where(strict, 1, np.where(out, 0, -1)).astype(np.int8)
