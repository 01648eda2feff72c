"""An independent reference for Clavel's Delta (issue 24): its own kinematics, written from the
issue's conventions only (no engine code), and a uniform grid of cell centres over (x, y, z).

    python tests/reference_delta.py [n ...]     # counts and volumes of the issue's designs

Conventions: z up, base plane z = 0, pose P = (x, y, z); leg i: e_i = (cos g_i, sin g_i, 0),
w_i = (-sin g_i, cos g_i, 0), A_i = R e_i, E_i = A_i + a (cos theta_i e_i - sin theta_i z),
B_i = P + r e_i, |B_i - E_i| = b. Branch sign of leg i: sign(w_i . ((E_i - A_i) x (B_i - E_i)));
det A: the rows B_i - E_i. Valid: every leg reachable (|K| < rho), theta_i within its limits
modulo 2 pi (a 2 pi wide interval is a full turn), det A != 0.

Grid: a cell counts for (mode, sign) when its centre is valid in that mode with that det A sign;
aspects are the components of those cells joined across faces, except across a face whose
centres' segment passes a pose where two or three rods of the mode coincide (`walls`: det A = 0
there); two components of modes that differ in one leg's branch are one R_j where a cell of one
and the same cell or a face neighbour of the other have the same det A sign and joints within
`tau` (next to each other across that leg's serial singularity, where the branches meet), the
neighbour's segment passing no such pose of either mode.

Why the walls: a sign test sees det A = 0 between two centres only where det A changes sign once.
Rods can coincide: B_i - E_i = P - C_i with C_i = E_i - r e_i = (R - r + a cos theta_i) e_i -
a sin theta_i z, and C_i is one point C = (0, 0, -a s sqrt(1 - ((r - R) / a)^2)) for every leg
at theta* (cos theta* = (r - R) / a, s the sign of sin theta*; whatever the base angles), where a
leg closes iff |P - C| = b. On such a sphere, where all three legs of the mode close at theta*
(their branch signs there the mode's), the rods are parallel: rank 1, adj A = 0, det A vanishes
to second order and touches zero without changing sign, so a grid joins across it although every
motion through it crosses a parallel singularity. Where two legs do, two rows of A are equal:
det A = 0 with rank 2 and changes sign across the sphere, but near the rank-1 patches (rods nearly
parallel) its zero set hugs the sphere, and a sliver of the other sign lies between centres of one
sign (at 64^3 the full-turn design's large aspects of the six mixed modes were joined across z = 0
only through such faces). So a face is refused where its segment crosses a sphere at a pose where
two or three legs of the mode close at theta*: det A = 0 there, exactly. Rods of opposite
directions would need points C_i 2b apart, farther than the circles C_i(theta) reach (|C_i| <=
|R - r| + a < b here). Elsewhere det A = 0 has rank 2 and its gradient (d det A = tr(adj A dA),
adj A of rank 1) vanishes only on lower-dimensional sets, so det A changes sign through it and the
sign test sees it unless two zeros fall between neighbouring centres: sampling every face's segment
at 7 inner points (63 within a cell of a sphere) refused 44 more faces at 48^3 and 104 at 64^3
and changed no count, so the reference does not sample.
"""

from __future__ import annotations

import itertools
import math
import sys
from dataclasses import dataclass

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

TWO_PI = 2 * math.pi
MODES = tuple("".join(s) for s in itertools.product("+-", repeat=3))  # +++, ++-, ..., ---
HALF_PI = math.pi / 2

DELTA = {"kind": "delta", "base_radius": 0.2, "platform_radius": 0.05, "proximal": 0.25, "distal": 0.6,
         "joint_limits": [[-HALF_PI, HALF_PI]] * 3,
         "base_angles": [0, 2.0943951023931953, 4.1887902047863905]}  # fmt: skip
DELTA_FULL_TURN = {**DELTA, "joint_limits": [[-math.pi, math.pi]] * 3}


def frames(design: dict) -> tuple[np.ndarray, np.ndarray]:
    """(e_i, w_i): (3, 3) each, leg i's radial direction and its actuated joint's axis."""
    g = np.asarray(design.get("base_angles", [0.0, TWO_PI / 3, 2 * TWO_PI / 3]), float)
    e = np.stack([np.cos(g), np.sin(g), np.zeros(3)], -1)
    w = np.stack([-np.sin(g), np.cos(g), np.zeros(3)], -1)
    return e, w


def leg_solutions(design: dict, p: np.ndarray, leg: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(theta of each root, its branch sign, reachable): theta and sign (n, 2) for the roots
    beta - acos(K/rho) and beta + acos(K/rho), each root's sign computed from its elbow."""
    e, w = frames(design)
    a, b, big_r, r = design["proximal"], design["distal"], design["base_radius"], design["platform_radius"]
    ei, wi = e[leg], w[leg]
    d = p + (r - big_r) * ei  # B_i - A_i
    u, v, h = d @ ei, d @ wi, d[:, 2]
    k = (u * u + v * v + h * h + a * a - b * b) / (2 * a)
    rho = np.hypot(u, h)
    ok = (rho > 0) & (np.abs(k) < rho)
    beta = np.arctan2(-h, u)
    gamma = np.arccos(np.clip(k / np.where(rho > 0, rho, 1.0), -1, 1))
    theta = np.stack([beta - gamma, beta + gamma], -1)
    signs = np.empty_like(theta)
    for j in range(2):
        arm = a * (np.cos(theta[:, j])[:, None] * ei - np.sin(theta[:, j])[:, None] * np.array([0, 0, 1.0]))
        rod = d - arm
        signs[:, j] = np.sign(np.cross(arm, rod) @ wi)
    return theta, signs, ok


def inverse_kinematics(design: dict, p: np.ndarray, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """(theta (n, 3), reachable (n,)) of poses p (n, 3) in this working mode."""
    p = np.atleast_2d(np.asarray(p, float))
    theta = np.zeros((len(p), 3))
    ok = np.ones(len(p), bool)
    for i, s in enumerate(mode):
        want = 1.0 if s == "+" else -1.0
        th, sg, reach = leg_solutions(design, p, i)
        pick = np.where(sg[:, 1] == want, 1, 0)
        theta[:, i] = th[np.arange(len(p)), pick]
        ok &= reach & (sg[np.arange(len(p)), pick] == want)
    return theta, ok


def elbows(design: dict, theta: np.ndarray) -> np.ndarray:
    e, _ = frames(design)
    a, big_r = design["proximal"], design["base_radius"]
    z = np.array([0.0, 0.0, 1.0])
    return np.stack([big_r * e[i] + a * (np.cos(theta[:, i])[:, None] * e[i] - np.sin(theta[:, i])[:, None] * z)
                     for i in range(3)], 1)  # fmt: skip


def det_a(design: dict, p: np.ndarray, theta: np.ndarray) -> np.ndarray:
    e, _ = frames(design)
    b_pts = np.atleast_2d(p)[:, None, :] + design["platform_radius"] * e[None]
    return np.linalg.det(b_pts - elbows(design, theta))


def in_limits(design: dict, theta: np.ndarray) -> np.ndarray:
    ok = np.ones(len(theta), bool)
    for i, (lo, hi) in enumerate(design["joint_limits"]):
        if hi - lo >= TWO_PI - 1e-9:
            continue
        ok &= np.mod(theta[:, i] - lo, TWO_PI) <= hi - lo
    return ok


def exact_sign(design: dict, p: np.ndarray, mode: str) -> np.ndarray:
    """+1 / -1: valid in the mode with that det A sign; 0: not valid."""
    theta, ok = inverse_kinematics(design, p, mode)
    det = det_a(design, p, theta)
    scale = (design["distal"]) ** 3
    return np.where(ok & in_limits(design, theta) & (np.abs(det) > 1e-12 * scale), np.sign(det), 0).astype(np.int8)


def box(design: dict) -> tuple[np.ndarray, np.ndarray]:
    """A box holding every reachable pose: within a + b of each (R - r) e_i, the bounding boxes'
    intersection."""
    e, _ = frames(design)
    reach = design["proximal"] + design["distal"]
    c = (design["base_radius"] - design["platform_radius"]) * e
    return np.maximum.reduce(c - reach), np.minimum.reduce(c + reach)


@dataclass
class Grid:
    design: dict
    lo: np.ndarray
    hi: np.ndarray
    n: int
    sign: dict[str, np.ndarray]  # mode -> (n, n, n) int8
    theta: dict[str, np.ndarray]  # mode -> (n, n, n, 3)
    walls: dict[str, np.ndarray]  # mode -> (3, n, n, n): the face from c to c + e_k has det A = 0

    @property
    def cell_volume(self) -> float:
        return float(np.prod((self.hi - self.lo) / self.n))

    def centres(self) -> np.ndarray:
        axes = [self.lo[k] + (np.arange(self.n) + 0.5) * (self.hi[k] - self.lo[k]) / self.n for k in range(3)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def parallel_spheres(design: dict) -> list[tuple[float, np.ndarray]]:
    """(theta*, C) of each sphere |P - C| = b where rods can coincide (module docstring):
    cos theta* = (r - R) / a, one per sign of sin theta*; none when |r - R| > a."""
    a, big_r, r = design["proximal"], design["base_radius"], design["platform_radius"]
    if abs(big_r - r) + a >= design["distal"]:
        raise NotImplementedError("rods of opposite directions could be parallel: not covered")
    c = (r - big_r) / a
    if abs(c) > 1:
        return []
    out = []
    for s in (1.0, -1.0):
        theta = s * math.acos(c)
        out.append((theta, np.array([0.0, 0.0, -a * math.sin(theta)])))
    return out


def walls(design: dict, p: np.ndarray, q: np.ndarray) -> dict[str, np.ndarray]:
    """Per mode, (n,) bool: the segment p -> q (points (n, 3)) crosses a sphere of
    `parallel_spheres` at a pose where two or three legs of the mode are at theta* (their rods
    both P - C: det A = 0, of rank 1 where all three are). Exact up to rounding: at a pose on the
    sphere each leg closes at theta* (|B_i - E_i| = |P - C| = b), so the mode's leg i is at theta*
    iff leg i's branch sign at theta* is the mode's; a segment crossing no such pose is left
    alone."""
    e, w = frames(design)
    a, b = design["proximal"], design["distal"]
    z = np.array([0.0, 0.0, 1.0])
    cut = {mode: np.zeros(len(p), bool) for mode in MODES}
    d = q - p
    for theta, c in parallel_spheres(design):
        # |p + t d - c|^2 = b^2: t^2 |d|^2 + 2 t d.(p - c) + |p - c|^2 - b^2 = 0, roots in [0, 1]
        pc = p - c
        qa, qb, qc = (d * d).sum(1), 2 * (d * pc).sum(1), (pc * pc).sum(1) - b * b
        disc = qb * qb - 4 * qa * qc
        for root in (-1.0, 1.0):
            t = (-qb + root * np.sqrt(np.maximum(disc, 0))) / (2 * np.where(qa > 0, qa, 1.0))
            hit = np.flatnonzero((disc >= 0) & (qa > 0) & (t >= 0) & (t <= 1))
            if not len(hit):
                continue
            rod = p[hit] + t[hit, None] * d[hit] - c
            signs = np.stack([np.sign(np.cross(a * (math.cos(theta) * e[i] - math.sin(theta) * z), rod) @ w[i])
                              for i in range(3)], -1)  # fmt: skip
            for mode in MODES:
                want = np.array([1.0 if s == "+" else -1.0 for s in mode])
                cut[mode][hit[(signs == want).sum(1) >= 2]] = True
    return cut


def grid(design: dict, n: int) -> Grid:
    lo, hi = box(design)
    g = Grid(design, lo, hi, n, {}, {}, {})
    p = g.centres()
    for mode in MODES:
        theta, ok = inverse_kinematics(design, p, mode)
        det = det_a(design, p, theta)
        valid = ok & in_limits(design, theta) & (np.abs(det) > 0)
        g.sign[mode] = np.where(valid, np.sign(det), 0).astype(np.int8).reshape(n, n, n)
        g.theta[mode] = theta.reshape(n, n, n, 3)
    step = (hi - lo) / n
    g.walls = {mode: np.zeros((3, n, n, n), bool) for mode in MODES}
    for k in range(3):  # the face between centre c and c + step_k e_k, stored at c
        cut = walls(design, p, p + step[k] * np.eye(3)[k])
        for mode in MODES:
            g.walls[mode][k] = cut[mode].reshape(n, n, n)
    return g


def face_components(mask: np.ndarray, cut: np.ndarray) -> tuple[np.ndarray, int]:
    """ndimage.label's face components of `mask`, without the faces `cut` (3, n, n, n) marks
    (a face between index c and c + e_k stored at c)."""
    ids = np.full(mask.shape, -1, np.int64)
    ids[mask] = np.arange(int(mask.sum()))
    rows, cols = [], []
    for k in range(3):
        src = tuple(slice(0, -1) if j == k else slice(None) for j in range(3))
        dst = tuple(slice(1, None) if j == k else slice(None) for j in range(3))
        join = mask[src] & mask[dst] & ~cut[k][src]
        rows.append(ids[src][join])
        cols.append(ids[dst][join])
    m = int(mask.sum())
    rows_a, cols_a = np.concatenate(rows), np.concatenate(cols)
    graph = sparse.coo_matrix((np.ones(len(rows_a)), (rows_a, cols_a)), shape=(m, m))
    k, lab = csgraph.connected_components(graph, directed=False)
    out = np.zeros(mask.shape, np.int64)
    out[mask] = lab + 1
    return out, k


def components(g: Grid) -> tuple[dict[str, np.ndarray], list[dict]]:
    """Per mode a label map (0: none; ids from 1 across modes) and the components: mode, sign,
    cells, volume, a cell centre deep inside it."""
    maps, comps = {}, []
    for mode in MODES:
        lab_all = np.zeros((g.n,) * 3, np.int64)
        for s in (1, -1):
            mask = g.sign[mode] == s
            lab, k = face_components(mask, g.walls[mode])
            depth = ndimage.distance_transform_cdt(np.pad(mask, 1), metric="taxicab")[1:-1, 1:-1, 1:-1]
            for j in range(1, k + 1):
                cells = lab == j
                ident = len(comps) + 1
                lab_all[cells] = ident
                deep = np.unravel_index(np.argmax(np.where(cells, depth, -1)), cells.shape)
                pose = g.lo + (np.asarray(deep) + 0.5) * (g.hi - g.lo) / g.n
                comps.append({"id": ident, "mode": mode, "sign": "+" if s > 0 else "-", "cells": int(cells.sum()),
                              "volume": float(cells.sum() * g.cell_volume), "pose": pose.tolist()})  # fmt: skip
        maps[mode] = lab_all
    return maps, comps


def n_regions(g: Grid, maps: dict[str, np.ndarray], comps: list[dict], tau: float = 0.5) -> list[dict]:
    """R_j on the grid (joins across one leg's serial singularity, see the module docstring):
    each {sign, members, volume of the union of the members' cells}, largest first."""
    parent = list(range(len(comps) + 1))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    offsets = [(0, 0, 0), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
    shape = (g.n,) * 3
    for w, v in itertools.combinations(MODES, 2):
        if sum(a != b for a, b in zip(w, v, strict=True)) != 1:
            continue
        for o in offsets:
            src = tuple(slice(max(0, -d), n - max(0, d)) for d, n in zip(o, shape, strict=True))
            dst = tuple(slice(max(0, d), n - max(0, -d)) for d, n in zip(o, shape, strict=True))
            a, b = maps[w][src], maps[v][dst]
            hit = (a > 0) & (b > 0) & (g.sign[w][src] == g.sign[v][dst])
            if any(o):  # the face between the two cells, stored at the lower one
                k = int(np.flatnonzero(o)[0])
                face = src if o[k] > 0 else dst
                hit &= ~(g.walls[w][k][face] | g.walls[v][k][face])
            if not hit.any():
                continue
            diff = np.abs(np.mod(g.theta[w][src][hit] - g.theta[v][dst][hit] + np.pi, TWO_PI) - np.pi).max(-1)
            for x, y in set(zip(a[hit][diff < tau].tolist(), b[hit][diff < tau].tolist(), strict=True)):
                parent[find(x)] = find(y)
    groups: dict[int, list[int]] = {}
    for c in comps:
        groups.setdefault(find(c["id"]), []).append(c["id"])
    out = []
    for members in groups.values():
        mask = np.zeros(shape, bool)
        for mode in MODES:
            mask |= np.isin(maps[mode], members)
        out.append({"sign": comps[members[0] - 1]["sign"], "members": members,
                    "volume": float(mask.sum() * g.cell_volume)})  # fmt: skip
    return sorted(out, key=lambda r: -r["volume"])


def workspace_volume(g: Grid) -> float:
    return float(np.logical_or.reduce([g.sign[m] != 0 for m in MODES]).sum() * g.cell_volume)


def significant(items: list[dict], total: float, fraction: float = 0.005) -> list[dict]:
    return [c for c in items if c["volume"] > fraction * total]


def report(name: str, design: dict, n: int) -> None:
    g = grid(design, n)
    maps, comps = components(g)
    total = workspace_volume(g)
    regions = n_regions(g, maps, comps)
    aspects = significant(comps, total)
    print(f"{name} n={n}: workspace {total:.6f}, aspects > 0.5%: {len(aspects)} of {len(comps)}, "
          f"N-regions > 0.5%: {len(significant(regions, total))} of {len(regions)}")  # fmt: skip
    for r in significant(regions, total):
        print(f"  N {r['sign']} volume {r['volume']:.6f} members {len(r['members'])}")


if __name__ == "__main__":
    for n in [int(a) for a in sys.argv[1:]] or [64, 96]:
        report("delta", DELTA, n)
        report("delta full turn", DELTA_FULL_TURN, n)
