"""Joins through a folded leg of the five-bar, proven in joint space.

Folded leg j (elbow E_j = A_j + a_j u(t), u(t) = (cos t, sin t)): P lies on the circle of
radius |a_j - b_j| around A_j, at P* = A_j + (a_j - b_j) u(t), which is leg j's inner serial
singularity. When a_j = b_j that circle is the base itself and leg j turns freely there: both
branches of leg j meet at ONE workspace point over a whole interval of theta_j, and a tiny gap
makes the circle far smaller than any cell, so no transition cell sees these joins.

In joint space they are plain. Take the folded configuration c* = (theta_j = t, theta_k =
IK_k(P*)) (F(P*, c*) = 0 since |P* - E_j| = b_j) with det A of strict sign s, and the path
c(tau) = c* + tau e_k, |tau| <= eta: E_j stays put and P turns about it, off the singular
circle on both sides. P(tau) is the intersection of the distal circles (centres E_1, E_2) on
the side whose det A sign is s: writing d = |E_2 - E_1| and h the half chord, (P - E_1) x
(P - E_2) = s h d, so det A keeps its strict sign, and P moves continuously, as long as d stays
strictly inside (|b_1 - b_2|, b_1 + b_2). d is a_k-Lipschitz in tau, so samples of spacing
delta whose margins all exceed a_k delta / 2 (plus a rounding pad) prove it over the whole
path. Joints stay within limits: theta_j is fixed strictly inside its limits and theta_k runs
over a segment whose ends are strictly inside a (convex) limit interval, or a full turn. So
every configuration of the path is regular, and its two ends, whose working modes are checked
to differ in leg j only, lie in one R_j, with c* on leg j's singularity between them.

When a_j = b_j exactly, all folded configurations of one branch of the other leg share P* = A_j
and theta_k: only theta_j turns, and det A = 4 (A_j - E_j) x (A_j - E_k) vanishes only where
E_j - A_j is parallel to A_j - E_k, i.e. at theta_j = angle(A_j - E_k) mod pi. Folded
configurations on one arc between these zeros (within the limits, which are an interval or a
full turn) are joined by turning leg j alone through regular configurations: their bridges get
one `family`, and every end of a family lies in one R_j.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .intervals import TWO_PI, is_full_turn
from .mechanism import JointBridge

FiveBar = Any  # a five_bar.FiveBar (not imported: five_bar imports this module)

FOLDS = 48  # folded configurations tried per leg and branch of the other leg
ETAS = (2e-3, 6e-3, 0.02, 0.06, 0.2)  # lengths (rad) of the joint-space path on each side
SAMPLES = 513  # Lipschitz samples along one side of a path


def forward_kinematics(mech: FiveBar, joints: np.ndarray, sign: int) -> np.ndarray:
    """P of each joint vector on the assembly side whose det A sign is `sign` (NaN if none)."""
    e = mech.elbows(joints)
    c, d_vec = e[:, 0], e[:, 1] - e[:, 0]
    b1, b2 = mech.distal
    d = np.hypot(d_vec[:, 0], d_vec[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        along = (b1 * b1 - b2 * b2 + d * d) / (2 * d)
        h = np.sqrt(b1 * b1 - along * along)
        u = d_vec / d[:, None]
    n = np.stack([-u[:, 1], u[:, 0]], axis=1)
    return c + along[:, None] * u + sign * h[:, None] * n


def _strictly_within(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return np.full(values.shape, True) if is_full_turn(lo, hi) else (values > lo) & (values < hi)


def _side(mech: FiveBar, j: int, c: np.ndarray, sign: int, tau: float) -> tuple | None:
    """The end of the path c + [0, tau] e_k, proven regular, as (mode, point, joints), or None."""
    k = 1 - j
    if not _strictly_within(np.asarray([c[k], c[k] + tau]), *mech.joint_limits[k]).all():
        return None
    taus = np.linspace(0.0, tau, SAMPLES)
    ek = mech.bases[k] + mech.proximal[k] * np.stack([np.cos(c[k] + taus), np.sin(c[k] + taus)], axis=1)
    ej = mech.bases[j] + mech.proximal[j] * np.array([np.cos(c[j]), np.sin(c[j])])
    d = np.hypot(*(ek - ej).T)
    b1, b2 = mech.distal
    margin = np.minimum(d - abs(b1 - b2), b1 + b2 - d)
    scale = 1.0 + np.abs(mech.bases).max() + mech.proximal.sum() + mech.distal.sum()
    if margin.min() <= mech.proximal[k] * abs(tau) / (SAMPLES - 1) / 2 + 1e-12 * scale:
        return None
    q = c.copy()
    q[k] += tau
    p = forward_kinematics(mech, q[None], sign)
    modes = mech.branch_signs(p, q[None])[0]
    if not np.isfinite(p).all() or (modes == 0).any() or np.sign(mech.det_a(p, q[None])[0]) != sign:
        return None
    return tuple(int(m) for m in modes), tuple(p[0].tolist()), tuple(q.tolist())


def fold_bridges(mech: FiveBar, max_gap: float, etas: tuple[float, ...] = ETAS) -> list[JointBridge]:
    """Proven joint-space paths through leg j's folded configurations, for every leg whose
    singular circle around its base has a radius |a_j - b_j| of at most max_gap."""
    out = []
    for j in range(2):
        k = 1 - j
        if abs(mech.proximal[j] - mech.distal[j]) > max_gap:
            continue
        lo, hi = mech.joint_limits[j]
        if is_full_turn(lo, hi):
            t = lo + TWO_PI * np.arange(FOLDS) / FOLDS
        else:
            t = np.linspace(lo, hi, FOLDS + 2)[1:-1]
        p_star = mech.bases[j] + (mech.proximal[j] - mech.distal[j]) * np.stack([np.cos(t), np.sin(t)], axis=1)
        for s_k in (1, -1):
            mode = (1, s_k) if j == 0 else (s_k, 1)
            ik = mech.inverse_kinematics(p_star, mode)
            q = np.empty((FOLDS, 2))
            q[:, j], q[:, k] = t, ik.joints[:, k]
            det = mech.det_a(p_star, np.nan_to_num(q))
            ok = ik.reach[:, k] & ik.in_limits[:, k] & (np.abs(det) > 1e3 * mech.det_tolerance)
            ok &= np.abs(mech.constraints(p_star, np.nan_to_num(q))).max(axis=1) < 1e-9 * mech.distal.max() ** 2
            family = np.full(FOLDS, -1)
            if mech.proximal[j] == mech.distal[j]:  # P* = A_j for every t: arcs between det A zeros
                ek = mech.bases[k] + mech.proximal[k] * np.stack([np.cos(q[:, k]), np.sin(q[:, k])], axis=1)
                zero = np.arctan2(*(mech.bases[j] - ek).T[::-1])
                arc = np.floor((t - zero) / np.pi).astype(int)
                arc = np.mod(arc, 2) if is_full_turn(lo, hi) else arc - arc.min()
                family = 1000 * (2 * j + (s_k > 0)) + arc
            for i in np.flatnonzero(ok):
                sign = int(np.sign(det[i]))
                for eta in etas:
                    ends = (_side(mech, j, q[i], sign, eta), _side(mech, j, q[i], sign, -eta))
                    if None in ends or ends[0][0][j] == ends[1][0][j] or not ends[0][0][k] == ends[1][0][k] == s_k:
                        continue
                    via_p, via_q = tuple(p_star[i].tolist()), tuple(q[i].tolist())
                    out.append(JointBridge(j, sign, via_p, via_q, ends, int(family[i])))
    return out
