"""Independent reference for free-aspects of the planar 3-DOF robots (issue 26), for the tests only.

Nothing here comes from `region_engine`. The kinematics are reference3's (its own circle
intersections); the geometry is written here in plain numpy: point-segment, segment-segment
(0 when they cross), segment-circle, segment-polygon and triangle-circle, triangle-polygon
distances (0 when one holds a point of the other, by the even-odd rule), so a configuration is
free when every link (3-RPR: A_i-B_i; 3-RRR: A_i-E_i, E_i-B_i) and the filled platform triangle
B_1 B_2 B_3 keep a distance above `link_radius` from every obstacle, and, with `link_collisions`,
links of different legs a distance above 2 `link_radius` from each other (touching counts).

`free_signs(design, poses)` is reference3.exact_signs with the collisions removed;
`free_grid(design, steps)` a reference3.PoseGrid of them, read by reference3's `workspace_volume`.

Walls: with link collisions the colliding set may be a surface with no volume (a leg sweeping over
another leg's base A_j touches it there, and the crossing wedge beside it gets as thin as one
likes), which face-connectivity of cell centres steps over at any resolution. So
`free_labels(grid)` joins two face neighbours only when no link endpoint crosses another leg's
link between the two centres (its orientation against the link changes sign while its projection
lies on the link, interpolated linearly: touching on the straight path between them), and
`free_components` / `free_regions` are reference3's components / N-regions over those labels.
"""

from __future__ import annotations

import numpy as np
import reference3 as ref
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def point_segment(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points q to segments ab (broadcast over the leading axes)."""
    ab = b - a
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.clip(((q - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    t = np.nan_to_num(t)
    e = a + t[..., None] * ab - q
    return np.sqrt((e * e).sum(-1))


def segment_segment(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Distance between segments ab and cd: 0 when they cross or touch."""
    o1, o2 = _cross(b - a, c - a), _cross(b - a, d - a)
    o3, o4 = _cross(d - c, a - c), _cross(d - c, b - c)
    cross = (o1 * o2 <= 0) & (o3 * o4 <= 0) & ~((o1 == 0) & (o2 == 0))  # collinear: the point distances
    near = np.minimum(
        np.minimum(point_segment(a, c, d), point_segment(b, c, d)),
        np.minimum(point_segment(c, a, b), point_segment(d, a, b)),
    )
    return np.where(cross, 0.0, near)


def in_polygon(q: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """Points q (..., 2) inside the closed polygon (even-odd rule; a boundary point may go either way:
    the callers take the edge distances too)."""
    inside = np.zeros(q.shape[:-1], bool)
    for p0, p1 in zip(verts, np.roll(verts, -1, axis=0), strict=True):
        up = (p0[1] > q[..., 1]) != (p1[1] > q[..., 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x = p0[0] + (q[..., 1] - p0[1]) * (p1[0] - p0[0]) / (p1[1] - p0[1])
        inside ^= up & (q[..., 0] < x)
    return inside


def in_triangle(q: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Points q (k, 2) in the closed triangles b (k, 3, 2)."""
    s = np.stack([_cross(b[:, (i + 1) % 3] - b[:, i], q - b[:, i]) for i in range(3)], -1)
    return (s >= 0).all(-1) | (s <= 0).all(-1)


def segment_circle(a: np.ndarray, b: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    return np.maximum(point_segment(centre, a, b) - radius, 0.0)


def segment_polygon(a: np.ndarray, b: np.ndarray, verts: np.ndarray) -> np.ndarray:
    d = np.full(a.shape[:-1], np.inf)
    for p0, p1 in zip(verts, np.roll(verts, -1, axis=0), strict=True):
        d = np.minimum(d, segment_segment(a, b, p0 + 0 * a, p1 + 0 * a))
    return np.where(in_polygon(a, verts), 0.0, d)


def triangle_circle(b: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    edges = [segment_circle(b[:, i], b[:, (i + 1) % 3], centre, radius) for i in range(3)]
    return np.where(in_triangle(centre + 0 * b[:, 0], b), 0.0, np.minimum.reduce(edges))


def triangle_polygon(b: np.ndarray, verts: np.ndarray) -> np.ndarray:
    edges = [segment_polygon(b[:, i], b[:, (i + 1) % 3], verts) for i in range(3)]
    holds = np.zeros(len(b), bool)
    for v in verts:
        holds |= in_triangle(v + 0 * b[:, 0], b)
    return np.where(holds, 0.0, np.minimum.reduce(edges))


Link = tuple[str, int, np.ndarray, np.ndarray]


def links(design: dict, poses: np.ndarray, mode: str) -> tuple[list[Link], np.ndarray]:
    """[(name, leg, end0, end1)] of every link at the poses in `mode`, and the platform points B (k, 3, 2)."""
    ik = ref.inverse_kinematics(design, poses, mode)
    bases = np.asarray(design["bases"], float)
    b = ik["platform"]
    out = []
    for i in range(3):
        a = bases[i] + 0 * b[:, i]
        if design["kind"] == "3-RPR":
            out.append((f"leg {i + 1}", i, a, b[:, i]))
        else:
            e = ik["elbows"][:, i]
            out += [(f"leg {i + 1} proximal", i, a, e), (f"leg {i + 1} distal", i, e, b[:, i])]
    return out, b


def obstacle_hits(design: dict, poses: np.ndarray, mode: str) -> list[tuple[int, str, np.ndarray]]:
    """[(obstacle, link name, (k,) bool meets)] for every obstacle and link, the platform last."""
    r = float(design.get("link_radius", 0.0))
    segs, b = links(design, poses, mode)
    out = []
    for o, ob in enumerate(design.get("obstacles", [])):
        if ob["type"] == "circle":
            centre, rad = np.asarray(ob["center"], float), float(ob["radius"])
            for name, _, p, q in segs:
                out.append((o, name, segment_circle(p, q, centre, rad) <= r))
            out.append((o, "platform", triangle_circle(b, centre, rad) <= r))
        else:
            verts = np.asarray(ob["points"], float)
            for name, _, p, q in segs:
                out.append((o, name, segment_polygon(p, q, verts) <= r))
            out.append((o, "platform", triangle_polygon(b, verts) <= r))
    return out


def collision_hits(design: dict, poses: np.ndarray, mode: str) -> list[tuple[tuple[str, str], np.ndarray]]:
    """[((link, link), (k,) bool meets)] for the links of different legs (none share a joint)."""
    if not design.get("link_collisions"):
        return []
    r = float(design.get("link_radius", 0.0))
    segs, _ = links(design, poses, mode)
    out = []
    for m, (na, la, a0, a1) in enumerate(segs):
        for nb, lb, b0, b1 in segs[m + 1 :]:
            if la != lb:
                out.append(((na, nb), segment_segment(a0, a1, b0, b1) <= 2 * r))
    return out


def free(design: dict, poses: np.ndarray, mode: str) -> np.ndarray:
    """(k,) the configuration of each pose in `mode` (where the IK has one) is free."""
    poses = np.asarray(poses, float).reshape(-1, 3)
    ok = np.ones(len(poses), bool)
    for _, _, hit in obstacle_hits(design, poses, mode):
        ok &= ~hit
    for _, hit in collision_hits(design, poses, mode):
        ok &= ~hit
    return ok


def free_signs(design: dict, poses: np.ndarray, which: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """reference3.exact_signs with the configurations that are not free set to 0."""
    signs = ref.exact_signs(design, poses, which)
    return {m: np.where(free(design, poses, m), s, 0).astype(np.int8) for m, s in signs.items()}


def free_grid(design: dict, steps: tuple[float, float, float], box: tuple | None = None) -> ref.PoseGrid:
    """A reference3.PoseGrid of free_signs over `box` (default: reference3.default_box)."""
    return ref.pose_grid(design, steps, box, signs=free_signs)


def first_contact(design: dict, path, mode: str, t0: float = 0.0, t1: float = 1.0, tol: float = 1e-12) -> float:
    """The first t in [t0, t1] at which path(t) (poses (k, 3) of ts (k,)) is not free in `mode`, by a
    dense scan (2001 samples) then bisection to `tol` (nan when every sample is free)."""
    ts = np.linspace(t0, t1, 2001)
    bad = ~free(design, path(ts), mode)
    if not bad.any():
        return float("nan")
    j = int(np.argmax(bad))
    if j == 0:
        return float(ts[0])
    lo, hi = float(ts[j - 1]), float(ts[j])
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if free(design, path(np.array([mid])), mode)[0]:
            lo = mid
        else:
            hi = mid
    return hi


# ---------------------------------------------------------------- components cut at walls
def _endpoint_pairs(design: dict, segs: list[Link]) -> list[tuple[int, int, int]]:
    """(link a, link b, end e of b): b of another leg, its end e a point that may sweep over a."""
    if not design.get("link_collisions"):
        return []
    return [(m, n, e) for m, sa in enumerate(segs) for n, sb in enumerate(segs) if sa[1] != sb[1] for e in (2, 3)]


def _crosses(segs_u: list[Link], segs_v: list[Link], pairs: list[tuple[int, int, int]]) -> np.ndarray:
    """(k,) some endpoint crosses a link between the configurations u and v (module docstring)."""
    out = np.zeros(len(segs_u[0][2]), bool)
    for a, b, e in pairs:
        (_, _, p0, p1), q = segs_u[a], segs_u[b][e]
        (_, _, r0, r1), w = segs_v[a], segs_v[b][e]
        o_u, o_v = _cross(p1 - p0, q - p0), _cross(r1 - r0, w - r0)
        with np.errstate(invalid="ignore", divide="ignore"):
            lam_u = ((q - p0) * (p1 - p0)).sum(-1) / ((p1 - p0) ** 2).sum(-1)
            lam_v = ((w - r0) * (r1 - r0)).sum(-1) / ((r1 - r0) ** 2).sum(-1)
            f = np.where(o_u != o_v, o_u / (o_u - o_v), 0.0)
        lam = lam_u + f * (lam_v - lam_u)
        out |= (o_u * o_v <= 0) & (lam >= 0) & (lam <= 1)
    return out


def _take(segs: list[Link], idx: np.ndarray) -> list[Link]:
    return [(name, leg, p[idx], q[idx]) for name, leg, p, q in segs]


def free_labels(grid: ref.PoseGrid) -> tuple[dict[str, np.ndarray], list[dict]]:
    """reference3.component_labels of a free grid, face neighbours joined only where no wall lies
    between them (module docstring), the phi seam wrapped when periodic."""
    design = grid.design
    shape = grid.shape
    ids = np.arange(np.prod(shape)).reshape(shape)
    cent = np.stack(np.meshgrid(*(grid.centres(k) for k in range(3)), indexing="ij"), -1)
    maps, comps = {}, []
    for mode, smap in grid.sign.items():
        segs_all = None
        rows, cols = [], []
        for axis in range(3):
            n = shape[axis]
            wrap = axis == 2 and grid.periodic and n > 1
            src = np.arange(n if wrap else n - 1)
            dst = (src + 1) % n
            a, b = np.take(ids, src, axis=axis).ravel(), np.take(ids, dst, axis=axis).ravel()
            sa, sb = smap.ravel()[a], smap.ravel()[b]
            keep = (sa != 0) & (sa == sb)
            a, b = a[keep], b[keep]
            if len(a) and design.get("link_collisions"):
                flat = cent.reshape(-1, 3)
                if segs_all is None:
                    segs_all = links(design, flat, mode)[0]
                pairs = _endpoint_pairs(design, segs_all)
                cut = _crosses(_take(segs_all, a), _take(segs_all, b), pairs)
                a, b = a[~cut], b[~cut]
            rows.append(a)
            cols.append(b)
        r, c = np.concatenate(rows), np.concatenate(cols)
        n_all = int(np.prod(shape))
        graph = coo_matrix((np.ones(len(r), np.int8), (r, c)), shape=(n_all, n_all))
        _, lab = connected_components(graph, directed=False)
        out = np.zeros(n_all, np.int32)
        flat_sign = smap.ravel()
        for sign in (1, -1):
            cells = np.flatnonzero(flat_sign == sign)
            if len(cells) == 0:
                continue
            _, inv, counts = np.unique(lab[cells], return_inverse=True, return_counts=True)
            first = len(comps) + 1
            out[cells] = first + inv.ravel()
            comps.extend({"id": first + j, "mode": mode, "sign": sign, "cells": int(k),
                          "volume": float(k * grid.cell_volume)} for j, k in enumerate(counts))  # fmt: skip
        maps[mode] = out.reshape(shape)
    return maps, comps


def free_components(grid: ref.PoseGrid, labels=None) -> list[dict]:
    """Components (mode, sign "+"/"-", cells, volume) of `free_labels`, largest first per class."""
    _, comps = labels or free_labels(grid)
    out = [{**c, "sign": "+" if c["sign"] > 0 else "-"} for c in comps]
    return sorted(out, key=lambda c: (c["mode"], c["sign"], -c["cells"]))


def free_regions(grid: ref.PoseGrid, labels=None) -> list[dict]:
    """reference3.n_regions over `free_labels`."""
    return ref.n_regions(grid, labels=labels or free_labels(grid))
