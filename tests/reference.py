"""Independent reference computations for the five-bar, written for the tests only.

Nothing here uses the engine's formulas: direct kinematics by intersecting the distal
circles around the elbows (joint-space grid), inverse kinematics by intersecting the
proximal and distal circles (workspace grid), components by scipy.ndimage.label.
A joint whose limits span 2 pi is a circle: its grid has no end point (lo + 2 pi is lo)
and components are glued across the seam, so the joint grid is a torus (or a cylinder).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage


def _circle_meet(c0: np.ndarray, r0: float, c1: np.ndarray, r1: float, side: int) -> tuple[np.ndarray, np.ndarray]:
    """Intersection of circles (c0, r0), (c1, r1) on the `side` (+1 left of c0->c1)."""
    d_vec = c1 - c0
    d = np.linalg.norm(d_vec, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = (r0**2 - r1**2 + d**2) / (2 * d)
        h = np.sqrt(r0**2 - a**2)
        u = d_vec / d[..., None]
    n = np.stack([-u[..., 1], u[..., 0]], -1)
    p = c0 + a[..., None] * u + side * h[..., None] * n
    ok = (d > abs(r0 - r1)) & (d < r0 + r1)
    return p, ok


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def full_turn(lo: float, hi: float) -> bool:
    return bool(hi - lo >= 2 * np.pi - 1e-9)


def joint_axis(lo: float, hi: float, n: int) -> tuple[np.ndarray, bool]:
    """n grid values of one joint, and whether the axis is periodic (a full turn)."""
    if full_turn(lo, hi):
        return lo + 2 * np.pi * np.arange(n) / n, True
    return np.linspace(lo, hi, n), False


def label(mask: np.ndarray, periodic: tuple[bool, ...]) -> tuple[np.ndarray, int]:
    """4-connected components of a 2-D mask, glued across the seam of each periodic axis
    (labels 1..k, 0 outside), by ndimage.label and a small union-find over the seams."""
    lab, k = ndimage.label(mask)
    parent = list(range(k + 1))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for axis, per in enumerate(periodic):
        if not per:
            continue
        a, b = np.take(lab, 0, axis=axis), np.take(lab, -1, axis=axis)
        m = (a > 0) & (b > 0)
        for u, v in set(zip(a[m].tolist(), b[m].tolist(), strict=True)):
            ru, rv = find(u), find(v)
            if ru != rv:
                parent[max(ru, rv)] = min(ru, rv)
    roots = np.asarray([find(x) for x in range(k + 1)])
    uniq, new = np.unique(roots, return_inverse=True)  # root 0 (outside) stays 0
    return new[lab], len(uniq) - 1


@dataclass
class Design:
    bases: np.ndarray
    proximal: np.ndarray
    distal: np.ndarray
    limits: np.ndarray

    @classmethod
    def of(cls, d: dict) -> Design:
        return cls(*(np.asarray(d[k], float) for k in ("bases", "proximal", "distal", "joint_limits")))


def joint_space_classes(design: Design, n: int = 1200) -> dict[tuple[int, tuple[int, int]], int]:
    """Number of components per (det A sign, working mode) on a joint grid (size >= 30 nodes)."""
    (t1, per1), (t2, per2) = joint_axis(*design.limits[0], n), joint_axis(*design.limits[1], n)
    q1, q2 = np.meshgrid(t1, t2, indexing="ij")
    c = design.bases[0] + design.proximal[0] * np.stack([np.cos(q1), np.sin(q1)], -1)
    d = design.bases[1] + design.proximal[1] * np.stack([np.cos(q2), np.sin(q2)], -1)
    out = {}
    for side in (1, -1):
        p, ok = _circle_meet(c, design.distal[0], d, design.distal[1], side)
        det = np.sign(_cross(p - c, p - d))
        s1 = np.sign(_cross(c - design.bases[0], p - c))
        s2 = np.sign(_cross(d - design.bases[1], p - d))
        for w in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            mask = ok & (s1 == w[0]) & (s2 == w[1]) & (det != 0)
            sign = int(np.median(det[mask])) if mask.any() else side
            lab, _k = label(mask, (per1, per2))
            sizes = np.bincount(lab.ravel())[1:]
            out[(sign, w)] = int((sizes >= 30).sum())
    return out


def exact_sign(design: Design, p: np.ndarray, w: tuple[int, int]) -> np.ndarray:
    """Per point (..., 2): det A's sign where working mode w has a configuration within limits, 0
    where it has none."""
    elbows, ok = [], np.ones(p.shape[:-1], bool)
    for j in range(2):
        # elbow on the right of A->P for branch +, as the documented convention says
        e, okj = _circle_meet(design.bases[j], design.proximal[j], p, design.distal[j], -w[j])
        theta = np.arctan2(e[..., 1] - design.bases[j][1], e[..., 0] - design.bases[j][0])
        lo, hi = design.limits[j]
        theta = lo + np.mod(theta - lo, 2 * np.pi)
        ok &= okj & ((theta <= hi) | full_turn(lo, hi))
        elbows.append(e)
    det = np.sign(_cross(p - elbows[0], p - elbows[1]))
    return np.where(ok, det, 0)


def workspace_grid(design: Design, box: tuple[np.ndarray, np.ndarray], step: float) -> dict:
    """Pointwise exact classification on a grid of cell centres, per working mode."""
    xs = np.arange(box[0][0] + step / 2, box[1][0], step)
    ys = np.arange(box[0][1] + step / 2, box[1][1], step)
    px, py = np.meshgrid(xs, ys, indexing="ij")
    p = np.stack([px, py], -1)
    result = {w: exact_sign(design, p, w) for w in ((1, 1), (1, -1), (-1, 1), (-1, -1))}
    return {"x": xs, "y": ys, "step": step, "sign": result}


def workspace_components(grid: dict, min_pixels: int = 30) -> list[dict]:
    """Components (8-connected) per (mode, sign) with their area and one pixel in each."""
    out = []
    for w, sign_map in grid["sign"].items():
        for sign in (1, -1):
            lab, k = ndimage.label(sign_map == sign, structure=np.ones((3, 3)))
            sizes = np.bincount(lab.ravel())
            for c in range(1, k + 1):
                if sizes[c] < min_pixels:
                    continue
                ii, jj = np.nonzero(lab == c)
                pts = np.stack([grid["x"][ii], grid["y"][jj]], -1)
                out.append({"mode": w, "sign": sign, "area": sizes[c] * grid["step"] ** 2, "points": pts})
    return out


def workspace_area(grid: dict) -> float:
    any_mode = np.zeros_like(next(iter(grid["sign"].values())), dtype=bool)
    for m in grid["sign"].values():
        any_mode |= m != 0
    return float(any_mode.sum() * grid["step"] ** 2)


class JointReference:
    """R_j, aspects and the aspect graph computed on a joint-space grid.

    For a fixed det A sign, direct kinematics is one continuous solution over the joint
    domain D (where the distal circles meet), so R_j = (sign, component of D), and
    aspects = components of one (sign, working mode) class. Two aspects are adjacent
    when grid neighbours of one sign fall in classes that differ in one leg.
    """

    def __init__(self, design: Design, n: int = 1500) -> None:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import shortest_path

        self.design, self.n = design, n
        (self.t1, per1), (self.t2, per2) = joint_axis(*design.limits[0], n), joint_axis(*design.limits[1], n)
        self.periodic = (per1, per2)
        q1, q2 = np.meshgrid(self.t1, self.t2, indexing="ij")
        c = design.bases[0] + design.proximal[0] * np.stack([np.cos(q1), np.sin(q1)], -1)
        d = design.bases[1] + design.proximal[1] * np.stack([np.cos(q2), np.sin(q2)], -1)
        _, ok = _circle_meet(c, design.distal[0], d, design.distal[1], 1)
        self.domain, _ = label(ok, self.periodic)
        self.aspect = {}
        next_id = 0
        modes = {}
        for side in (1, -1):
            p, ok = _circle_meet(c, design.distal[0], d, design.distal[1], side)
            s1 = np.sign(_cross(c - design.bases[0], p - c))
            s2 = np.sign(_cross(d - design.bases[1], p - d))
            lab = np.full(ok.shape, -1)
            for w in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                comp, k = label(ok & (s1 == w[0]) & (s2 == w[1]), self.periodic)
                for cc in range(1, k + 1):
                    lab[comp == cc] = next_id
                    modes[next_id] = w
                    next_id += 1
            self.aspect[side] = lab
        self.modes = modes
        rows, cols = [], []
        for lab in self.aspect.values():
            nbrs = [(lab[:-1], lab[1:]), (lab[:, :-1], lab[:, 1:])]
            nbrs += [(lab[-1:], lab[:1])] if per1 else []
            nbrs += [(lab[:, -1:], lab[:, :1])] if per2 else []
            for a, b in nbrs:
                m = (a >= 0) & (b >= 0) & (a != b)
                for u, v in set(zip(a[m].tolist(), b[m].tolist(), strict=True)):
                    if sum(x != y for x, y in zip(modes[u], modes[v], strict=True)) == 1:
                        rows.append(u)
                        cols.append(v)
        g = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(next_id, next_id)).tocsr()
        self.distance = shortest_path(g, directed=False, unweighted=True)

    def _cell(self, axis: int, q: float) -> np.ndarray:
        """The 5 grid indices around joint value q on one axis (wrapping on a full turn)."""
        t = (self.t1, self.t2)[axis]
        if self.periodic[axis]:
            i = int(np.round((q - t[0]) / (t[1] - t[0])))
            return np.mod(np.arange(i - 2, i + 3), self.n)
        i = int(np.clip(np.searchsorted(t, q), 2, self.n - 3))
        return np.arange(i - 2, i + 3)

    def configurations(self, points: np.ndarray) -> list[list[tuple[int, int, int]]]:
        """Per point: (R_j key, aspect id, robust) for every configuration, via own IK."""
        out = [[] for _ in points]
        des = self.design
        for w in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            elbows, ok, qs = [], np.ones(len(points), bool), []
            for j in range(2):
                e, okj = _circle_meet(des.bases[j], des.proximal[j], points, des.distal[j], -w[j])
                th = np.arctan2(e[:, 1] - des.bases[j][1], e[:, 0] - des.bases[j][0])
                lo, hi = des.limits[j]
                th = lo + np.mod(th - lo, 2 * np.pi)
                ok &= okj & ((th <= hi) | full_turn(lo, hi))
                elbows.append(e)
                qs.append(th)
            side = np.sign(_cross(points - elbows[0], points - elbows[1]))
            for i in np.flatnonzero(ok & (side != 0)):
                at = [self._cell(axis, qs[axis][i]) for axis in (0, 1)]
                rows, cols = np.ix_(*at)
                lab = self.aspect[int(side[i])]
                patch = lab[rows, cols]
                dom = self.domain[rows, cols]
                robust = bool((patch == patch[2, 2]).all() and (dom == dom[2, 2]).all() and patch[2, 2] >= 0)
                out[i].append(((int(side[i]), int(dom[2, 2])), int(patch[2, 2]), robust))
        return out
