"""Independent reference for the planar 3-DOF manipulators (3-RPR, 3-RRR), written for the tests only.

Nothing here comes from `region_engine`: own inverse kinematics (circle intersections in plain
numpy), own det A, a uniform grid of cell centres over (x, y, phi) per working mode, and
components with `scipy.ndimage.label` using FACE connectivity (6 neighbours: cells that share a
face, as the engine's tree does), merged across the phi seam with a union-find when the
orientation is periodic. Conventions are those of issue 11:

- B_i = O + R(phi) c_i with O = (x, y); cross product u x v = u_x v_y - u_y v_x.
- 3-RRR branch sign of leg i = sign((E_i - A_i) x (B_i - E_i)); working mode = three signs, leg 1
  first, ordered `+++, ++-, +-+, +--, -++, -+-, --+, ---`; the 3-RPR has one mode, `""`.
- det A rows [u_ix, u_iy, (B_i - O) x u_i], u_i = B_i - E_i (3-RRR) or B_i - A_i (3-RPR).
- A joint (or orientation) interval of width 2 pi is no limit; angles are compared modulo 2 pi.

API: `pose_grid(design, steps, box=None)` -> `PoseGrid` (int8 sign maps per mode);
`components(grid)` -> list of {mode, sign, cells, volume, seam, pose}; `workspace_volume(grid)`;
`significant(comps, total, fraction)`; `exact_sign` / `exact_signs` / `exact_valid` for sampled
poses; `exact_path` to check a disputed grid join; `inverse_kinematics`, `det_a`; designs
`INNOCENTI_3RPR`, `RRR_SYMMETRIC`, `RRR_LIMITED` (also in `DESIGNS3`). Run
`python tests/reference3.py <design> --n 128 256` for the figures the engine is compared against.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

TWO_PI = 2 * np.pi
FULL_TURN_TOL = 1e-9
MODES_3RRR = ("+++", "++-", "+-+", "+--", "-++", "-+-", "--+", "---")
# 6-connectivity: two cells are neighbours when they share a face (not an edge or a corner).
FACE = ndimage.generate_binary_structure(3, 1)
# |det A| with unit u_i (same sign as det A) must exceed this times the platform size.
DET_TOL = 1e-9

INNOCENTI_3RPR = {
    "kind": "3-RPR",
    "bases": [[0.0, 0.0], [15.91, 0.0], [0.0, 10.0]],
    "platform": [[0.0, 0.0], [17.04, 0.0], [13.2364, 16.0967]],
    "leg_limits": [[10.0, 32.0], [10.0, 32.0], [10.0, 32.0]],
}


def _ring(radius: float, angles_deg: tuple[float, ...]) -> list[list[float]]:
    return [[radius * np.cos(np.radians(a)), radius * np.sin(np.radians(a))] for a in angles_deg]


# A symmetric 3-RRR (bases on a circle of radius 10, platform triangle of circumradius 3, a = 7,
# b = 5, full-turn actuated joints). Rationale: with a != b each leg has both serial singularities
# (stretched r = 12 and folded r = 2) inside its reach annulus, with no joint limit to exclude
# them, so all eight working modes meet along real serial singularities; the platform is small
# against the base, so every mode has a large workspace and det A changes sign inside it (the
# platform's lines u_i become concurrent), giving several aspects per mode.
RRR_SYMMETRIC = {
    "kind": "3-RRR",
    "bases": _ring(10.0, (90.0, 210.0, 330.0)),
    "platform": _ring(3.0, (90.0, 210.0, 330.0)),
    "proximal": [7.0, 7.0, 7.0],
    "distal": [5.0, 5.0, 5.0],
    "joint_limits": [[-np.pi, np.pi]] * 3,
}

# An asymmetric 3-RRR with joint limits and a limited orientation. Rationale: unequal legs
# (leg 3 has a = b, so it folds through B_3 = A_3 where it turns freely: the soundness case of
# issue 11), actuated joints limited to less than a full turn (limits cut the sheets; some serial
# singularities fall outside them, others inside), and orientation in [-1.5, 1.5] rad (a
# non-periodic phi axis, the other branch of the seam logic). Joint limits and platform are one
# random perturbation of a hand-made design, kept because its counts were the same at 64^3, 96^3,
# 128^3 and 192^3 (31 components over 1% of the workspace). A HARD CASE, not a clean one: at
# 256^3 two of them (mode ---, sign -) join through a neck about two cells (0.1) thin near leg 2's
# folded singularity (|B_2 - A_2| ~ 0.51, |a - b| = 0.5); `exact_path` confirms the join, so the
# true count is at most 30 and coarse grids (and cells that must be certified whole) see 31.
# Asymmetric designs with limits tried here all had such necks; RRR_SYMMETRIC has none.
RRR_LIMITED = {
    "kind": "3-RRR",
    "bases": [[0.0, 0.0], [12.0, 0.0], [5.0, 10.0]],
    "platform": [[-1.739, -0.692], [2.628, -1.204], [0.215, 2.269]],
    "proximal": [6.0, 5.5, 5.0],
    "distal": [4.5, 5.0, 5.0],
    "joint_limits": [[-0.963, 4.295], [1.324, 4.727], [-3.038, 0.451]],
    "orientation_limits": [-1.5, 1.5],
}


# The two held-out designs of issue 23: equilateral bases (side 10) and platform (side 4), every
# leg with a = b = 5, so each leg folds through B_i = A_i (where it turns freely) besides
# stretching at r_i = 10; phi periodic. Full-turn actuated joints, or each limited to half a turn.
RRR_FOLDING = {
    "kind": "3-RRR",
    "bases": [[0.0, 0.0], [10.0, 0.0], [5.0, 8.660254037844386]],
    "platform": [[0.0, 0.0], [4.0, 0.0], [2.0, 3.4641016151377544]],
    "proximal": [5.0, 5.0, 5.0],
    "distal": [5.0, 5.0, 5.0],
    "joint_limits": [[-np.pi, np.pi]] * 3,
}
RRR_FOLDING_LIMITED = {
    **RRR_FOLDING,
    "joint_limits": [[-np.pi / 2, np.pi / 2], [0.0, np.pi], [np.pi / 2, 3 * np.pi / 2]],
}


DESIGNS3 = {
    "innocenti": INNOCENTI_3RPR,
    "rrr-symmetric": RRR_SYMMETRIC,
    "rrr-limited": RRR_LIMITED,
    "rrr-folding": RRR_FOLDING,
    "rrr-folding-limited": RRR_FOLDING_LIMITED,
}

# ---------------------------------------------------------------- kinematics


def modes(design: dict) -> tuple[str, ...]:
    """Working modes of a design, in the contract's order."""
    return ("",) if design["kind"] == "3-RPR" else MODES_3RRR


def _full_turn(lo: float, hi: float) -> bool:
    return hi - lo >= TWO_PI - FULL_TURN_TOL


def in_angle_interval(angle: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """angle in [lo, hi] modulo 2 pi; an interval of width 2 pi (or more) holds every angle."""
    if _full_turn(lo, hi):
        return np.ones(np.shape(angle), bool)
    return lo + np.mod(angle - lo, TWO_PI) <= hi


def orientation_interval(design: dict) -> tuple[float, float]:
    lim = design.get("orientation_limits")
    return (-np.pi, np.pi) if lim is None else (float(lim[0]), float(lim[1]))


def orientation_periodic(design: dict) -> bool:
    return _full_turn(*orientation_interval(design))


def platform_points(design: dict, poses: np.ndarray) -> np.ndarray:
    """B_i = O + R(phi) c_i, shape (N, 3, 2)."""
    poses = np.asarray(poses, float).reshape(-1, 3)
    c = np.asarray(design["platform"], float)
    cos, sin = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    bx = poses[:, 0, None] + cos * c[:, 0] - sin * c[:, 1]
    by = poses[:, 1, None] + sin * c[:, 0] + cos * c[:, 1]
    return np.stack([bx, by], -1)


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def elbow(base: np.ndarray, a: float, b_pt: np.ndarray, b: float, s: int) -> tuple[np.ndarray, np.ndarray]:
    """Elbow E with |E - A| = a, |B - E| = b and sign((E - A) x (B - E)) = s.

    Writing E = A + m u + t n (u = (B - A)/d, n its left normal), (E - A) x (B - E) = -t d, so the
    branch sign s takes t = -s h. `ok` says the leg reaches strictly (|a - b| < d < a + b).
    """
    d_vec = b_pt - base
    d = np.hypot(d_vec[..., 0], d_vec[..., 1])
    ok = (d > abs(a - b)) & (d < a + b)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = (a * a - b * b + d * d) / (2 * d)
        h = np.sqrt(np.maximum(a * a - m * m, 0.0))
        u = d_vec / d[..., None]
    n = np.stack([-u[..., 1], u[..., 0]], -1)
    e = base + m[..., None] * u - s * h[..., None] * n
    return e, ok


def _mode_signs(mode: str) -> list[int]:
    return [1 if ch == "+" else -1 for ch in mode]


def inverse_kinematics(design: dict, poses: np.ndarray, mode: str) -> dict:
    """Per pose and leg: joints, reach, joint limits, B_i, elbows (3-RRR), u_i.

    Joints: rho_i (3-RPR) or theta_i = angle of E_i - A_i (3-RRR), in (-pi, pi].
    """
    b_pts = platform_points(design, poses)
    bases = np.asarray(design["bases"], float)
    n = len(b_pts)
    joints = np.zeros((n, 3))
    reach = np.zeros((n, 3), bool)
    limits = np.zeros((n, 3), bool)
    u = np.zeros((n, 3, 2))
    elbows = None
    if design["kind"] == "3-RPR":
        for i, (lo, hi) in enumerate(design["leg_limits"]):
            u[:, i] = b_pts[:, i] - bases[i]
            joints[:, i] = np.hypot(u[:, i, 0], u[:, i, 1])
            reach[:, i] = joints[:, i] > 0
            limits[:, i] = (joints[:, i] >= lo) & (joints[:, i] <= hi)
    else:
        elbows = np.zeros((n, 3, 2))
        for i, s in enumerate(_mode_signs(mode)):
            e, ok = elbow(bases[i], design["proximal"][i], b_pts[:, i], design["distal"][i], s)
            elbows[:, i] = e
            u[:, i] = b_pts[:, i] - e
            joints[:, i] = np.arctan2(e[:, 1] - bases[i][1], e[:, 0] - bases[i][0])
            reach[:, i] = ok
            limits[:, i] = ok & in_angle_interval(joints[:, i], *design["joint_limits"][i])
    return {"joints": joints, "reach": reach, "in_limits": limits, "platform": b_pts, "elbows": elbows, "u": u}


def _det_rows(b_pts: np.ndarray, origin: np.ndarray, u: np.ndarray) -> np.ndarray:
    """det of the 3x3 matrix with rows [u_ix, u_iy, (B_i - O) x u_i]."""
    w = _cross(b_pts - origin[:, None, :], u)
    r = np.concatenate([u, w[..., None]], -1)  # (N, 3, 3)
    return np.einsum("ni,ni->n", r[:, 0], np.cross(r[:, 1], r[:, 2]))


def det_a(design: dict, poses: np.ndarray, mode: str, unit: bool = False) -> np.ndarray:
    """det A as the contract defines it; `unit=True` uses u_i / |u_i| (same sign, scale-free)."""
    poses = np.asarray(poses, float).reshape(-1, 3)
    ik = inverse_kinematics(design, poses, mode)
    u = ik["u"]
    if unit:
        with np.errstate(invalid="ignore", divide="ignore"):
            u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    return _det_rows(ik["platform"], poses[:, :2], u)


def _det_tol(design: dict) -> float:
    return DET_TOL * max(1.0, float(np.abs(np.asarray(design["platform"], float)).max()))


def _leg_row(design: dict, poses: np.ndarray, b_pts: np.ndarray, i: int, s: int) -> tuple[np.ndarray, np.ndarray]:
    """Leg i on branch s: ok (reaches strictly, joint within limits) and its det A row with u_i / |u_i|."""
    base = np.asarray(design["bases"], float)[i]
    b = b_pts[:, i]
    if design["kind"] == "3-RPR":
        u = b - base
        rho = np.hypot(u[:, 0], u[:, 1])
        lo, hi = design["leg_limits"][i]
        ok = (rho > 0) & (rho >= lo) & (rho <= hi)
    else:
        e, ok = elbow(base, design["proximal"][i], b, design["distal"][i], s)
        ok &= in_angle_interval(np.arctan2(e[:, 1] - base[1], e[:, 0] - base[0]), *design["joint_limits"][i])
        u = b - e
    with np.errstate(invalid="ignore", divide="ignore"):
        u = u / np.hypot(u[:, 0], u[:, 1])[:, None]
    w = _cross(b - poses[:, :2], u)
    return ok, np.concatenate([u, w[:, None]], -1)


def exact_signs(design: dict, poses: np.ndarray, which: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """Per working mode (default: all): +1 / -1 (det A sign) where the pose is valid, 0 where not.

    Valid: every leg reaches strictly, joints within limits, phi within the orientation limits,
    |det A| (with unit u_i, same sign) above a tiny tolerance. Each leg branch is solved once.
    """
    poses = np.asarray(poses, float).reshape(-1, 3)
    b_pts = platform_points(design, poses)
    phi_ok = in_angle_interval(poses[:, 2], *orientation_interval(design))
    tol = _det_tol(design)
    rows: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
    out = {}
    for mode in which or modes(design):
        ok, r = phi_ok.copy(), []
        for i, s in enumerate(_mode_signs(mode) or [0, 0, 0]):
            if (i, s) not in rows:
                rows[i, s] = _leg_row(design, poses, b_pts, i, s)
            ok &= rows[i, s][0]
            r.append(rows[i, s][1])
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = (x.T for x in r)
        det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
        ok &= np.abs(det) > tol
        out[mode] = np.where(ok, np.sign(det), 0).astype(np.int8)
    return out


def exact_sign(design: dict, poses: np.ndarray, mode: str) -> np.ndarray:
    """Per pose: +1 / -1 (det A sign) where the pose is valid in `mode`, 0 where it is not."""
    return exact_signs(design, poses, (mode,))[mode]


def exact_valid(design: dict, poses: np.ndarray, mode: str, sign: int | str | None = None) -> np.ndarray:
    """Is each pose valid in `mode` (and, if `sign` is given, of that det A sign)?"""
    s = exact_sign(design, poses, mode)
    if sign is None:
        return s != 0
    want = {"+": 1, "-": -1}.get(sign, sign) if isinstance(sign, str) else int(sign)
    return s == want


# ---------------------------------------------------------------- grid


def default_box(design: dict) -> tuple[np.ndarray, np.ndarray]:
    """A box (x, y, phi) holding the workspace: O lies within R_i of A_i for every leg."""
    bases = np.asarray(design["bases"], float)
    c = np.hypot(*np.asarray(design["platform"], float).T)
    if design["kind"] == "3-RPR":
        reach = np.array([hi for _, hi in design["leg_limits"]], float)
    else:
        reach = np.asarray(design["proximal"], float) + np.asarray(design["distal"], float)
    r = reach + c
    lo_xy = (bases - r[:, None]).max(0)
    hi_xy = (bases + r[:, None]).min(0)
    lo_phi, hi_phi = orientation_interval(design)
    return np.array([*lo_xy, lo_phi]), np.array([*hi_xy, hi_phi])


@dataclass
class PoseGrid:
    """Sign maps (int8, shape (nx, ny, nphi): +1, -1, 0 = invalid) of cell centres, per mode."""

    design: dict
    lo: np.ndarray
    hi: np.ndarray
    steps: np.ndarray
    periodic: bool
    sign: dict[str, np.ndarray]
    seconds: float

    @property
    def shape(self) -> tuple[int, int, int]:
        return next(iter(self.sign.values())).shape

    @property
    def cell_volume(self) -> float:
        return float(np.prod(self.steps))

    def centres(self, axis: int) -> np.ndarray:
        return self.lo[axis] + (np.arange(self.shape[axis]) + 0.5) * self.steps[axis]

    def pose(self, index: tuple[int, int, int]) -> list[float]:
        return [float(self.centres(k)[index[k]]) for k in range(3)]


def pose_grid(
    design: dict,
    steps: tuple[float, float, float],
    box: tuple[np.ndarray, np.ndarray] | None = None,
    chunk: int = 1_000_000,
    which: tuple[str, ...] | None = None,
    signs=None,
) -> PoseGrid:
    """Classify the cell centres of a uniform grid over `box` (default: `default_box`).

    Each axis gets round(width / step) cells, so the cells tile the box exactly (the actual steps
    are in the result). The phi seam is periodic when the design's orientation is and the box
    spans a full turn. Work is chunked over phi slices (about `chunk` poses at a time), so
    10^7 poses fit in memory. `which` restricts the working modes (default: all); `signs` replaces
    `exact_signs` (same call and answer shape: reference3_free.free_signs).
    """
    t0 = time.perf_counter()
    lo, hi = (np.asarray(b, float) for b in (box or default_box(design)))
    n = np.maximum(1, np.round((hi - lo) / np.asarray(steps, float))).astype(int)
    step = (hi - lo) / n
    periodic = orientation_periodic(design) and _full_turn(lo[2], hi[2])
    if periodic and hi[2] - lo[2] > TWO_PI + FULL_TURN_TOL:
        raise ValueError("box: a periodic phi axis spans at most one turn (poses would be counted twice)")
    xs, ys, ps = (lo[k] + (np.arange(n[k]) + 0.5) * step[k] for k in range(3))
    out = {m: np.zeros(tuple(n), np.int8) for m in which or modes(design)}
    per = max(1, chunk // (n[0] * n[1]))
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    for k0 in range(0, n[2], per):
        ph = ps[k0 : k0 + per]
        poses = np.stack(
            [
                np.repeat(gx[..., None], len(ph), -1),
                np.repeat(gy[..., None], len(ph), -1),
                np.broadcast_to(ph, gx.shape + ph.shape),
            ],
            -1,
        ).reshape(-1, 3)
        for m, sgn in (signs or exact_signs)(design, poses, tuple(out)).items():
            out[m][:, :, k0 : k0 + per] = sgn.reshape(n[0], n[1], len(ph))
    return PoseGrid(design, lo, hi, step, periodic, out, time.perf_counter() - t0)


def _union_find(n: int, pairs: np.ndarray) -> np.ndarray:
    """Root of each of n labels after joining the given pairs (the smallest label is the root)."""
    parent = np.arange(n)

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in pairs.tolist():
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    return np.array([find(i) for i in range(n)])


def components(grid: PoseGrid, samples: bool = True) -> list[dict]:
    """Components per (mode, det A sign), face-connected, merged across a periodic phi seam.

    Each: mode, sign ("+"/"-"), cells, volume (cells x cell volume, units^2 x rad), seam (does it
    cross the phi seam), pose (a cell centre deep inside it, by the taxicab distance transform in
    grid units, or None when samples=False). Largest first within a (mode, sign).
    """
    out = []
    for mode, smap in grid.sign.items():
        for sign in (1, -1):
            mask = smap == sign
            lab, k = ndimage.label(mask, structure=FACE)
            if k == 0:
                continue
            seam_roots: set[int] = set()
            if grid.periodic and smap.shape[2] > 1:
                a, b = lab[:, :, 0], lab[:, :, -1]
                touch = (a > 0) & (b > 0)
                pairs = np.unique(np.stack([a[touch], b[touch]], -1), axis=0)
                root = _union_find(k + 1, pairs)
                seam_roots = set(root[pairs[:, 0]].tolist())
            else:
                root = np.arange(k + 1)
            counts = np.bincount(lab.ravel(), minlength=k + 1)
            cells = np.bincount(root, weights=counts, minlength=k + 1)
            roots = np.unique(root[1:]).tolist()
            deep = _deepest(lab, root, _depth(mask, grid.periodic)) if samples else {}
            comps = []
            for r in roots:
                pose = grid.pose(np.unravel_index(deep[r], smap.shape)) if samples else None
                comps.append(
                    {
                        "mode": mode,
                        "sign": "+" if sign > 0 else "-",
                        "cells": int(cells[r]),
                        "volume": float(cells[r] * grid.cell_volume),
                        "seam": r in seam_roots,
                        "pose": pose,
                    }
                )
            out.extend(sorted(comps, key=lambda c: -c["cells"]))
    return out


def _deepest(lab: np.ndarray, root: np.ndarray, depth: np.ndarray) -> dict[int, int]:
    """Flat index of a deepest cell of each merged component (keyed by its root label)."""
    nz = np.flatnonzero(lab)
    r = root[lab.ravel()[nz]]
    order = np.lexsort((depth.ravel()[nz], r))  # by root, then by depth (ascending)
    last = np.r_[np.flatnonzero(np.diff(r[order])), len(order) - 1]
    return dict(zip(r[order][last].tolist(), nz[order][last].tolist(), strict=True))


def _depth(mask: np.ndarray, periodic: bool) -> np.ndarray:
    """Taxicab distance (in cells) to the nearest cell outside `mask`, beyond the box included,
    with the phi axis wrapped when periodic (so a pose near the seam is not counted as deep)."""
    w = min(mask.shape[2], 16) if periodic else 1
    padded = np.pad(mask, ((1, 1), (1, 1), (0, 0)))
    padded = np.pad(padded, ((0, 0), (0, 0), (w, w)), mode="wrap" if periodic else "constant")
    return ndimage.distance_transform_cdt(padded, metric="taxicab")[1:-1, 1:-1, w:-w]


def exact_path(grid: PoseGrid, mode: str, a: list[float], b: list[float], samples: int = 200) -> bool | None:
    """Does a grid join of poses a and b hold up along a path, by dense exact sampling?

    Takes one shortest face-path of grid cells from a's cell to b's cell within the cells of a's
    sign, and evaluates `exact_sign` at `samples` points on every segment between consecutive
    centres (across the seam the short way when periodic). True: the whole sampled path stays in
    the set (the grid's join is real, e.g. a thin neck; sampling, not a proof); False: this path
    leaves the set somewhere (a join across a gap thinner than a cell, or a path cutting a
    corner); None: the cells are not face-connected in the grid. For checking a disputed join
    (a BFS over the grid), not for whole grids.
    """
    smap = grid.sign[mode]
    ia, ib = (
        tuple(np.clip(((np.asarray(p) - grid.lo) / grid.steps).astype(int), 0, np.array(smap.shape) - 1))
        for p in (a, b)
    )
    sign = smap[ia]
    if sign == 0 or smap[ib] != sign:
        return None
    mask = smap == sign
    dist = np.full(mask.shape, -1, np.int32)
    dist[ia] = 0
    front = np.zeros(mask.shape, bool)
    front[ia] = True
    step = 0
    wrap = grid.periodic
    while dist[ib] < 0 and front.any():
        step += 1
        grown = ndimage.binary_dilation(front, structure=FACE)
        if wrap:
            grown[:, :, 0] |= front[:, :, -1]
            grown[:, :, -1] |= front[:, :, 0]
        front = grown & mask & (dist < 0)
        dist[front] = step
    if dist[ib] < 0:
        return None
    shape, path, cur = np.array(mask.shape), [np.array(ib)], np.array(ib)
    offsets = np.vstack([np.eye(3, dtype=int), -np.eye(3, dtype=int)])
    while dist[tuple(cur)] > 0:
        for o in offsets:
            nb = cur + o
            if wrap:
                nb[2] %= shape[2]
            if (nb >= 0).all() and (nb < shape).all() and dist[tuple(nb)] == dist[tuple(cur)] - 1:
                cur = nb
                path.append(cur)
                break
    poses = np.array([grid.pose(tuple(c)) for c in path[::-1]])
    t = np.linspace(0.0, 1.0, samples)[:, None]
    for p, q in itertools.pairwise(poses):
        q = q.copy()
        if wrap and abs(q[2] - p[2]) > np.pi:
            q[2] += TWO_PI if q[2] < p[2] else -TWO_PI
        if (exact_sign(grid.design, p + (q - p) * t, mode) != sign).any():
            return False
    return True


def component_labels(grid: PoseGrid) -> tuple[dict[str, np.ndarray], list[dict]]:
    """Per mode an int32 map of component ids (0: invalid; ids unique over modes and signs),
    components face-connected and merged across a periodic seam as in `components`; and the
    components by id - 1: {id, mode, sign (+1 / -1), cells, volume}."""
    maps, comps = {}, []
    for mode, smap in grid.sign.items():
        out = np.zeros(smap.shape, np.int32)
        for sign in (1, -1):
            lab, k = ndimage.label(smap == sign, structure=FACE)
            if k == 0:
                continue
            root = np.arange(k + 1)
            if grid.periodic and smap.shape[2] > 1:
                a, b = lab[:, :, 0], lab[:, :, -1]
                touch = (a > 0) & (b > 0)
                root = _union_find(k + 1, np.unique(np.stack([a[touch], b[touch]], -1), axis=0))
            roots, ids = np.unique(root[1:], return_inverse=True)
            first = len(comps) + 1
            renum = np.concatenate([[0], first + ids.ravel()]).astype(np.int32)
            out = np.where(lab > 0, renum[lab], out)
            counts = np.bincount(renum[lab].ravel(), minlength=first + len(roots))[first:]
            comps.extend(
                {"id": first + j, "mode": mode, "sign": sign, "cells": int(c), "volume": float(c * grid.cell_volume)}
                for j, c in enumerate(counts)
            )
        maps[mode] = out
    return maps, comps


def _leg_angles(design: dict, poses: np.ndarray, leg: int, s: int) -> np.ndarray:
    """theta of leg `leg` on branch s at the poses (NaN where it does not reach)."""
    base = np.asarray(design["bases"], float)[leg]
    e, ok = elbow(base, design["proximal"][leg], platform_points(design, poses)[:, leg], design["distal"][leg], s)
    return np.where(ok, np.arctan2(e[:, 1] - base[1], e[:, 0] - base[0]), np.nan)


def n_regions(grid: PoseGrid, tau: float = 0.5, chunk: int = 1_000_000, labels=None) -> list[dict]:
    """N-regions on the grid: components (`component_labels`) of working modes w and v that differ
    in one leg's branch are one R_j when a cell of one and the same cell or a face neighbour of the
    other are valid with the same det A sign and their joints differ by less than `tau` rad in
    every leg (modulo 2 pi): the two configurations are next to each other in joint space, across
    that leg's serial singularity (a stretched or folded leg, or a leg with a = b passing B_i
    through A_i). Each: {sign, members (component ids), volume (of the union of their cells)},
    largest first. The 3-RPR has one mode: its N-regions are its components. `labels`: (maps,
    comps) as component_labels gives them, to use instead (reference3_free's, cut at walls)."""
    maps, comps = labels or component_labels(grid)
    design = grid.design
    modes_ = tuple(grid.sign)
    parent = np.arange(len(comps) + 1)
    nx_, ny_, nphi = grid.shape
    per = max(1, chunk // (nx_ * ny_))
    gx, gy = np.meshgrid(grid.centres(0), grid.centres(1), indexing="ij")
    pairs = [(w, v, i) for w in modes_ for v in modes_ for i in range(3)
             if w < v and sum(a != b for a, b in zip(w, v, strict=True)) == 1 and w[i] != v[i]]  # fmt: skip
    offsets = [(0, 0, 0), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
    found = set()
    for k0 in range(0, nphi if pairs else 0, per):
        k1 = min(nphi, k0 + per)
        ks = np.arange(k0 - 1, k1 + 1)  # one slice either side for the phi neighbours
        inside = (ks >= 0) & (ks < nphi)
        if grid.periodic:
            ks, inside = ks % nphi, np.ones(len(ks), bool)
        ks = np.clip(ks, 0, nphi - 1)
        ph = grid.centres(2)[ks]
        poses = np.stack([np.repeat(gx[..., None], len(ks), -1), np.repeat(gy[..., None], len(ks), -1),
                          np.broadcast_to(ph, gx.shape + ph.shape)], -1).reshape(-1, 3)  # fmt: skip
        shape = (nx_, ny_, len(ks))
        angle = {(i, s): _leg_angles(design, poses, i, s).reshape(shape) for i in range(3) for s in (1, -1)}
        lab = {m: np.where(inside, maps[m][:, :, ks], 0) for m in modes_}
        sgn = {m: grid.sign[m][:, :, ks] for m in modes_}
        for w, v, _ in pairs:
            tw = np.stack([angle[i, s] for i, s in enumerate(_mode_signs(w))], -1)
            tv = np.stack([angle[i, s] for i, s in enumerate(_mode_signs(v))], -1)
            for o in offsets:
                src = tuple(slice(max(0, -d), n - max(0, d)) for d, n in zip(o, shape, strict=True))
                dst = tuple(slice(max(0, d), n - max(0, -d)) for d, n in zip(o, shape, strict=True))
                a, b = lab[w][src], lab[v][dst]
                hit = (a > 0) & (b > 0) & (sgn[w][src] == sgn[v][dst])
                if not hit.any():
                    continue
                diff = np.abs(np.mod(tw[src][hit] - tv[dst][hit] + np.pi, TWO_PI) - np.pi).max(axis=-1)
                close = diff < tau
                found.update(zip(a[hit][close].tolist(), b[hit][close].tolist(), strict=True))
    found |= _fold_joins(grid, maps, tau)
    if found:
        parent = _union_find(len(comps) + 1, np.array(sorted(found)))
    groups: dict[int, list[int]] = {}
    for c in comps:
        groups.setdefault(int(parent[c["id"]]), []).append(c["id"])
    out = []
    for members in groups.values():
        upper = sum(comps[m - 1]["volume"] for m in members)
        out.append({"sign": comps[members[0] - 1]["sign"], "members": members, "volume_bound": upper})
    total = workspace_volume(grid)
    for r in out:  # the union's volume, for regions that may matter (0.1% of the workspace)
        if r["volume_bound"] < 1e-3 * total:
            r["volume"] = r["volume_bound"]
            continue
        mask = np.zeros(grid.shape, bool)
        for m in modes_:
            mask |= np.isin(maps[m], r["members"])
        r["volume"] = float(mask.sum() * grid.cell_volume)
    return sorted(out, key=lambda r: -r["volume"])


def _fold_joins(grid: PoseGrid, maps: dict[str, np.ndarray], tau: float, turns: int = 1440) -> set[tuple[int, int]]:
    """Joins through a folded leg (a_i = b_i): at a pose with B_i = A_i the leg turns freely
    (theta_i any value, the platform still), so on one phi slice's fold pose X_f every arc of
    theta_i (sampled `turns` per turn) within limits, the other legs valid in their branches,
    det A of one strict sign, is one connected set of configurations. Each arc joins the
    components it leads to: near X_f a configuration of branch s_i with theta_i = t lies at
    B_i = A_i + rho e(t + s_i pi / 2) (the elbow triangle is right-angled at the fold), so the
    cell at X_f + rho e(t + s_i pi / 2), rho three cells, joins when it is valid with that sign
    and its own theta_i is within tau of t."""
    design = grid.design
    if design["kind"] != "3-RRR":
        return set()
    bases = np.asarray(design["bases"], float)
    c = np.asarray(design["platform"], float)
    a_len, b_len = np.asarray(design["proximal"], float), np.asarray(design["distal"], float)
    phis = grid.centres(2)
    rho = 3 * float(np.hypot(*grid.steps[:2]))
    t = -np.pi + (np.arange(turns) + 0.5) * TWO_PI / turns
    phi_ok = in_angle_interval(phis, *orientation_interval(design))
    found: set[tuple[int, int]] = set()
    for i in range(3):
        if abs(a_len[i] - b_len[i]) > 1e-12 * a_len[i]:
            continue
        cos, sin = np.cos(phis), np.sin(phis)
        rc = np.stack([cos * c[i, 0] - sin * c[i, 1], sin * c[i, 0] + cos * c[i, 1]], -1)  # R(phi) c_i
        fold = np.concatenate([bases[i] - rc, phis[:, None]], -1)  # (nphi, 3): B_i = A_i
        others = [j for j in range(3) if j != i]
        rows_i = np.stack([-a_len[i] * np.cos(t), -a_len[i] * np.sin(t)], -1)  # u_i = A_i - E_i, (turns, 2)
        in_lim = in_angle_interval(t, *design["joint_limits"][i])
        for signs in itertools.product((1, -1), repeat=2):
            rows, ok = [], phi_ok.copy()
            for j, s in zip(others, signs, strict=True):
                okj, row = _leg_row(design, fold, platform_points(design, fold), j, s)
                ok &= okj
                rows.append(row)
            w_i = rc[:, None, 0] * rows_i[None, :, 1] - rc[:, None, 1] * rows_i[None, :, 0]  # (B_i - O) x u_i
            r_i = np.concatenate([np.broadcast_to(rows_i, (len(phis), turns, 2)), w_i[..., None]], -1)
            r_j, r_l = (np.broadcast_to(r[:, None, :], r_i.shape) for r in rows)
            m = np.zeros((*r_i.shape[:2], 3, 3))
            m[..., i, :], m[..., others[0], :], m[..., others[1], :] = r_i, r_j, r_l
            det = np.linalg.det(m)
            sign = np.where(ok[:, None] & in_lim[None] & (np.abs(det) > _det_tol(design)), np.sign(det), 0)
            for k in np.flatnonzero(ok):
                _arc_joins(grid, maps, design, fold[k], sign[k], t, i, others, signs, rho, tau, found)
    return found


def _arc_joins(grid, maps, design, pose, sign, t, i, others, signs, rho, tau, found) -> None:
    """The joins of one fold pose's arcs (`_fold_joins`), added to `found` as label pairs."""
    run = np.concatenate([[True], (sign[1:] != sign[:-1])])
    arc = np.cumsum(run) - 1
    if sign[0] != 0 and sign[-1] == sign[0] and _full_turn(*design["joint_limits"][i]):
        arc[arc == arc[-1]] = 0  # the turn closes: first and last runs are one arc
    hits: dict[int, set[int]] = {}
    for s_i in (1, -1):
        delta = t + s_i * np.pi / 2
        pts = np.stack([pose[0] + rho * np.cos(delta), pose[1] + rho * np.sin(delta), np.full(len(t), pose[2])], -1)
        idx = np.floor((pts - grid.lo) / grid.steps).astype(int)
        inside = np.all((idx >= 0) & (idx < np.array(grid.shape)), axis=1) & (sign != 0)
        mode = ["+" if s > 0 else "-" for s in signs]
        mode.insert(i, "+" if s_i > 0 else "-")
        mode = "".join(mode)
        keep = np.flatnonzero(inside)
        keep = keep[grid.sign[mode][tuple(idx[keep].T)] == sign[keep]]
        if len(keep) == 0:
            continue
        cells = tuple(idx[keep].T)
        centre = np.stack([grid.centres(d)[cells[d]] for d in range(3)], -1)
        theta = _leg_angles(design, centre, i, s_i)
        close = np.abs(np.mod(theta - t[keep] + np.pi, TWO_PI) - np.pi) < tau
        for a_id, lab in zip(arc[keep][close].tolist(), maps[mode][cells][close].tolist(), strict=True):
            hits.setdefault(a_id, set()).add(lab)
    for labels in hits.values():
        first, *rest = sorted(labels)
        found.update((first, other) for other in rest)


def workspace_volume(grid: PoseGrid) -> float:
    """Volume (units^2 x rad) of the poses valid in some working mode."""
    any_mode = np.zeros(grid.shape, bool)
    for m in grid.sign.values():
        any_mode |= m != 0
    return float(any_mode.sum() * grid.cell_volume)


def significant(comps: list[dict], total: float, fraction: float = 0.01) -> list[dict]:
    """The components whose volume is at least `fraction` of `total` (the workspace volume)."""
    return [c for c in comps if c["volume"] >= fraction * total]


def count_by_class(comps: list[dict]) -> dict[tuple[str, str], int]:
    out: dict[tuple[str, str], int] = {}
    for c in comps:
        out[c["mode"], c["sign"]] = out.get((c["mode"], c["sign"]), 0) + 1
    return out


# ---------------------------------------------------------------- figures for the report


def report(name: str, design: dict, n: int, fraction: float = 0.01) -> None:
    """Print counts and volumes of a grid with n cells per axis."""
    lo, hi = default_box(design)
    g = pose_grid(design, tuple((hi - lo) / n))
    t0 = time.perf_counter()
    comps = components(g)
    t_lab = time.perf_counter() - t0
    total = workspace_volume(g)
    big = significant(comps, total, fraction)
    print(
        f"{name}: grid {g.shape} = {np.prod(g.shape):.3g} poses, steps {np.round(g.steps, 5).tolist()}, "
        f"periodic {g.periodic}; classify {g.seconds:.1f} s, label {t_lab:.1f} s"
    )
    print(f"  workspace volume {total:.4g}; components {len(comps)}, of them {len(big)} over {fraction:.0%}")
    for c in big:
        print(
            f"  mode {c['mode'] or '-'!s:>4} sign {c['sign']} cells {c['cells']:>9} volume {c['volume']:10.4g} "
            f"({c['volume'] / total:6.2%}) seam {c['seam']!s:5} pose {np.round(c['pose'], 3).tolist()}"
        )


def main() -> None:
    import argparse

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("design", choices=sorted(DESIGNS3))
    p.add_argument("--n", type=int, nargs="+", default=[128, 256], help="cells per axis (one grid each)")
    p.add_argument("--fraction", type=float, default=0.01)
    a = p.parse_args()
    for n in a.n:
        report(a.design, DESIGNS3[a.design], n, a.fraction)


if __name__ == "__main__":
    main()
