"""Curves over t in [0, 1]: exact points, and boxes enclosing whole t-intervals.

`box(t0, t1)` must hold every point of the curve for t in [t0, t1] provided the
interval lies inside one piece between consecutive `breaks`; the continuous check only
ever asks for such intervals. `enclose` adds where the curve may be undefined (and
where it surely is): only parametric curves can be. Constructors validate and raise
QueryError(field, ...).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from ..errors import QueryError
from . import expression
from . import rounded as R

MAX_VERTICES = 10_000
MAX_DEGREE = 30
MAX_TURNS = 20
MAX_COORDINATE = 1e6  # beyond any workspace in these units; keeps every bound finite


def as_points(value: Any, field: str, dim: int, at_least: int = 1, at_most: int | None = None) -> np.ndarray:
    """A (k, dim) array of finite, bounded coordinates, or QueryError naming `field`."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise QueryError(field, "must be a list of numeric points") from None
    if arr.size == 0:
        raise QueryError(
            field, "must hold at least one point" if at_least == 1 else f"needs at least {at_least} points"
        )
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise QueryError(field, f"must be a list of points with {dim} coordinates each")
    if len(arr) < at_least:
        raise QueryError(field, f"needs at least {at_least} points")
    if at_most is not None and len(arr) > at_most:
        raise QueryError(field, f"more than {at_most} points")
    if not np.abs(arr).max() <= MAX_COORDINATE:  # one reduction; NaN and infinity fail it too
        if not np.isfinite(arr).all():
            raise QueryError(field, "coordinates must be finite numbers (no NaN or infinity)")
        raise QueryError(field, f"coordinates beyond +-{MAX_COORDINATE:g}")
    return arr


def _number(value: Any, field: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise QueryError(field, "must be a number") from None
    if not math.isfinite(v):
        raise QueryError(field, "must be a finite number")
    return v


class CurveBoxes(NamedTuple):
    """Boxes (k, dim) holding the curve's defined points over each t-interval; where it may
    be undefined somewhere in the interval, and where it is undefined everywhere in it."""

    lo: np.ndarray
    hi: np.ndarray
    maybe_undefined: np.ndarray
    undefined: np.ndarray


class Curve:
    breaks: np.ndarray

    def at(self, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def box(self, t0: np.ndarray, t1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def enclose(self, t0: np.ndarray, t1: np.ndarray) -> CurveBoxes:
        lo, hi = self.box(t0, t1)
        none = np.zeros(len(lo), dtype=bool)
        return CurveBoxes(lo, hi, none, none)


def _chord_box(curve: Curve, t0: np.ndarray, t1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Box of a straight piece from its computed end points, padded for their rounding."""
    a, b = curve.at(t0), curve.at(t1)
    pad = 1e-12 * (1 + np.maximum(np.abs(a), np.abs(b)))
    return np.minimum(a, b) - pad, np.maximum(a, b) + pad


@dataclass(frozen=True, eq=False)
class Polyline(Curve):
    """Vertices joined by segments, t proportional to arc length."""

    vertices: np.ndarray
    breaks: np.ndarray = field(init=False)

    @classmethod
    def make(cls, points: Any, field: str = "curve.points", dim: int = 2) -> Polyline:
        v = as_points(points, field, dim, at_least=2)
        if len(v) > MAX_VERTICES:
            raise QueryError(field, f"more than {MAX_VERTICES} vertices")
        keep = np.ones(len(v), dtype=bool)
        keep[1:] = np.any(v[1:] != v[:-1], axis=1)  # repeated vertices add nothing
        v = v[keep]
        if len(v) < 2:
            raise QueryError(field, "zero-length curve: all points coincide")
        return cls(v)

    def __post_init__(self) -> None:
        seg = np.linalg.norm(np.diff(self.vertices, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        br = cum / cum[-1]
        br[-1] = 1.0
        object.__setattr__(self, "breaks", br)

    def at(self, t: np.ndarray) -> np.ndarray:
        t = np.clip(np.asarray(t, float), 0.0, 1.0)
        i = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, len(self.vertices) - 2)
        u = (t - self.breaks[i]) / (self.breaks[i + 1] - self.breaks[i])
        return self.vertices[i] + u[:, None] * (self.vertices[i + 1] - self.vertices[i])

    def box(self, t0: np.ndarray, t1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _chord_box(self, t0, t1)


def segment(start: Any, end: Any, dim: int = 2) -> Polyline:
    a = as_points(start, "curve.start", dim)
    b = as_points(end, "curve.end", dim)
    if np.array_equal(a, b):
        raise QueryError("curve.end", "zero-length segment: end equals start")
    return Polyline(np.concatenate([a, b]))


@dataclass(frozen=True, eq=False)
class Arc(Curve):
    center: np.ndarray
    radius: float
    start_angle: float
    end_angle: float
    breaks: np.ndarray = field(default_factory=lambda: np.linspace(0, 1, 9))

    @classmethod
    def make(cls, center: Any, radius: Any, start_angle: Any, end_angle: Any) -> Arc:
        c = as_points(center, "curve.center", 2)[0]
        r = _number(radius, "curve.radius")
        if r <= 0:
            raise QueryError("curve.radius", "must be positive")
        a0, a1 = _number(start_angle, "curve.start_angle"), _number(end_angle, "curve.end_angle")
        if a0 == a1:
            raise QueryError("curve.end_angle", "zero-length arc: end_angle equals start_angle")
        if abs(a1 - a0) > 2 * math.pi * MAX_TURNS:
            raise QueryError("curve.end_angle", f"more than {MAX_TURNS} turns")
        turns = max(1, math.ceil(abs(a1 - a0) / (math.pi / 4)))
        return cls(c, r, a0, a1, np.linspace(0, 1, turns + 1))

    def _angle(self, t: np.ndarray) -> np.ndarray:
        return self.start_angle + np.asarray(t, float) * (self.end_angle - self.start_angle)

    def at(self, t: np.ndarray) -> np.ndarray:
        a = self._angle(t)
        return self.center + self.radius * np.stack([np.cos(a), np.sin(a)], axis=-1)

    def box(self, t0: np.ndarray, t1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a, b = self._angle(t0), self._angle(t1)
        lo_a, hi_a = np.minimum(a, b), np.maximum(a, b)
        cx = R.i_cos((lo_a, hi_a))
        sy = R.i_sin((lo_a, hi_a))
        lo = self.center + self.radius * np.stack([cx[0], sy[0]], axis=-1)
        hi = self.center + self.radius * np.stack([cx[1], sy[1]], axis=-1)
        pad = 1e-12 * (1 + np.abs(self.center).max() + self.radius)
        return lo - pad, hi + pad


@dataclass(frozen=True, eq=False)
class Bezier(Curve):
    control: np.ndarray
    breaks: np.ndarray = field(default_factory=lambda: np.linspace(0, 1, 9))

    @classmethod
    def make(cls, control_points: Any, dim: int = 2) -> Bezier:
        c = as_points(control_points, "curve.control_points", dim, at_least=2)
        if len(c) > MAX_DEGREE + 1:
            raise QueryError("curve.control_points", f"degree above {MAX_DEGREE}")
        if np.all(c == c[0]):
            raise QueryError("curve.control_points", "zero-length curve: all control points coincide")
        return cls(c)

    def _casteljau(self, t: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """pts: (k, n+1, d) control polygons, one t each."""
        p = pts
        while p.shape[1] > 1:
            p = p[:, :-1] + t[:, None, None] * (p[:, 1:] - p[:, :-1])
        return p[:, 0]

    def at(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        return self._casteljau(t, np.broadcast_to(self.control, (len(t), *self.control.shape)))

    def box(self, t0: np.ndarray, t1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Convex hull property: the sub-curve's control points (blossoms) bound it."""
        t0, t1 = np.asarray(t0, float), np.asarray(t1, float)
        n = len(self.control) - 1
        sub = []
        for k in range(n + 1):
            p = np.broadcast_to(self.control, (len(t0), *self.control.shape))
            for i in range(n):  # blossom(t1 x k, t0 x (n - k))
                u = t1 if i < k else t0
                p = p[:, :-1] + u[:, None, None] * (p[:, 1:] - p[:, :-1])
            sub.append(p[:, 0])
        s = np.stack(sub, axis=1)
        pad = 1e-12 * (1 + np.abs(self.control).max())
        return s.min(axis=1) - pad, s.max(axis=1) + pad


@dataclass(frozen=True, eq=False)
class Parametric(Curve):
    """x(t), y(t) (and, for a 3-DOF design, its third coordinate: phi(t), or the Delta's z(t), kept
    in the field `phi`: a pose (x, y, phi or z) per t)."""

    x: expression.Node
    y: expression.Node
    breaks: np.ndarray = field(default_factory=lambda: np.linspace(0, 1, 65))
    phi: expression.Node | None = None

    @classmethod
    def make(cls, x: Any, y: Any, phi: Any = None, third: str = "phi") -> Parametric:
        nodes = {"curve.x": expression.parse(x, "curve.x"), "curve.y": expression.parse(y, "curve.y")}
        if phi is not None:
            nodes[f"curve.{third}"] = expression.parse(phi, f"curve.{third}")
        curve = cls(nodes["curve.x"], nodes["curve.y"], phi=nodes.get(f"curve.{third}"))
        t = np.linspace(0, 1, 1025)
        for name, node in nodes.items():
            v = expression.value(node, t)
            bad = ~np.isfinite(v) | expression.bounds(node, t, t).undefined
            if bad.any():
                raise QueryError(name, f"undefined or not a finite number at t = {t[np.argmax(bad)]:.6g}")
            if np.abs(v).max() > MAX_COORDINATE:
                raise QueryError(name, f"values beyond +-{MAX_COORDINATE:g}: not a workspace coordinate")

        # degenerate only if every coordinate is constant: no t in it, or an enclosure over all
        # of [0, 1] that is one point (samples would miss a narrow spike)
        def constant(node: expression.Node) -> bool:
            b = expression.bounds(node, np.zeros(1), np.ones(1), precise=True)
            return not node.has_t or bool(b.lo[0] == b.hi[0] and not b.maybe_undefined[0])

        if all(constant(n) for n in nodes.values()):
            raise QueryError("curve", "zero-length curve: the coordinates are constant")
        return curve

    def at(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        nodes = [self.x, self.y] + ([self.phi] if self.phi is not None else [])
        return np.stack([expression.value(n, t) for n in nodes], axis=-1)

    def box(self, t0: np.ndarray, t1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b = self.enclose(t0, t1)
        return b.lo, b.hi

    def enclose(self, t0: np.ndarray, t1: np.ndarray) -> CurveBoxes:
        nodes = [self.x, self.y] + ([self.phi] if self.phi is not None else [])
        b = [expression.bounds(n, t0, t1) for n in nodes]
        return CurveBoxes(
            np.stack([c.lo for c in b], axis=-1),
            np.stack([c.hi for c in b], axis=-1),
            np.logical_or.reduce([c.maybe_undefined for c in b]),
            np.logical_or.reduce([c.undefined for c in b]),
        )


CURVE_TYPES = ("segment", "polyline", "arc", "bezier", "parametric")
THIRD_AXES = ("phi", "z")  # the third pose coordinate of a planar 3-DOF design, of the Delta


def make_curve(spec: dict[str, Any], dim: int = 2, axes: Sequence[str] | None = None) -> Curve:
    """A curve from its JSON description: {"type": ..., fields of that type}; `axes`: the pose
    coordinates' names (default x, y and, in 3-D, phi; the Delta's x, y, z)."""
    axes = tuple(axes) if axes is not None else ("x", "y", "phi")[:dim]
    if not isinstance(spec, dict):
        raise QueryError("curve", "must be an object with a 'type'")
    kind = spec.get("type")
    needs: dict[str, Sequence[str]] = {
        "segment": ("start", "end"),
        "polyline": ("points",),
        "arc": ("center", "radius", "start_angle", "end_angle"),
        "bezier": ("control_points",),
        "parametric": ("x", "y"),
    }
    if kind not in needs:
        raise QueryError("curve.type", f"unknown curve type {kind!r} (known: {', '.join(CURVE_TYPES)})")
    for name in needs[kind]:
        if name not in spec:
            raise QueryError(f"curve.{name}", f"required for a {kind}")
    if kind == "segment":
        return segment(spec["start"], spec["end"], dim)
    if kind == "polyline":
        return Polyline.make(spec["points"], dim=dim)
    if kind == "arc":
        if dim != 2:
            raise QueryError("curve.type", "an arc is planar: for a 3-DOF design use a parametric curve")
        return Arc.make(spec["center"], spec["radius"], spec["start_angle"], spec["end_angle"])
    if kind == "bezier":
        return Bezier.make(spec["control_points"], dim)
    third = axes[2] if dim == 3 else None
    if third is not None and third not in spec:  # poses (x, y, phi) or (x, y, z): part of the curve
        raise QueryError(f"curve.{third}", "required for a parametric curve of a 3-DOF design")
    for name in THIRD_AXES:
        if name != third and name in spec:
            raise QueryError(f"curve.{name}", f"not a coordinate of this design (poses {', '.join(axes)})")
    return Parametric.make(spec["x"], spec["y"], spec.get(third) if third else None, third or "phi")
