"""Free configurations (issue 12): obstacles, link-link collisions and passive joint limits.

Generic over mechanisms. A mechanism names its links once (`LinkLayout`: each link a
segment between two of its joint points) and supplies, per cell and working mode,
boxes enclosing those joint points and intervals enclosing its passive angles over
every configuration of the cell (`LinkBoxes`, from the optional interface method
`link_boxes`). From them each constraint gets a certified status over the cell:

- free (ALL): the convex hull of a link's endpoint boxes lies in a capsule around the
  segment of the box centres (radius: the larger half-diagonal); that capsule, grown by
  the link radius, keeps a positive distance from the obstacle / the other link;
- violated (NONE): a box of the link's points at one parameter t, (1 - t) B_0 + t B_1,
  lies within the link radius of the obstacle; or two links cross for every
  configuration (interval orientation determinants of strict, opposite signs);
- a passive angle interval inside its limits (ALL), outside them (NONE), modulo 2 pi.

A layout may also name filled triangles (a planar platform B_1 B_2 B_3, grown by the link
radius), checked against obstacles only: a triangle meets an obstacle when one of its edges (a
capsule) does, or the obstacle lies inside it. Over a cell the triangle's pose moves
continuously, so when every edge is proven free the winding number of its boundary about a point
q of the obstacle cannot change over the cell: inside or outside is decided once, at the box
centres (deforming a configuration's vertices straight to the centres keeps every edge in its
capsule, off the obstacle). Proven violated: an edge is, or q lies inside that way, or strictly
inside for every configuration (interval orientations of one strict sign).

Configurations are exact when the boxes are points: the same tests then decide one
configuration, and "not proven free" counts as a collision (touching counts).
Constraint indices: obstacle o and link l -> o * n_links + l (segments, then triangles), then
link pairs, then passive angles; `explain` turns one into the answer's reason.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import shapely

from .intervals import interval_in_limits
from .mechanism import ALL, NONE, PARTIAL, CellEnclosure

OBSTACLE, LINK_COLLISION, PASSIVE_LIMIT = "obstacle", "link-collision", "passive-limit"
GAP = 1e-10  # a distance below this (workspace units) is not proven positive: rounding margin
T_SAMPLES = np.linspace(0.0, 1.0, 9)  # parameters tried for a polygon's "violated" test


@dataclass(frozen=True)
class LinkLayout:
    """The links of a mechanism: link i joins joint points ends[i]; legs[i] is its leg; filled
    triangles (vertices: joint points), after the links, checked against obstacles only."""

    names: tuple[str, ...]
    ends: tuple[tuple[int, int], ...]
    legs: tuple[int, ...]
    passive: tuple[str, ...] = ()  # names of the passive angles limited by `passive_limits`
    triangles: tuple[tuple[int, int, int], ...] = ()
    triangle_names: tuple[str, ...] = ()

    @property
    def all_names(self) -> tuple[str, ...]:
        """Links, then triangles: what obstacle constraints are indexed by."""
        return self.names + self.triangle_names

    @property
    def edges(self) -> tuple[tuple[int, int], ...]:
        """The links' ends, then the three edges of each triangle."""
        return self.ends + tuple((t[a], t[(a + 1) % 3]) for t in self.triangles for a in range(3))


@dataclass(frozen=True)
class LinkBoxes:
    """Enclosures over k cells: joint points in [lo, hi] ((k, points, 2)), passive angles
    in [passive_lo, passive_hi] ((k, angles), radians, unwrapped)."""

    lo: np.ndarray
    hi: np.ndarray
    passive_lo: np.ndarray
    passive_hi: np.ndarray


@dataclass(frozen=True)
class Circle:
    center: tuple[float, float]
    radius: float

    def shape(self) -> Any:
        return shapely.Point(self.center).buffer(self.radius, quad_segs=64)


@dataclass(frozen=True)
class Polygon:
    points: tuple[tuple[float, float], ...]

    def shape(self) -> Any:
        return shapely.Polygon(self.points)


Obstacle = Circle | Polygon


def _interval_mul(a_lo, a_hi, b_lo, b_hi):  # arrays
    p, q, r, s = a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi
    return np.minimum(np.minimum(p, q), np.minimum(r, s)), np.maximum(np.maximum(p, q), np.maximum(r, s))


def _orientation(p_lo, p_hi, q_lo, q_hi, x_lo, x_hi):  # arrays (k, 2)
    """Interval of (q - p) x (x - p) over the boxes, padded."""
    u_lo, u_hi = q_lo - p_hi, q_hi - p_lo
    v_lo, v_hi = x_lo - p_hi, x_hi - p_lo
    a = _interval_mul(u_lo[:, 0], u_hi[:, 0], v_lo[:, 1], v_hi[:, 1])
    b = _interval_mul(u_lo[:, 1], u_hi[:, 1], v_lo[:, 0], v_hi[:, 0])
    lo, hi = a[0] - b[1], a[1] - b[0]
    pad = 1e-12 * (1.0 + np.abs(lo) + np.abs(hi))
    return lo - pad, hi + pad


def _point_segment(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from q to segment ab, and the parameter t of the closest point (arrays (k, 2))."""
    d = b - a
    dd = (d * d).sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(dd > 0, ((q - a) * d).sum(axis=-1) / np.where(dd > 0, dd, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    e = a + t[..., None] * d - q
    return np.hypot(e[..., 0], e[..., 1]), t


def _closest_params(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Parameters s, t in [0, 1] of (nearly) the closest points of segments p0p1 and q0q1 (k, 2):
    any pair is a valid witness for `_capsules_meet`, the closest the most decisive."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, b = (d1 * d1).sum(-1), (d2 * d2).sum(-1), (d1 * d2).sum(-1)
    c, f = (d1 * r).sum(-1), (d2 * r).sum(-1)
    den = a * e - b * b
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.clip(np.where(den > 1e-300, (b * f - c * e) / den, 0.0), 0.0, 1.0)
        t = np.clip(np.where(e > 0, (b * s + f) / e, 0.0), 0.0, 1.0)
        s = np.clip(np.where(a > 0, (b * t - c) / a, 0.0), 0.0, 1.0)
    return np.nan_to_num(s), np.nan_to_num(t)


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _polygon_distance(a0: np.ndarray, a1: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """Distance from segments a0a1 (k, 2) to a closed simple polygon (0 when they meet)."""
    d = np.full(len(a0), np.inf)
    inside = np.zeros(len(a0), dtype=bool)
    for e0, e1 in zip(verts, np.roll(verts, -1, axis=0), strict=True):
        d = np.minimum(d, _segment_segment(a0, a1, e0, e1))
        # even-odd rule for a0: does the edge cross the horizontal ray to its right?
        up = (e0[1] > a0[:, 1]) != (e1[1] > a0[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x = e0[0] + (a0[:, 1] - e0[1]) * (e1[0] - e0[0]) / (e1[1] - e0[1])
        inside ^= up & (a0[:, 0] < x)
    return np.where(inside, 0.0, d)


def _polygon_params(a0: np.ndarray, a1: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """(k, j) parameters t along segments a0a1 where a box of the link's points may lie deepest in the
    polygon (NaN: none): T_SAMPLES, the projections of its vertices, and the midpoints between
    consecutive crossings of its edges (any t is a valid witness; these are the likely ones)."""
    d = a1 - a0
    dd = np.maximum((d * d).sum(-1), 1e-300)
    proj = np.clip(((verts[None] - a0[:, None]) * d[:, None]).sum(-1) / dd[:, None], 0.0, 1.0)  # (k, n)
    e0, e1 = verts, np.roll(verts, -1, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        den = _cross(d[:, None], (e1 - e0)[None])  # (k, n)
        t = _cross((e0[None] - a0[:, None]), (e1 - e0)[None]) / den
        u = _cross((e0[None] - a0[:, None]), d[:, None]) / den
    cross = np.where((t >= 0) & (t <= 1) & (u >= 0) & (u <= 1), t, np.nan)
    cross = np.sort(np.concatenate([np.zeros((len(a0), 1)), cross, np.ones((len(a0), 1))], axis=1), axis=1)
    mids = 0.5 * (cross[:, 1:] + cross[:, :-1])  # NaN beyond the last crossing (sorted last)
    fixed = np.broadcast_to(T_SAMPLES, (len(a0), len(T_SAMPLES)))
    return np.concatenate([mids, proj, fixed], axis=1)


def _box_near_triangles(c: np.ndarray, h: np.ndarray, tris: np.ndarray, r: float) -> np.ndarray:
    """Boxes (centre c, half sizes h; (k, 2)) lying within one triangle grown by r (tris (m, 3, 2),
    counter-clockwise): that grown triangle is convex, so it holds the box when it holds its four
    corners, each strictly inside the triangle or nearer than r to it (margins GAP)."""
    signs = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)
    corners = (c[:, None, :] + signs[None] * h[:, None, :])[:, :, None, :]  # (k, 4, 1, 2)
    p, q = tris, np.roll(tris, -1, axis=1)  # edges (m, 3, 2)
    inside = np.ones((len(c), 4, len(tris)), dtype=bool)
    near = np.full((len(c), 4, len(tris)), np.inf)
    for e in range(3):
        side = _cross(q[:, e] - p[:, e], corners - p[:, e])  # (k, 4, m)
        inside &= side > GAP * (1.0 + np.abs(q[:, e] - p[:, e]).sum(axis=-1))
        if r > 0:
            near = np.minimum(near, _point_segment(corners, p[:, e], q[:, e])[0])
    ok = inside | (near < r - GAP)
    return ok.all(axis=1).any(axis=1)


def _segment_segment(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """Distance between segments a0a1 and b0b1 (0 when they cross)."""
    d = np.minimum.reduce(
        [_point_segment(a0, b0, b1)[0], _point_segment(a1, b0, b1)[0],
         _point_segment(b0, a0, a1)[0], _point_segment(b1, a0, a1)[0]]
    )  # fmt: skip
    o1, o2 = _cross(a1 - a0, b0 - a0), _cross(a1 - a0, b1 - a0)
    o3, o4 = _cross(b1 - b0, a0 - b0), _cross(b1 - b0, a1 - b0)
    cross = (o1 * o2 < 0) & (o3 * o4 < 0)
    return np.where(cross, 0.0, d)


class _Links:
    """The links' endpoint boxes over k cells: bounding boxes of all links, and on demand the
    centre segment, the half sizes and the capsule radius (larger half-diagonal) of some."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, e0: np.ndarray, e1: np.ndarray) -> None:
        self.lo, self.hi, self.e0, self.e1 = lo, hi, e0, e1
        self.b_lo = np.minimum(lo[:, e0], lo[:, e1])
        self.b_hi = np.maximum(hi[:, e0], hi[:, e1])

    def at(self, rows: np.ndarray, links: np.ndarray) -> tuple[np.ndarray, ...]:
        p, q = self.e0[links], self.e1[links]
        lo0, hi0, lo1, hi1 = self.lo[rows, p], self.hi[rows, p], self.lo[rows, q], self.hi[rows, q]
        h0, h1 = 0.5 * (hi0 - lo0), 0.5 * (hi1 - lo1)
        rho = np.maximum(np.hypot(h0[:, 0], h0[:, 1]), np.hypot(h1[:, 0], h1[:, 1])) + GAP
        return 0.5 * (lo0 + hi0), 0.5 * (lo1 + hi1), h0, h1, rho


class Constraints:
    """The constraints of one design over one mechanism's links (immutable)."""

    def __init__(
        self,
        layout: LinkLayout,
        obstacles: tuple[Obstacle, ...] = (),
        link_radius: float = 0.0,
        link_collisions: bool = False,
        passive_limits: np.ndarray | None = None,
    ) -> None:
        self.layout = layout
        self.obstacles = tuple(obstacles)
        self.link_radius = float(link_radius)
        self.link_collisions = bool(link_collisions)
        self.passive_limits = None if passive_limits is None else np.asarray(passive_limits, float).reshape(-1, 2)
        n = len(layout.all_names)
        self.pairs: tuple[tuple[int, int], ...] = ()
        if link_collisions:  # links of different legs that share no joint point
            m = len(layout.names)  # triangles are not checked against links
            self.pairs = tuple(
                (a, b)
                for a in range(m)
                for b in range(a + 1, m)
                if layout.legs[a] != layout.legs[b] and not set(layout.ends[a]) & set(layout.ends[b])
            )
        # polygons: vertices, and the triangles (counter-clockwise) of a triangulation (the
        # "violated" test grows each by the link radius: convex, so a box's corners decide)
        self._polygons: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for o, obst in enumerate(self.obstacles):
            if isinstance(obst, Polygon):
                tris = np.asarray(
                    [np.asarray(shapely.geometry.polygon.orient(t, 1.0).exterior.coords)[:3]
                     for t in shapely.constrained_delaunay_triangles(obst.shape()).geoms]
                )  # fmt: skip
                self._polygons[o] = (np.asarray(obst.points, float), tris)
        n_passive = 0 if self.passive_limits is None else len(self.passive_limits)
        self.count = len(self.obstacles) * n + len(self.pairs) + n_passive

    @property
    def active(self) -> bool:
        return self.count > 0

    # ------------------------------------------------------------------ statuses
    def status(self, boxes: LinkBoxes) -> np.ndarray:
        """(k, constraints) ALL (proven satisfied), NONE (proven violated) or PARTIAL."""
        lo, hi = boxes.lo, boxes.hi
        k = len(lo)
        ends = np.asarray(self.layout.edges)
        e0, e1 = ends[:, 0], ends[:, 1]
        geo = _Links(lo, hi, e0, e1)
        cols = []
        r = self.link_radius
        n_seg = len(self.layout.names)
        for o, obst in enumerate(self.obstacles):
            st = np.full((k, len(ends)), ALL, dtype=np.int8)
            if isinstance(obst, Circle):
                q = np.asarray(obst.center, float)
                g = np.maximum(np.maximum(geo.b_lo - q, q - geo.b_hi), 0.0)
                rows, links = np.nonzero(np.hypot(g[..., 0], g[..., 1]) <= obst.radius + r + GAP)
                a0, a1, g0, g1, rho = geo.at(rows, links)
                d, t = _point_segment(q, a0, a1)
                near = d <= obst.radius + r + rho + GAP
                t, a0, a1, g0, g1 = t[near], a0[near], a1[near], g0[near], g1[near]
                e = np.abs(a0 + t[:, None] * (a1 - a0) - q) + g0 + t[:, None] * (g1 - g0)
                inside = np.hypot(e[:, 0], e[:, 1]) < obst.radius + r - GAP  # the box at t lies in the disk
                st[rows[near], links[near]] = np.where(inside, NONE, PARTIAL)
            else:
                self._polygon_status(o, geo, st)
            cols.append(np.concatenate([st[:, :n_seg], self._triangle_status(o, lo, hi, st[:, n_seg:])], axis=1))
        if self.pairs:
            cols.append(self._pair_status(geo))
        if self.passive_limits is not None:
            cols.append(
                np.stack(
                    [
                        interval_in_limits(boxes.passive_lo[:, m], boxes.passive_hi[:, m], *self.passive_limits[m])
                        for m in range(len(self.passive_limits))
                    ],
                    axis=1,
                )
            )
        return np.concatenate(cols, axis=1) if cols else np.zeros((k, 0), dtype=np.int8)

    def _triangle_status(self, o: int, lo: np.ndarray, hi: np.ndarray, edge_st: np.ndarray) -> np.ndarray:
        """(k, triangles) status of obstacle o against each filled triangle, from its edges' statuses
        (k, 3 * triangles) and a point q of the obstacle (module docstring)."""
        tris = self.layout.triangles
        out = np.empty((len(lo), len(tris)), dtype=np.int8)
        obst = self.obstacles[o]
        q = np.asarray(obst.center if isinstance(obst, Circle) else obst.points[0], float)
        for n, tri in enumerate(tris):
            es = edge_st[:, 3 * n : 3 * n + 3]
            orient = [_orientation(lo[:, tri[a]], hi[:, tri[a]], lo[:, tri[(a + 1) % 3]], hi[:, tri[(a + 1) % 3]],
                                   q[None], q[None]) for a in range(3)]  # fmt: skip
            inside_all = np.logical_and.reduce([w[0] > 0 for w in orient]) | np.logical_and.reduce(
                [w[1] < 0 for w in orient]
            )
            c = 0.5 * (lo[:, list(tri)] + hi[:, list(tri)])  # (k, 3, 2)
            side = np.stack([_cross(c[:, (a + 1) % 3] - c[:, a], q - c[:, a]) for a in range(3)], axis=1)
            inside_centre = (side > 0).all(axis=1) | (side < 0).all(axis=1)  # strictly: edges are free
            edges_free = (es == ALL).all(axis=1)
            none = (es == NONE).any(axis=1) | inside_all | (edges_free & inside_centre)
            out[:, n] = np.where(none, NONE, np.where(edges_free, ALL, PARTIAL))
        return out

    def _polygon_status(self, o: int, geo: _Links, st: np.ndarray) -> None:
        verts, tris = self._polygons[o]
        p_lo, p_hi = verts.min(axis=0), verts.max(axis=0)
        g = np.maximum(np.maximum(geo.b_lo - p_hi, p_lo - geo.b_hi), 0.0)
        rows, links = np.nonzero(np.hypot(g[..., 0], g[..., 1]) <= self.link_radius + GAP)
        a0, a1, g0, g1, rho = geo.at(rows, links)
        d = _polygon_distance(a0, a1, verts)
        near = d <= self.link_radius + rho + GAP
        rows, links, a0, a1, g0, g1, d = rows[near], links[near], a0[near], a1[near], g0[near], g1[near], d[near]
        st[rows, links] = PARTIAL
        # violated: only where the centre segment itself comes within the link radius (a box at t
        # within the grown polygon holds its centre point)
        try_ = np.flatnonzero(d <= self.link_radius)
        a0, a1, g0, g1 = a0[try_], a1[try_], g0[try_], g1[try_]
        hit = np.zeros(len(try_), dtype=bool)
        cands = _polygon_params(a0, a1, verts) if len(try_) else np.zeros((0, 0))
        for c in range(cands.shape[1]):
            rem = np.flatnonzero(~hit & np.isfinite(cands[:, c]))
            t = cands[rem, c][:, None]
            hit[rem] = _box_near_triangles(a0[rem] + t * (a1[rem] - a0[rem]), g0[rem] + t * (g1[rem] - g0[rem]), tris,
                                           self.link_radius)  # fmt: skip
        st[rows[try_[hit]], links[try_[hit]]] = NONE

    def _pair_status(self, geo: _Links) -> np.ndarray:
        ends = self.layout.ends
        k = len(geo.lo)
        st = np.full((k, len(self.pairs)), ALL, dtype=np.int8)
        for i, (a, b) in enumerate(self.pairs):
            g = np.maximum(np.maximum(geo.b_lo[:, a] - geo.b_hi[:, b], geo.b_lo[:, b] - geo.b_hi[:, a]), 0.0)
            near = np.flatnonzero(np.hypot(g[:, 0], g[:, 1]) <= 2 * self.link_radius + GAP)
            if self.link_radius > 0:  # capsules: the centre segments' distance
                a0, a1, _, _, rho_a = geo.at(near, np.full(len(near), a))
                b0, b1, _, _, rho_b = geo.at(near, np.full(len(near), b))
                near = near[_segment_segment(a0, a1, b0, b1) <= 2 * self.link_radius + rho_a + rho_b + GAP]
            (p0, p1), (q0, q1) = ends[a], ends[b]
            box = [(geo.lo[near, e], geo.hi[near, e]) for e in (p0, p1, q0, q1)]
            o = [
                _orientation(*box[0], *box[1], *box[2]),
                _orientation(*box[0], *box[1], *box[3]),
                _orientation(*box[2], *box[3], *box[0]),
                _orientation(*box[2], *box[3], *box[1]),
            ]

            def opposite(u, v):
                return ((u[0] > 0) & (v[1] < 0)) | ((u[1] < 0) & (v[0] > 0))

            def same(u, v):
                return ((u[0] > 0) & (v[0] > 0)) | ((u[1] < 0) & (v[1] < 0))

            crossing = opposite(o[0], o[1]) & opposite(o[2], o[3])
            if self.link_radius > 0:  # capsules: boxes at one parameter of each within 2 r for every configuration
                crossing |= self._capsules_meet(geo, near, a, b)
            # segments (radius 0): apart for every configuration when one lies strictly on one side of the other
            apart = (same(o[0], o[1]) | same(o[2], o[3])) if self.link_radius == 0 else np.zeros(len(near), bool)
            st[near, i] = np.where(crossing, NONE, np.where(apart, ALL, PARTIAL))
        return st

    def _capsules_meet(self, geo: _Links, rows: np.ndarray, a: int, b: int) -> np.ndarray:
        """Links a and b within 2 link_radius of each other for every configuration of the cells
        `rows`: at the parameters s, t of the centre segments' closest points, the boxes of the
        links' points (1 - s) P_0 + s P_1 and (1 - t) Q_0 + t Q_1 are nearer than that at their
        farthest (centre distance plus both half-diagonals)."""
        a0, a1, ga0, ga1, _ = geo.at(rows, np.full(len(rows), a))
        b0, b1, gb0, gb1, _ = geo.at(rows, np.full(len(rows), b))
        s, t = _closest_params(a0, a1, b0, b1)
        pa, pb = a0 + s[:, None] * (a1 - a0), b0 + t[:, None] * (b1 - b0)
        ha, hb = ga0 + s[:, None] * (ga1 - ga0), gb0 + t[:, None] * (gb1 - gb0)
        far = np.hypot(*(pa - pb).T) + np.hypot(*ha.T) + np.hypot(*hb.T)
        return far < 2 * self.link_radius - GAP

    # ------------------------------------------------------------------ results
    def enclose(self, enc: CellEnclosure, boxes: LinkBoxes, rows: np.ndarray) -> CellEnclosure:
        """`enc` with `free` and `culprit` for the cells `rows` (enclosed by `boxes`); the
        other cells are outside already and stay undecided (PARTIAL: not evaluated)."""
        k = len(enc.det_sign)
        free = np.full(k, PARTIAL, dtype=np.int8)
        culprit = np.full(k, -1, dtype=np.int64)
        if len(rows):
            st = self.status(boxes)
            none, part = st == NONE, st == PARTIAL
            free[rows] = np.where(none.any(axis=1), NONE, np.where(part.any(axis=1), PARTIAL, ALL))
            first = np.where(none.any(axis=1), np.argmax(none, axis=1), np.argmax(part, axis=1))
            culprit[rows] = np.where(free[rows] == ALL, -1, first)
        return replace(enc, free=free, culprit=culprit)

    def violated(self, boxes: LinkBoxes) -> np.ndarray:
        """Exact configurations (point boxes): the first constraint not proven satisfied, or -1."""
        bad = self.status(boxes) != ALL
        return np.where(bad.any(axis=1), np.argmax(bad, axis=1), -1)

    def wall_features(self, boxes: LinkBoxes) -> tuple[np.ndarray, np.ndarray]:
        """Per exact configuration (point boxes) and (link, endpoint of a link of another leg): the
        orientation of the endpoint against the link and its projection's parameter on it, (k, j)
        each: what `crosses_wall` compares between two configurations."""
        ends = self.layout.ends
        feats = [(*ends[link], e) for a, b in self.pairs for link, other in ((a, b), (b, a)) for e in ends[other]]
        k = len(boxes.lo)
        if not feats:
            return np.zeros((k, 0)), np.zeros((k, 0))
        p0, p1, e = np.asarray(feats).T
        x, y = np.ascontiguousarray(boxes.lo[..., 0].T), np.ascontiguousarray(boxes.lo[..., 1].T)  # (points, k)
        dx, dy, wx, wy = x[p1] - x[p0], y[p1] - y[p0], x[e] - x[p0], y[e] - y[p0]  # (j, k)
        with np.errstate(invalid="ignore", divide="ignore"):
            o, lam = dx * wy - dy * wx, (wx * dx + wy * dy) / (dx * dx + dy * dy)
        return np.ascontiguousarray(o.T), np.ascontiguousarray(lam.T)

    @staticmethod
    def crosses_wall(features: tuple[np.ndarray, np.ndarray], pairs: np.ndarray) -> np.ndarray:
        """(k,) between the configurations of each pair (rows of wall_features `features`) a link
        endpoint crosses a link of another leg (its orientation changes sign while its projection,
        interpolated, lies on the link): the straight way from one to the other touches there. A
        heuristic for where to look for joins (walls of touching configurations have no volume, so
        the cells next to them may all be boundary), never a proof. Only the (pair, feature) entries
        whose orientation changes sign, and whose projection is not beyond one end of the link at both
        configurations (then so is the interpolated one), are interpolated: neighbours rarely
        straddle a wall."""
        o, lam = features
        out = np.zeros(len(pairs), dtype=bool)
        if o.shape[1] == 0 or len(pairs) == 0:
            return out
        pos, neg, before, after = (_words(b) for b in (o > 0, o < 0, lam < 0, lam > 1))
        u, v = pairs[:, 0], pairs[:, 1]
        # one bit per feature: orientations of one strict sign, or projections beyond one end
        skip = (pos[u] & pos[v]) | (neg[u] & neg[v]) | (before[u] & before[v]) | (after[u] & after[v])
        used = _words(np.ones((1, o.shape[1]), dtype=bool))
        some = np.flatnonzero((skip != used).any(axis=1))  # pairs with a feature to interpolate
        u, v = u[some], v[some]
        row, col = np.nonzero(
            ~(((o[u] > 0) & (o[v] > 0)) | ((o[u] < 0) & (o[v] < 0)) | ((lam[u] < 0) & (lam[v] < 0))
              | ((lam[u] > 1) & (lam[v] > 1)))
        )  # fmt: skip
        o_u, o_v = o[u[row], col], o[v[row], col]
        l_u, l_v = lam[u[row], col], lam[v[row], col]
        with np.errstate(invalid="ignore", divide="ignore"):
            f = np.where(o_u != o_v, o_u / (o_u - o_v), 0.0)
        at = l_u + f * (l_v - l_u)
        hit = (o_u * o_v <= 0) & (at >= 0) & (at <= 1)
        out[some[row[hit]]] = True
        return out

    def explain(self, index: int) -> dict[str, Any]:
        """The reason of a violated constraint, with the obstacle and link, the link pair, or the angle."""
        names = self.layout.all_names
        n = len(names)
        if index < len(self.obstacles) * n:
            return {"reason": OBSTACLE, "obstacle": index // n, "link": names[index % n]}
        index -= len(self.obstacles) * n
        if index < len(self.pairs):
            a, b = self.pairs[index]
            return {"reason": LINK_COLLISION, "links": [names[a], names[b]]}
        index -= len(self.pairs)
        return {"reason": PASSIVE_LIMIT, "passive": self.layout.passive[index]}

    def describe(self) -> dict[str, Any]:
        """The design-file fields of these constraints (only those set)."""
        out: dict[str, Any] = {}
        if self.obstacles:
            out["obstacles"] = [
                {"type": "circle", "center": list(o.center), "radius": o.radius}
                if isinstance(o, Circle)
                else {"type": "polygon", "points": [list(p) for p in o.points]}
                for o in self.obstacles
            ]
        if self.link_radius:
            out["link_radius"] = self.link_radius
        if self.link_collisions:
            out["link_collisions"] = True
        if self.passive_limits is not None:
            out["passive_limits"] = (
                self.passive_limits.tolist() if len(self.passive_limits) > 1 else (self.passive_limits[0].tolist())
            )
        return out

    def obstacle_shapes(self) -> list[Any]:
        """Shapely shapes of the obstacles (circles as 256-gons), for pictures and GeoJSON."""
        return [o.shape() for o in self.obstacles]


def from_fields(layout: LinkLayout, fields: dict[str, Any] | None, passive: bool = False) -> Constraints | None:
    """The constraints of a design's optional fields (obstacles, link_radius, link_collisions and,
    with `passive`, passive_limits), or None when it sets none."""
    c = fields or {}
    limits = c.get("passive_limits") if passive else None
    out = Constraints(
        layout,
        tuple(obstacle_from_field(o) for o in c.get("obstacles", ())),
        c.get("link_radius", 0.0),
        c.get("link_collisions", False),
        None if limits is None else np.asarray([limits], dtype=float),
    )
    return out if out.active else None


def _words(bits: np.ndarray) -> np.ndarray:
    """(k, j) booleans packed into (k, ceil(j / 64)) uint64 words (zero padding bits)."""
    packed = np.packbits(bits, axis=1, bitorder="little")
    pad = -packed.shape[1] % 8
    if pad:
        packed = np.concatenate([packed, np.zeros((len(packed), pad), dtype=np.uint8)], axis=1)
    return np.ascontiguousarray(packed).view(np.uint64)


def free_extra(mech: Any, lo: np.ndarray, hi: np.ndarray, mode: Any, extra: np.ndarray) -> np.ndarray:
    """A ConstraintBoxes' `extra` with, when the mechanism has free-configuration constraints, its
    `enclose`'s free status of each box in its mode (`mode`: one, or (k, legs) one per box): NONE
    where none is free, the given status where all are, PARTIAL (unproven) else. The connectedness
    proof then covers the free set only where it is the whole cell's."""
    if mech.free_constraints is None or len(lo) == 0:
        return extra
    if isinstance(mode, np.ndarray) and mode.ndim == 2 and hasattr(mech, "enclose_modes"):
        free = mech.enclose_modes(lo, hi, mode).free
    elif isinstance(mode, np.ndarray) and mode.ndim == 2:
        free = np.full(len(lo), PARTIAL, dtype=np.int8)
        modes, which = np.unique(mode, axis=0, return_inverse=True)
        for m, row in enumerate(modes):
            rows = np.flatnonzero(which.ravel() == m)
            free[rows] = mech.enclose(lo[rows], hi[rows], tuple(int(x) for x in row)).free
    else:
        free = mech.enclose(lo, hi, mode).free
    return np.where(free == NONE, NONE, np.where(free == ALL, extra, PARTIAL)).astype(np.int8)


def cos_sin_ranges(t_lo: np.ndarray, t_hi: np.ndarray) -> tuple[np.ndarray, ...]:
    """Exact ranges (padded) of cos and sin over the angle intervals [t_lo, t_hi]."""
    two_pi = 2 * np.pi
    start = np.mod(t_lo, two_pi)
    width = t_hi - t_lo

    def holds(x: float) -> np.ndarray:  # the interval holds x + 2 pi n for some n
        d = x - start
        return np.where(d < 0, d + two_pi, d) <= width

    ends_c = np.stack([np.cos(t_lo), np.cos(t_hi)])
    ends_s = np.stack([np.sin(t_lo), np.sin(t_hi)])
    pad = 1e-12
    c_lo = np.where(holds(np.pi), -1.0, ends_c.min(axis=0) - pad)
    c_hi = np.where(holds(0.0), 1.0, ends_c.max(axis=0) + pad)
    s_lo = np.where(holds(-np.pi / 2), -1.0, ends_s.min(axis=0) - pad)
    s_hi = np.where(holds(np.pi / 2), 1.0, ends_s.max(axis=0) + pad)
    return c_lo, c_hi, s_lo, s_hi


def _down(v: np.ndarray) -> np.ndarray:
    """v lowered by a relative pad (a bound computed with a few roundings)."""
    return v - 1e-12 * (1.0 + np.abs(v))


def _up(v: np.ndarray) -> np.ndarray:
    return v + 1e-12 * (1.0 + np.abs(v))


def elbow_box(
    base: np.ndarray, a: float, b: float, theta: tuple[np.ndarray, np.ndarray], psi: tuple[np.ndarray, np.ndarray],
    end_lo: np.ndarray, end_hi: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Box (k, 2) of the elbow E = A + a (cos theta, sin theta) = B - b (cos psi, sin psi) of an arm
    with a rod, over intervals of theta and psi and a box [end_lo, end_hi] of B: the two boxes
    intersected (the first alone where they miss, which only a cell without configuration does)."""
    c_lo, c_hi, s_lo, s_hi = cos_sin_ranges(*theta)
    e_lo = _down(base + a * np.stack([c_lo, s_lo], axis=1))
    e_hi = _up(base + a * np.stack([c_hi, s_hi], axis=1))
    d_lo, d_hi, q_lo, q_hi = cos_sin_ranges(*psi)
    f_lo = _down(end_lo - b * np.stack([d_hi, q_hi], axis=1))
    f_hi = _up(end_hi - b * np.stack([d_lo, q_lo], axis=1))
    g_lo, g_hi = np.maximum(e_lo, f_lo), np.minimum(e_hi, f_hi)
    ok = (g_lo <= g_hi).all(axis=1, keepdims=True)
    return np.where(ok, g_lo, e_lo), np.where(ok, g_hi, e_hi)


def distance_to(obstacle: Obstacle, point: Any) -> float:
    """Exact distance from a point to an obstacle (0 inside)."""
    if isinstance(obstacle, Circle):
        return max(0.0, float(np.hypot(*(np.asarray(point, float) - obstacle.center))) - obstacle.radius)
    return float(obstacle.shape().distance(shapely.Point(point)))


def obstacle_from_field(data: dict[str, Any]) -> Obstacle:
    if data["type"] == "circle":
        return Circle(tuple(map(float, data["center"])), float(data["radius"]))  # type: ignore[arg-type]
    return Polygon(tuple(tuple(map(float, p)) for p in data["points"]))  # type: ignore[misc]


__all__ = [
    "LINK_COLLISION",
    "OBSTACLE",
    "PASSIVE_LIMIT",
    "Circle",
    "Constraints",
    "LinkBoxes",
    "LinkLayout",
    "Polygon",
    "cos_sin_ranges",
    "distance_to",
    "elbow_box",
    "free_extra",
    "from_fields",
    "obstacle_from_field",
]
