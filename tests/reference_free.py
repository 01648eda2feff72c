"""Independent reference for free-aspects (issue 12), written for the tests only.

A fine workspace grid per working mode: inverse kinematics by intersecting circles (as
in reference.py), exact tests of every configuration written here with plain numpy
(segment-disk distance, segment crossings, the angle at P by atan2), components of the
free, non-singular pixels of one (mode, det A sign) by scipy.ndimage.label, and
N-regions as components of the graph of free-aspects meeting across a leg's serial
singularity (pixels of both sheets with the same sign next to each other at the
singular circle).
"""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
from scipy import ndimage

MODES = ((1, 1), (1, -1), (-1, 1), (-1, -1))


def _meet(c0: np.ndarray, r0: float, c1: np.ndarray, r1: float, side: int) -> tuple[np.ndarray, np.ndarray]:
    d_vec = c1 - c0
    d = np.linalg.norm(d_vec, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = (r0**2 - r1**2 + d**2) / (2 * d)
        h = np.sqrt(np.maximum(r0**2 - a**2, 0))
        u = d_vec / d[..., None]
    n = np.stack([-u[..., 1], u[..., 0]], -1)
    return c0 + a[..., None] * u + side * h[..., None] * n, (d > abs(r0 - r1)) & (d < r0 + r1)


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _seg_point_dist(a: np.ndarray, b: np.ndarray, q: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((q - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1)
    return np.linalg.norm(a + t[..., None] * ab - q, axis=-1)


def _segments_meet(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, gap: float) -> np.ndarray:
    """Segments ab and cd come within `gap` of each other (touching counts)."""
    o1, o2 = _cross(b - a, c - a), _cross(b - a, d - a)
    o3, o4 = _cross(d - c, a - c), _cross(d - c, b - c)
    crossing = (o1 * o2 <= 0) & (o3 * o4 <= 0)
    near = np.minimum.reduce(
        [_seg_point_dist(c, d, a), _seg_point_dist(c, d, b), _seg_point_dist(a, b, c), _seg_point_dist(a, b, d)]
    )
    return crossing | (near <= gap)


def free_grid(design: dict, box: tuple, step: float) -> dict:
    """Per mode: det A sign of the free configuration at each pixel centre (0: none)."""
    xs = np.arange(box[0][0] + step / 2, box[1][0], step)
    ys = np.arange(box[0][1] + step / 2, box[1][1], step)
    px, py = np.meshgrid(xs, ys, indexing="ij")
    p = np.stack([px, py], -1)
    return {"x": xs, "y": ys, "step": step, "sign": {w: free_sign(design, p, w)[0] for w in MODES}, "design": design}


def free_sign(design: dict, p: np.ndarray, w: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """At points p (..., 2) in mode w: det A sign of the configuration if it exists within
    joint limits and is free (else 0), and which obstacle it meets first (-1 none)."""
    bases = np.asarray(design["bases"], float)
    prox, dist = np.asarray(design["proximal"], float), np.asarray(design["distal"], float)
    limits = np.asarray(design["joint_limits"], float)
    r = float(design.get("link_radius", 0.0))
    shape = p.shape[:-1]
    p = p.reshape(-1, 2)
    ok = np.ones(len(p), bool)
    elbows = []
    for j in range(2):
        e, okj = _meet(bases[j], prox[j], p, dist[j], -w[j])
        theta = np.arctan2(e[..., 1] - bases[j][1], e[..., 0] - bases[j][0])
        theta = limits[j][0] + np.mod(theta - limits[j][0], 2 * np.pi)
        ok &= okj & (theta <= limits[j][1])
        elbows.append(e)
    hit = np.full(len(p), -1)
    u, v = p - elbows[0], p - elbows[1]
    if design.get("passive_limits") is not None:
        lo, hi = design["passive_limits"]
        ang = np.arctan2(_cross(u, v), (u * v).sum(-1))
        ok &= (ang >= lo) & (ang <= hi)
    # the link tests only where a configuration is still free
    for o, ob in enumerate(design.get("obstacles", [])):
        if ob["type"] != "circle":
            raise NotImplementedError("the reference handles circle obstacles")
        i = np.flatnonzero(ok)
        q, c, d = p[i], elbows[0][i], elbows[1][i]
        for a, b in ((bases[0] + 0 * q, c), (c, q), (bases[1] + 0 * q, d), (d, q)):
            meets = _seg_point_dist(a, b, np.asarray(ob["center"], float)) <= ob["radius"] + r
            hit[i[meets & (hit[i] < 0)]] = o
            ok[i[meets]] = False
    if design.get("link_collisions"):
        i = np.flatnonzero(ok)
        q, c, d = p[i], elbows[0][i], elbows[1][i]
        links = [(bases[0] + 0 * q, c), (c, q), (bases[1] + 0 * q, d), (d, q)]
        for m, k in ((0, 2), (0, 3), (1, 2)):  # different legs, no shared joint
            ok[i[_segments_meet(*links[m], *links[k], 2 * r)]] = False
    sign = np.where(ok, np.sign(_cross(u, v)), 0).astype(np.int8)
    return sign.reshape(shape), hit.reshape(shape)


def free_aspects(grid: dict, min_area: float = 0.01) -> list[dict]:
    """Components per (mode, sign) (8-connected) of at least min_area, with label maps."""
    out = []
    for w, m in grid["sign"].items():
        for sign in (1, -1):
            lab, k = ndimage.label(m == sign, structure=np.ones((3, 3)))
            sizes = np.bincount(lab.ravel())
            for c in range(1, k + 1):
                area = sizes[c] * grid["step"] ** 2
                if area >= min_area:
                    out.append({"mode": w, "sign": sign, "area": area, "mask": lab == c})
    return out


def n_regions(grid: dict, aspects: list[dict], band: float = 3.0) -> list[set[int]]:
    """Aspects joined across a serial singularity: same sign, modes differing in leg j,
    pixels of both within `band` pixels of leg j's singular circles and 8-neighbours."""
    d = grid["design"]
    bases = np.asarray(d["bases"], float)
    prox, dist = np.asarray(d["proximal"], float), np.asarray(d["distal"], float)
    px, py = np.meshgrid(grid["x"], grid["y"], indexing="ij")
    g = nx.Graph()
    g.add_nodes_from(range(len(aspects)))
    grown = [ndimage.binary_dilation(a["mask"], structure=np.ones((3, 3))) for a in aspects]
    for j in range(2):
        rr = np.hypot(px - bases[j][0], py - bases[j][1])
        near = np.minimum(np.abs(rr - (prox[j] + dist[j])), np.abs(rr - abs(prox[j] - dist[j]))) < band * grid["step"]
        for i, k in itertools.combinations(range(len(aspects)), 2):
            a, b = aspects[i], aspects[k]
            flip = tuple(-s if n == j else s for n, s in enumerate(a["mode"]))
            if a["sign"] != b["sign"] or b["mode"] != flip:
                continue
            if (grown[i] & b["mask"] & near).any():
                g.add_edge(i, k)
    return [set(c) for c in nx.connected_components(g)]


def config_free(design: dict, point: np.ndarray, joints: np.ndarray) -> bool:
    """One configuration (platform point, actuated joints) meets no obstacle, no other leg's
    link, and its angle at P is within the passive limits."""
    bases = np.asarray(design["bases"], float)
    prox = np.asarray(design["proximal"], float)
    p = np.asarray(point, float)
    e = [bases[j] + prox[j] * np.array([np.cos(joints[j]), np.sin(joints[j])]) for j in range(2)]
    return bool(free_links(design, p[None], e[0][None], e[1][None])[0])


def free_links(design: dict, p: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Platform points p with elbows c, d (k, 2): free of obstacles, collisions, passive limits."""
    bases = np.asarray(design["bases"], float)
    r = float(design.get("link_radius", 0.0))
    links = [(bases[0] + 0 * p, c), (c, p), (bases[1] + 0 * p, d), (d, p)]
    ok = np.ones(len(p), bool)
    for ob in design.get("obstacles", []):
        for a, b in links:
            ok &= _seg_point_dist(a, b, np.asarray(ob["center"], float)) > ob["radius"] + r
    if design.get("link_collisions"):
        for m, k in ((0, 2), (0, 3), (1, 2)):
            ok &= ~_segments_meet(*links[m], *links[k], 2 * r)
    if design.get("passive_limits") is not None:
        u, v = p - c, p - d
        ang = np.arctan2(_cross(u, v), (u * v).sum(-1))
        ok &= (ang >= design["passive_limits"][0]) & (ang <= design["passive_limits"][1])
    return ok
