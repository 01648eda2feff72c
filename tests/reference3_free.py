"""Independent reference for free-aspects of the planar 3-DOF robots (issue 26), for the tests only.

Nothing here comes from `region_engine`. The kinematics are reference3's (its own circle
intersections); the geometry is written here in plain numpy: point-segment, segment-segment
(0 when they cross), segment-circle, segment-polygon and triangle-circle, triangle-polygon
distances (0 when one holds a point of the other, by the even-odd rule), so a configuration is
free when every link (3-RPR: A_i-B_i; 3-RRR: A_i-E_i, E_i-B_i) and the filled platform triangle
B_1 B_2 B_3 keep a distance above `link_radius` from every obstacle, and, with `link_collisions`,
links of different legs a distance above 2 `link_radius` from each other (touching counts).

`free_signs(design, poses)` is reference3.exact_signs with the collisions removed;
`free_grid(design, steps)` a reference3.PoseGrid of them, so reference3's `components`,
`n_regions`, `workspace_volume` read it as they read the plain grid.
"""

from __future__ import annotations

import numpy as np
import reference3 as ref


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
