"""Joins through a folded leg of the 3-RRR, proven along paths of configurations.

Leg i folded: E_i = A_i + a_i u(t), u(t) = (cos t, sin t), and B_i on the circle of radius
|a_i - b_i| around A_i, at B* = A_i + (a_i - b_i) u(t): leg i's inner serial singularity. When
a_i = b_i that circle is the base itself and leg i turns freely there (theta_i arbitrary): both
branches meet along one curve of poses, B_i = A_i, over every theta_i, and a small gap makes the
circle far thinner than any cell, so no transition cell sees these joins.

Path: hold theta_i = t (so E_i stays put) and translate the platform (phi fixed) so that B_i
runs along its distal circle around E_i through B*: B_i(tau) = E_i + R(tau) (B* - E_i), tau in
[-eta, eta]. Leg i's configuration exists all along (|B_i - E_i| = b_i) and its branch sign,
(E_i - A_i) x (B_i - E_i) = -a_i b_i sin(tau), flips at tau = 0; its distal direction is
psi_i = t + pi + tau exactly. The other legs keep their branches. Over each piece of tau the
pose box (the arc's chord box grown by its sagitta) is enclosed as a cell is
(ThreeRRR.fold_path_enclosure): every other leg reaches strictly within its limits, and det A
has the strict sign s, with leg i's direction interval known exactly; pieces are halved until
proven (or the path is given up). theta_i = t is fixed strictly inside its limits and phi strictly
inside the orientation limits, so every configuration of the path is regular: its two ends, whose
working modes differ in leg i only, lie in one R_j, with the folded configuration between them.

When a_i = b_i, the folded configurations at one orientation phi with the other legs' branches
fixed share the pose (B_i = A_i) and the other joints; only theta_i turns, and det A is linear in
u(theta_i) (row i is), so it vanishes at two opposite values of theta_i only. Folded
configurations on one arc between these zeros (within the limits, an interval or a full turn) are
joined by turning leg i alone through configurations with det A of one strict sign: their bridges
get one `family`, and every end of a family lies in one R_j.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from . import rr_leg
from .intervals import TWO_PI, is_full_turn
from .mechanism import JointBridge

ThreeRRR = Any  # a three_rrr.ThreeRRR (not imported: three_rrr imports this module)

PHIS = 8  # orientations tried per leg
FOLDS = 12  # values of the folded leg's joint tried per orientation
ETAS = (0.03, 0.1, 0.3)  # lengths (rad of tau) of the path on each side
SAMPLES = 17  # exact samples per path side checked before its proof
MAX_HALVINGS = 12  # pieces of a path down to eta / 4096
MAX_PIECES = 20_000  # pieces of all paths at once (beyond: the open paths are given up)


def _inner(lo: float, hi: float, n: int) -> np.ndarray:
    """n values strictly inside [lo, hi], or spread over the turn when it is a full one."""
    return lo + TWO_PI * np.arange(n) / n if is_full_turn(lo, hi) else np.linspace(lo, hi, n + 2)[1:-1]


def _path_poses(mech: ThreeRRR, leg: int, x0: np.ndarray, t: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Poses with leg `leg` held at theta = t and B rotated by tau about its elbow from x0."""
    b = mech.distal[leg]
    w = -b * np.stack([np.cos(t), np.sin(t)], axis=1)  # B* - E
    ang = t + np.pi + tau
    bt = b * np.stack([np.cos(ang), np.sin(ang)], axis=1) - w  # B(tau) - B*
    return np.concatenate([x0[:, :2] + bt, x0[:, 2:]], axis=1)


def _sampled(
    mech: ThreeRRR, leg: int, x0: np.ndarray, t: np.ndarray, mode: tuple, sign: np.ndarray, eta: float
) -> np.ndarray:
    """A cheap filter before the proof: at SAMPLES poses of each path the other legs reach within
    limits and det A (leg `leg` held at t) has the sign (a failure here refutes the path)."""
    ok = np.ones(len(x0), dtype=bool)
    others = [k for k in range(3) if k != leg]
    for tau in np.linspace(0.0, eta, SAMPLES):
        p = _path_poses(mech, leg, x0, t, np.full(len(x0), tau))
        ik = mech.inverse_kinematics(p, mode)
        q = np.nan_to_num(ik.joints)
        q[:, leg] = t
        ok &= ik.reach[:, others].all(axis=1) & ik.in_limits[:, others].all(axis=1)
        ok &= np.sign(mech.det_a(p, q)) == sign
    return ok


def _prove_paths(
    mech: ThreeRRR, leg: int, x0: np.ndarray, t: np.ndarray, mode: np.ndarray, sign: np.ndarray, eta: np.ndarray
) -> np.ndarray:
    """Each path tau in [0, eta[i]] (eta may be negative) proven: other legs strict, det A of sign[i]."""
    b = mech.distal[leg]
    scale = 1.0 + np.abs(mech.bases).max() + mech.proximal.sum() + mech.distal.sum()
    ok = np.ones(len(x0), dtype=bool)
    seg = np.arange(len(x0))
    t0, t1 = np.minimum(0.0, eta), np.maximum(0.0, eta)
    modes = {tuple(m) for m in mode}
    for _ in range(MAX_HALVINGS + 1):
        if len(seg) == 0:
            break
        p0 = _path_poses(mech, leg, x0[seg], t[seg], t0)
        p1 = _path_poses(mech, leg, x0[seg], t[seg], t1)
        sag = b * (1.0 - np.cos(0.5 * (t1 - t0))) + 1e-12 * scale  # the arc lies within its chord box grown so
        lo = np.minimum(p0, p1)
        hi = np.maximum(p0, p1)
        lo[:, :2] -= sag[:, None]
        hi[:, :2] += sag[:, None]
        psi_lo, psi_hi = t[seg] + np.pi + t0, t[seg] + np.pi + t1
        done = np.zeros(len(seg), dtype=bool)
        bad = np.zeros(len(seg), dtype=bool)
        for m in modes:
            rows = np.flatnonzero((mode[seg] == np.asarray(m)).all(axis=1))
            if len(rows) == 0:
                continue
            strict, det = mech.fold_path_enclosure(lo[rows], hi[rows], m, leg, psi_lo[rows], psi_hi[rows])
            done[rows] = strict & (det == sign[seg[rows]])
            bad[rows] = det == -sign[seg[rows]]
        ok[seg[bad]] = False
        keep = ~done & ~bad & ok[seg]
        if keep.sum() > MAX_PIECES // 2:
            ok[seg[keep]] = False
            keep[:] = False
        seg, t0, t1 = seg[keep], t0[keep], t1[keep]
        mid = 0.5 * (t0 + t1)
        seg, t0, t1 = np.concatenate([seg, seg]), np.concatenate([t0, mid]), np.concatenate([mid, t1])
    ok[seg] = False  # undecided at the smallest piece
    return ok


def fold_bridges(mech: ThreeRRR, max_gap: float, etas: tuple[float, ...] = ETAS) -> list[JointBridge]:
    """Proven paths through leg i's folded configurations, for every leg whose singular circle
    around its base has a radius |a_i - b_i| of at most max_gap."""
    out: list[JointBridge] = []
    plat = mech.plat
    phis = _inner(*plat.orientation, PHIS)
    for leg in range(3):
        a, b = mech.proximal[leg], mech.distal[leg]
        if abs(a - b) > max_gap:
            continue
        others = [k for k in range(3) if k != leg]
        lo, hi = mech.joint_limits[leg]
        ts = _inner(lo, hi, FOLDS)
        phi, t = (g.ravel() for g in np.meshgrid(phis, ts, indexing="ij"))
        u = np.stack([np.cos(t), np.sin(t)], axis=1)
        b_star = mech.bases[leg] + (a - b) * u
        ang = phi + plat.c_angle[leg]
        r = plat.c_norm[leg] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        x0 = np.concatenate([b_star - r, phi[:, None]], axis=1)
        for combo, signs in enumerate(itertools.product((1, -1), repeat=2)):
            mode = [1, 1, 1]
            for k, s in zip(others, signs, strict=True):
                mode[k] = s
            ik = mech.inverse_kinematics(x0, tuple(mode))
            q = ik.joints.copy()
            q[:, leg] = t
            q0 = np.nan_to_num(q)
            det = mech.det_a(x0, q0)
            good = ik.reach[:, others].all(axis=1) & ik.in_limits[:, others].all(axis=1)
            good &= np.abs(det) > 1e3 * mech.det_tolerance
            good &= np.abs(mech.constraints(x0, q0)).max(axis=1) < 1e-9 * mech.distal.max() ** 2
            family = np.full(len(t), -1)
            if a == b:  # B_i = A_i for every t at one phi: arcs of t between the zeros of det A
                q_c, q_s = q0.copy(), q0.copy()
                q_c[:, leg], q_s[:, leg] = 0.0, np.pi / 2
                d_c, d_s = mech.det_a(x0, q_c), mech.det_a(x0, q_s)  # det = d_c cos t + d_s sin t
                zero = np.arctan2(-d_c, d_s)
                arc = np.floor((t - zero) / np.pi).astype(int)
                # 0..2 whatever the limits' numbers (t - lo < 2 pi), so the key below never spills
                # into another orientation's, combination's or leg's families
                arc = np.mod(arc, 2) if is_full_turn(lo, hi) else arc - np.floor((lo - zero) / np.pi).astype(int)
                phi_index = np.repeat(np.arange(len(phis)), len(ts))
                family = ((leg * 4 + combo) * len(phis) + phi_index) * 8 + arc
            rows = np.flatnonzero(good)
            if len(rows) == 0:
                continue
            sign = np.sign(det[rows]).astype(int)
            for eta in etas:  # the shortest path that proves wins; longer ones for the rest
                if len(rows) == 0:
                    break
                pair = []
                ok = np.ones(len(rows), dtype=bool)
                for side in (eta, -eta):
                    end_mode = np.tile(mode, (len(rows), 1))
                    end_mode[:, leg] = -int(np.sign(side))
                    ok &= _sampled(mech, leg, x0[rows], t[rows], tuple(end_mode[0]), sign, side)
                    todo = np.flatnonzero(ok)
                    ok[todo] = _prove_paths(
                        mech, leg, x0[rows[todo]], t[rows[todo]], end_mode[todo], sign[todo], np.full(len(todo), side)
                    )
                    p = _path_poses(mech, leg, x0[rows], t[rows], np.full(len(rows), side))
                    e_ik = mech.inverse_kinematics(p, tuple(end_mode[0]))
                    jq = np.nan_to_num(e_ik.joints)
                    ok &= e_ik.valid & (np.abs(np.angle(np.exp(1j * (jq[:, leg] - t[rows])))) < 1e-9)
                    ok &= (mech.branch_signs(p, jq) == end_mode).all(axis=1)
                    ok &= np.sign(mech.det_a(p, jq)) == sign
                    pair.append((tuple(int(v) for v in end_mode[0]), p, jq))
                for i in np.flatnonzero(ok):
                    row = rows[i]
                    ends = tuple((m, tuple(p[i].tolist()), tuple(jq[i].tolist())) for m, p, jq in pair)
                    via = (tuple(x0[row].tolist()), tuple(q[row].tolist()))
                    out.append(JointBridge(leg, int(sign[i]), *via, ends, int(family[row])))
                rows, sign = rows[~ok], sign[~ok]
    return out


def prove_fold_segments(
    mech: ThreeRRR, leg: int, fold: np.ndarray, ends: np.ndarray, mode: tuple, sign: int
) -> np.ndarray:
    """Straight pose segments from a folded pose `fold` (B_leg = A_leg, a = b) to ends[i] at the
    same orientation, proven: every pose but the fold a regular configuration of `mode` with det
    A of `sign` (what a plan crosses such a fold along: see plan_transition.py), by
    rr_leg.prove_fold_segments with this mechanism's enclosure: every other leg strictly within
    limits, det A of `sign` with leg `leg`'s direction interval (`fold_path_enclosure`), the
    orientation within its limits."""
    fold = np.asarray(fold, dtype=float)
    ends = np.asarray(ends, dtype=float).reshape(-1, 3)
    a = mech.proximal[leg]
    if np.abs(mech.plat.attachment_of(fold[None], leg)[0] - mech.bases[leg]).max() > 1e-12 * (1 + a):
        return np.zeros(len(ends), dtype=bool)

    def enclosure(lo: np.ndarray, hi: np.ndarray, psi_lo: np.ndarray, psi_hi: np.ndarray) -> tuple:
        strict, det = mech.fold_path_enclosure(lo, hi, mode, leg, psi_lo, psi_hi)
        return strict & mech.plat.orientation_status(lo[:, 2], hi[:, 2])[0], det

    scale = 1.0 + np.abs(mech.bases).max() + mech.proximal.sum() + mech.distal.sum()
    attach = mech.plat.attachment_of(ends, leg)
    limits = mech.joint_limits[leg]
    return rr_leg.prove_fold_segments(
        mech.bases[leg], a, mech.distal[leg], mode[leg], limits, attach, fold, ends, sign, enclosure, scale
    )
