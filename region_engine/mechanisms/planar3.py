"""Shared kinematics of planar 3-DOF parallel manipulators (3-RPR, 3-RRR).

Pose X = (x, y, phi); platform points B_i = (x, y) + R(phi) c_i; bases A_i. With u_i the
direction vector of leg i at the platform (B_i - A_i for the 3-RPR, B_i - E_i for the
3-RRR) and r_i = R(phi) c_i, det A has rows [u_ix, u_iy, r_i x u_i] (issue 11), so

    det A = sum over cyclic (i, j, k) of (r_i x u_i)(u_j x u_k).

Writing u_i = l_i (cos psi_i, sin psi_i) (l_i > 0 the leg's length factor) and
c_i = |c_i| (cos alpha_i, sin alpha_i):

    det A = l_1 l_2 l_3 g,  g = sum |c_i| sin(psi_i - phi - alpha_i) sin(psi_k - psi_j).

So sign(det A) = sign(g), a trigonometric function of the three leg directions and the
platform angle alone. Cell enclosures bound psi_i (from the leg's triangle, as for the
five-bar) and enclose g by a centred (mean-value) form with interval enclosures of its
partial derivatives, intersected with g's natural interval extension: the centred form's
overestimate shrinks with the square of the cell, the naive 3x3 determinant's only linearly.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationInfo, field_validator

from .fields import MAX_LIMIT, Coordinate, Finite, NonNegative, ObstacleField, check_obstacles
from .intervals import FULL_TURN_TOL

PAD = 1e-12  # outward padding of every computed bound, against floating-point rounding
CHUNK = 65_536  # cells per enclosure pass: bounds the temporaries' memory (tens of arrays per cell)
TWO_PI = 2.0 * np.pi
CYCLIC = ((0, 1, 2), (1, 2, 0), (2, 0, 1))


def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Representative in [-pi, pi)."""
    return np.mod(np.asarray(a) + np.pi, TWO_PI) - np.pi


# ----------------------------------------------------------------------- intervals
def cos_range(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact range of cos over [lo, hi] (padded)."""
    a = np.mod(lo, TWO_PI)
    b = a + (hi - lo)
    ca, cb = np.cos(a), np.cos(b)
    out_lo, out_hi = np.minimum(ca, cb), np.maximum(ca, cb)
    out_hi[b >= TWO_PI] = 1.0  # holds 2 pi (and a full turn)
    out_lo[((a <= np.pi) & (b >= np.pi)) | (b >= 3 * np.pi)] = -1.0  # holds pi or 3 pi
    out_lo -= PAD
    out_hi += PAD
    np.maximum(out_lo, -1.0, out=out_lo)
    np.minimum(out_hi, 1.0, out=out_hi)
    return out_lo, out_hi


def sin_range(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return cos_range(lo - np.pi / 2, hi - np.pi / 2)


def imul(a_lo: Any, a_hi: Any, b_lo: Any, b_hi: Any) -> tuple[np.ndarray, np.ndarray]:
    p = np.stack(np.broadcast_arrays(a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi))
    return p.min(axis=0), p.max(axis=0)


def direction_range(lo: np.ndarray, hi: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Range of the direction of (p - base) over boxes [lo, hi] (k, 2), and whether a box
    holds the base (then the range is a full turn). Attained at the corners otherwise (each
    corner's angle from the centre's, one array per corner: no stacked temporaries)."""
    x0, x1 = lo[:, 0] - base[0], hi[:, 0] - base[0]
    y0, y1 = lo[:, 1] - base[1], hi[:, 1] - base[1]
    phi_c = np.arctan2(0.5 * (lo[:, 1] + hi[:, 1]) - base[1], 0.5 * (lo[:, 0] + hi[:, 0]) - base[0])
    a_min = a_max = None
    for y, x in ((y0, x0), (y0, x1), (y1, x1), (y1, x0)):
        a = np.arctan2(y, x)
        a -= phi_c
        a += np.pi
        a = np.mod(a, TWO_PI, out=a)
        a -= np.pi
        a_min = a if a_min is None else np.minimum(a_min, a)
        a_max = a if a_max is None else np.maximum(a_max, a)
    holds = (lo[:, 0] <= base[0] + 1e-12) & (hi[:, 0] >= base[0] - 1e-12)
    holds &= (lo[:, 1] <= base[1] + 1e-12) & (hi[:, 1] >= base[1] - 1e-12)
    d_lo = np.where(holds, phi_c - np.pi, phi_c + a_min) - PAD
    d_hi = np.where(holds, phi_c + np.pi, phi_c + a_max) + PAD
    return d_lo, d_hi, holds


def distance_range(lo: np.ndarray, hi: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest and farthest distance from `base` to boxes [lo, hi] (k, 2)."""
    gap = np.maximum(np.maximum(lo - base, base - hi), 0.0)
    far = np.maximum(np.abs(lo - base), np.abs(hi - base))
    return np.hypot(gap[:, 0], gap[:, 1]) - PAD, np.hypot(far[:, 0], far[:, 1]) + PAD


def chunked(enclose: Any, lo: np.ndarray, hi: np.ndarray, mode: Any) -> Any:
    """`enclose` over many boxes, CHUNK at a time, results concatenated (a CellEnclosure);
    `mode`: one working mode, or an array of one per box (sliced with the boxes)."""
    per_box = isinstance(mode, np.ndarray) and mode.ndim == 2
    parts = [enclose(lo[i : i + CHUNK], hi[i : i + CHUNK], mode[i : i + CHUNK] if per_box else mode)
             for i in range(0, len(lo), CHUNK)]  # fmt: skip
    if len(parts) == 1:
        return parts[0]
    fields = ("reach", "limits", "det_sign", "free", "culprit")  # the last two: None without constraints
    joined = (None if getattr(parts[0], f) is None else np.concatenate([getattr(p, f) for p in parts]) for f in fields)
    return type(parts[0])(*joined)


# ----------------------------------------------------------------------- platform
class Platform:
    """Bases, platform attachment points and the orientation range of a planar 3-DOF design."""

    def __init__(self, bases: Any, platform: Any, orientation_limits: Any = None) -> None:
        self.bases = np.asarray(bases, dtype=float).reshape(3, 2)
        self.platform = np.asarray(platform, dtype=float).reshape(3, 2)
        self.c_norm = np.hypot(self.platform[:, 0], self.platform[:, 1])
        self.c_angle = np.arctan2(self.platform[:, 1], self.platform[:, 0])
        if orientation_limits is None:
            self.orientation = np.array([-np.pi, np.pi])
        else:
            self.orientation = np.asarray(orientation_limits, dtype=float).reshape(2)
        self.orientation_periodic = bool(self.orientation[1] - self.orientation[0] >= TWO_PI - FULL_TURN_TOL)
        if self.orientation_periodic:
            self.orientation = np.array([self.orientation[0], self.orientation[0] + TWO_PI])
        self.periodic = (False, False, self.orientation_periodic)
        for arr in (self.bases, self.platform, self.orientation, self.c_norm, self.c_angle):
            arr.setflags(write=False)

    def describe_orientation(self) -> dict[str, Any]:
        """The limits as given, unless they are the default full turn [-pi, pi): a full turn from
        elsewhere ([0, 2 pi]) is the same motion but another pose box, so another model (key)."""
        if self.orientation_periodic and self.orientation[0] == -np.pi:
            return {}
        return {"orientation_limits": self.orientation.tolist()}

    def attachment(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(B, r): platform points B_i and r_i = R(phi) c_i, each (k, 3, 2) (one cosine and one
        sine per pose: the rotation's matrix times c_i)."""
        p = np.asarray(poses, dtype=float).reshape(-1, 3)
        c, s = np.cos(p[:, 2:3]), np.sin(p[:, 2:3])
        cx, cy = self.platform[None, :, 0], self.platform[None, :, 1]
        r = np.stack([c * cx - s * cy, s * cx + c * cy], axis=-1)
        return p[:, None, :2] + r, r

    def attachment_of(self, poses: np.ndarray, leg: int) -> np.ndarray:
        """B_leg (k, 2) alone: `attachment`'s arithmetic for one leg."""
        p = np.asarray(poses, dtype=float).reshape(-1, 3)
        c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
        cx, cy = self.platform[leg]
        return p[:, :2] + np.stack([c * cx - s * cy, s * cx + c * cy], axis=-1)

    def orientation_ok(self, phi: np.ndarray) -> np.ndarray:
        if self.orientation_periodic:
            return np.ones(np.shape(phi), dtype=bool)
        return (phi >= self.orientation[0] - 1e-12) & (phi <= self.orientation[1] + 1e-12)

    def orientation_status(self, phi_lo: np.ndarray, phi_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(all, none): the cell's phi range lies within / outside the orientation limits."""
        if self.orientation_periodic:
            return np.ones(phi_lo.shape, dtype=bool), np.zeros(phi_lo.shape, dtype=bool)
        lo, hi = self.orientation
        return (phi_lo >= lo) & (phi_hi <= hi), (phi_hi < lo) | (phi_lo > hi)

    def attachment_boxes(self, lo: np.ndarray, hi: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per leg, a box (k, 2) holding B_i over each pose box: the Minkowski sum of the
        (x, y) rectangle and the arc of r_i, bounded by its exact coordinate ranges.

        phi enters every enclosure as an angle only (cos_range / sin_range here and in g_enclosure,
        which take their argument modulo 2 pi, and differences psi_i - phi), and a full-turn
        orientation_status claims nothing from phi: so a box whose phi lies outside the pose box
        (a certified segment across the seam to a cell's near copy) is enclosed as its image."""
        return [(b_lo, b_hi) for b_lo, b_hi, _, _ in self.attachment_ranges(lo, hi)]

    def attachment_ranges(self, lo: np.ndarray, hi: np.ndarray) -> list[tuple[np.ndarray, ...]]:
        """Per leg (b_lo, b_hi, cos, sin): attachment_boxes' box and the ranges (lo, hi) of cos and
        sin of phi + alpha_i it is made of (the constraint columns read them too)."""
        out = []
        for i in range(3):
            a_lo, a_hi = lo[:, 2] + self.c_angle[i], hi[:, 2] + self.c_angle[i]
            cx = cos_range(a_lo, a_hi)
            sy = sin_range(a_lo, a_hi)
            n = self.c_norm[i]
            b_lo = np.stack([lo[:, 0] + n * cx[0], lo[:, 1] + n * sy[0]], axis=1) - PAD
            b_hi = np.stack([hi[:, 0] + n * cx[1], hi[:, 1] + n * sy[1]], axis=1) + PAD
            out.append((b_lo, b_hi, cx, sy))
        return out

    def box_xy(self, leg_boxes: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
        """Pose box from boxes that hold each B_i: (x, y) = B_i - r_i, intersected over legs."""
        lo, hi = np.full(2, -np.inf), np.full(2, np.inf)
        for i, (b_lo, b_hi) in enumerate(leg_boxes):
            n = self.c_norm[i]
            lo = np.maximum(lo, b_lo - n)
            hi = np.minimum(hi, b_hi + n)
        return lo, np.maximum(hi, lo)

    def pose_box(self, leg_boxes: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.box_xy(leg_boxes)
        return np.append(lo, self.orientation[0]), np.append(hi, self.orientation[1])


def check_bases(bases: Any) -> Any:
    """Three distinct base points (ValueError otherwise)."""
    b = np.asarray(bases, dtype=float)
    scale = max(float(np.abs(b).max()), 1.0)
    for i, j in ((0, 1), (1, 2), (0, 2)):
        if np.hypot(*(b[i] - b[j])) <= 1e-9 * scale:
            raise ValueError(f"bases {i + 1} and {j + 1} coincide")
    return bases


def check_platform(platform: Any) -> Any:
    """Three attachment points spanning a triangle (ValueError otherwise)."""
    c = np.asarray(platform, dtype=float)
    scale = max(float(np.abs(c - c.mean(axis=0)).max()), 1e-300)
    if abs(float(cross(c[1] - c[0], c[2] - c[0]))) <= 1e-9 * scale * scale:
        raise ValueError("the attachment points are collinear (degenerate platform)")
    return platform


def check_orientation(v: Any) -> Any:
    if v is None:
        return v
    lo, hi = v
    if not lo < hi:
        raise ValueError(f"empty orientation limits: lower {lo} is not below upper {hi}")
    if hi - lo > TWO_PI + FULL_TURN_TOL:
        raise ValueError("orientation limits span more than a full turn")
    if max(abs(lo), abs(hi)) > MAX_LIMIT:
        raise ValueError(f"orientation limits must lie within [-{MAX_LIMIT:g}, {MAX_LIMIT:g}] rad")
    return v


Point = tuple[Coordinate, Coordinate]  # a place in the plane, within +-MAX_LENGTH
Limits = tuple[Finite, Finite]  # [lo, hi]; each design's checks bound them


class Planar3Design(BaseModel):
    """The fields every planar 3-DOF design file has, validated once: three distinct bases,
    three platform points spanning a triangle, optional orientation limits (a turn at most);
    optional free-configuration constraints as the five-bar's (obstacles clear of the bases by
    more than link_radius, link_radius, link_collisions)."""

    model_config = ConfigDict(extra="forbid")
    pose_dim: ClassVar[int] = 3  # (x, y, phi)
    bases: tuple[Point, Point, Point]
    platform: tuple[Point, Point, Point]
    orientation_limits: Limits | None = None
    link_radius: NonNegative = 0.0
    link_collisions: bool = False
    obstacles: list[ObstacleField] = []

    @field_validator("obstacles")
    @classmethod
    def _clear_of_bases(cls, v: list[Any], info: ValidationInfo) -> list[Any]:
        return check_obstacles(v, info.data.get("bases"), info.data.get("link_radius", 0.0))

    def free_fields(self) -> dict[str, Any]:
        """The free-configuration fields, for the mechanism's constraints."""
        return self.model_dump(include={"obstacles", "link_radius", "link_collisions"})

    @field_validator("orientation_limits")
    @classmethod
    def _orientation(cls, v: Any) -> Any:
        return check_orientation(v)

    @field_validator("bases")
    @classmethod
    def _bases(cls, v: Any) -> Any:
        return check_bases(v)

    @field_validator("platform")
    @classmethod
    def _platform(cls, v: Any) -> Any:
        return check_platform(v)


# ----------------------------------------------------------------------- det A
def det_rows(u: np.ndarray, r: np.ndarray) -> np.ndarray:
    """det of the rows [u_i, r_i x u_i] (u, r: (k, 3, 2))."""
    m = cross(r, u)
    return sum(m[:, i] * cross(u[:, j], u[:, k]) for i, j, k in CYCLIC)


Interval = tuple[np.ndarray, np.ndarray]


def _g_terms(vlo: list[np.ndarray], vhi: list[np.ndarray], plat: Platform) -> tuple[list[Interval], ...]:
    """s_i = sin(psi_i - phi - alpha_i) and t_i = sin(psi_k - psi_j) over the boxes, with their
    cosines cs_i, ct_i (v = psi_1, psi_2, psi_3, phi)."""

    def d_range(i: int, j: int, off: float) -> Interval:
        """Range of v_i - v_j - off."""
        return vlo[i] - vhi[j] - off, vhi[i] - vlo[j] - off

    s, cs, t, ct = [], [], [], []
    for i, j, k in CYCLIC:
        lo_i, hi_i = d_range(i, 3, plat.c_angle[i])
        s.append(sin_range(lo_i, hi_i))
        cs.append(cos_range(lo_i, hi_i))
        lo_t, hi_t = d_range(k, j, 0.0)
        t.append(sin_range(lo_t, hi_t))
        ct.append(cos_range(lo_t, hi_t))
    return s, cs, t, ct


def _g_gradient(terms: tuple[list[Interval], ...], n: np.ndarray) -> list[list[np.ndarray]]:
    """Intervals of dg/dpsi_1, dg/dpsi_2, dg/dpsi_3 and dg/dphi from _g_terms."""
    s, cs, t, ct = terms
    grads = [[np.zeros_like(s[0][0]), np.zeros_like(s[0][0])] for _ in range(4)]

    def add(v: int, lo: np.ndarray, hi: np.ndarray, sign: float) -> None:
        if sign > 0:
            grads[v][0] += lo
            grads[v][1] += hi
        else:
            grads[v][0] -= hi
            grads[v][1] -= lo

    for i, (_, j, k) in enumerate(CYCLIC):
        # term n_i s_i t_i: d s_i / d psi_i = cs_i, d s_i / d phi = -cs_i
        a = imul(n[i] * cs[i][0], n[i] * cs[i][1], *t[i])
        add(i, *a, 1.0)
        add(3, *a, -1.0)
        # d t_i / d psi_k = ct_i, d t_i / d psi_j = -ct_i
        b = imul(n[i] * s[i][0], n[i] * s[i][1], *ct[i])
        add(k, *b, 1.0)
        add(j, *b, -1.0)
    return grads


def g_gradient(psi: list[Interval], phi_lo: np.ndarray, phi_hi: np.ndarray, plat: Platform) -> list[list[np.ndarray]]:
    """Intervals of g's partial derivatives in (psi_1, psi_2, psi_3, phi) over the boxes."""
    vlo = [p[0] for p in psi] + [phi_lo]
    vhi = [p[1] for p in psi] + [phi_hi]
    return _g_gradient(_g_terms(vlo, vhi, plat), plat.c_norm)


def g_enclosure(
    psi: list[Interval], phi_lo: np.ndarray, phi_hi: np.ndarray, plat: Platform, with_gradient: bool = False
) -> Any:
    """Enclosure of g(psi_1, psi_2, psi_3, phi) (module docstring) over the boxes of the
    leg directions psi_i and the platform angle: centred form intersected with the natural one.
    With `with_gradient`, (enclosure, g_gradient's intervals), from the same terms."""
    n, al = plat.c_norm, plat.c_angle
    vlo = [p[0] for p in psi] + [phi_lo]
    vhi = [p[1] for p in psi] + [phi_hi]
    mid = [0.5 * (a + b) for a, b in zip(vlo, vhi, strict=True)]
    half = [0.5 * (b - a) for a, b in zip(vlo, vhi, strict=True)]
    terms = _g_terms(vlo, vhi, plat)
    s, _, t, _ = terms
    # natural extension
    nat_lo = np.zeros_like(phi_lo)
    nat_hi = np.zeros_like(phi_lo)
    for i in range(3):
        a, b = imul(n[i] * s[i][0], n[i] * s[i][1], *t[i])
        nat_lo, nat_hi = nat_lo + a, nat_hi + b
    # value at the centre
    centre = sum(n[i] * np.sin(mid[i] - mid[3] - al[i]) * np.sin(mid[k] - mid[j]) for i, (_, j, k) in enumerate(CYCLIC))
    # partial derivatives, as intervals: dg/dpsi_m and dg/dphi
    grads = _g_gradient(terms, n)
    spread = sum(np.maximum(np.abs(g[0]), np.abs(g[1])) * h for g, h in zip(grads, half, strict=True))
    scale = n.sum()
    c_lo = centre - spread - PAD * scale
    c_hi = centre + spread + PAD * scale
    out = np.maximum(c_lo, nat_lo - PAD * scale), np.minimum(c_hi, nat_hi + PAD * scale)
    return (out, grads) if with_gradient else out


def g_sign(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.where(lo > 0, 1, np.where(hi < 0, -1, 0)).astype(np.int8)


NOTHING_REACHABLE = "no pose is reachable within these limits (none of 50000 sampled poses of the workspace box)"


def sampled_reachable(mech: Any, samples: int = 50_000) -> bool:
    """Some pose of a pseudo-random sample of the workspace box is reachable within limits."""
    lo, hi = mech.workspace_box()
    if (lo >= hi).any():
        return False
    pts = lo + np.random.default_rng(0).random((samples, len(lo))) * (hi - lo)
    iks, _ = mech.all_modes(pts)
    return any(ik.valid.any() for ik in iks)
