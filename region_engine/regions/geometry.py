"""Planar geometry of the regions as shapely shapes: inner, estimate, outer.

inner: union of an aspect's inside cells (certified). outer: inner plus every
boundary cell that a path of the aspect could reach through boundary cells whose det A
sign is not refuted (the true aspect is connected, so it cannot lie elsewhere).
estimate: inner plus the sub-cells (SUB x SUB per boundary cell next to the aspect)
whose centre is exactly valid with the aspect's sign; its area is the best estimate.

Unions of non-overlapping cells are built from their boundary: on one integer grid,
unit edges that two cells share cancel, the rest merge into collinear runs, and
shapely assembles the polygons (build_area). Much faster than a union of boxes.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Executor, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry.base import BaseGeometry

from ..paving.labels import BOUNDARY, OUTSIDE, label_sign
from ..paving.tree import CellTree, connected_components
from .model import RegionModel

SUB = 2  # sub-cells per axis of a boundary cell, for the estimate
BOUNDS = ("inner", "estimate", "outer")
WORKERS = min(4, os.cpu_count() or 1)
# shares of the time (paper's five-bar, depth 11): the sheets' cells, the workspace pieces, the
# aspects' shapes; the rest (0.15) the unions
CELLS_SHARE, PIECES_SHARE, SHAPES_SHARE = 0.3, 0.3, 0.25


@dataclass(frozen=True)
class Shape:
    inner: BaseGeometry
    estimate: BaseGeometry
    outer: BaseGeometry

    def get(self, bound: str) -> BaseGeometry:
        return getattr(self, bound)

    @property
    def areas(self) -> dict[str, float]:
        return {b: float(self.get(b).area) for b in BOUNDS}


@dataclass(frozen=True)
class RegionGeometry:
    workspace: Shape
    aspects: tuple[Shape, ...]
    regions: tuple[Shape, ...]


def _unit_edges(a0: np.ndarray, a1: np.ndarray, c: np.ndarray, d: int) -> tuple[np.ndarray, ...]:
    """Unit edges [a, a+1] on line c of every span [a0, a1), with direction d."""
    n = a1 - a0
    rep = np.repeat(np.arange(len(a0)), n)
    off = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    return c[rep], a0[rep] + off, np.full(len(rep), d)


def _boundary_runs(c: np.ndarray, a: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Edges met once (unshared), merged into runs of equal line and direction."""
    key = (c << 32) + a
    order = np.argsort(key, kind="stable")
    key, c, a, d = key[order], c[order], a[order], d[order]
    differs = np.diff(key) != 0
    once = np.ones(len(key), dtype=bool)
    once[1:] &= differs
    once[:-1] &= differs
    c, a, d = c[once], a[once], d[once]
    new = np.ones(len(c), dtype=bool)
    new[1:] = (c[1:] != c[:-1]) | (a[1:] != a[:-1] + 1) | (d[1:] != d[:-1])
    start = np.flatnonzero(new)
    stop = np.append(start[1:], len(c)) - 1
    return np.stack([c[start], a[start], a[stop] + 1], axis=1)


def union_of_cells(cells: np.ndarray, origin: np.ndarray, step: np.ndarray) -> BaseGeometry:
    """Union of non-overlapping integer boxes (x0, y0, x1, y1) on the grid origin + i * step."""
    if len(cells) == 0:
        return shapely.Polygon()
    x0, y0, x1, y1 = (cells[:, i].astype(np.int64) for i in range(4))
    hor = [np.concatenate(v) for v in zip(_unit_edges(x0, x1, y0, 1), _unit_edges(x0, x1, y1, -1), strict=True)]
    ver = [np.concatenate(v) for v in zip(_unit_edges(y0, y1, x1, 1), _unit_edges(y0, y1, x0, -1), strict=True)]
    h = _boundary_runs(*hor)
    v = _boundary_runs(*ver)
    segs = np.concatenate([h[:, [1, 0, 2, 0]], v[:, [0, 1, 0, 2]]]).astype(float).reshape(-1, 2, 2)
    area = shapely.build_area(shapely.GeometryCollection(list(shapely.linestrings(segs))))
    if not np.isclose(area.area, float(((x1 - x0) * (y1 - y0)).sum()), rtol=0, atol=0.5):
        # rings pinched at a vertex (a hole touching the outside at a corner): build_area may fill
        # the hole; the union of the boxes themselves is slower but exact
        area = shapely.union_all(shapely.box(x0, y0, x1, y1))
    return affinity.affine_transform(area, [step[0], 0, 0, step[1], origin[0], origin[1]])


class _Grid:
    """Integer boxes of a tree's leaves (and of their sub-cells) on a grid `sub` times finer
    than the deepest cells: sub = 1 for unions of leaves, SUB where sub-cells take part."""

    def __init__(self, tree: CellTree, sub: int) -> None:
        self.tree = tree
        self.sub = sub
        self.origin = tree.box_lo
        self.step = (tree.box_hi - tree.box_lo) / (2**tree.depth * sub)

    def leaves(self, ids: np.ndarray) -> np.ndarray:
        scale = self.sub * 2 ** (self.tree.depth - self.tree.level[ids].astype(np.int64))
        lo = self.tree.index[ids] * scale[:, None]
        return np.concatenate([lo, lo + scale[:, None]], axis=1)

    def subcells(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(row of leaf, integer box) of the SUB x SUB sub-cells of each leaf (sub == SUB)."""
        scale = 2 ** (self.tree.depth - self.tree.level[ids].astype(np.int64))
        lo = self.tree.index[ids] * (scale * SUB)[:, None]
        g = np.arange(SUB)
        off = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
        rows = np.repeat(np.arange(len(ids)), len(off))
        sub = lo[rows] + np.tile(off, (len(ids), 1)) * scale[rows, None]
        return rows, np.concatenate([sub, sub + scale[rows, None]], axis=1)

    def centres(self, boxes: np.ndarray) -> np.ndarray:
        return self.origin + 0.5 * (boxes[:, :2] + boxes[:, 2:]) * self.step

    def shape(self, boxes: np.ndarray) -> BaseGeometry:
        return union_of_cells(boxes, self.origin, self.step)


OWNER_STEPS = 64  # boundary cells this many cells from an aspect's inside cells count in its estimate


def _map(pool: Executor, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
    """pool.map, or the built-in map where the pool takes no more work: a geometry computed in
    a background thread while the interpreter exits (a script that loaded a model and ended)
    finishes in its own thread instead of dying with "cannot schedule new futures"."""
    try:
        return pool.map(fn, items)
    except RuntimeError:  # raised by submit, before any item runs
        return map(fn, items)


def compute_geometry(model: RegionModel, progress: Callable[[float], None] | None = None) -> RegionGeometry:
    """The shapes; `progress(fraction)` after each sheet's cells, the workspace pieces and each
    aspect's shape, then at the end (the unions)."""
    mech = model.mechanism
    k = len(model.aspects)
    report = progress or (lambda fraction: None)
    boxes: dict[str, list[list[np.ndarray]]] = {b: [[] for _ in range(k)] for b in BOUNDS}
    ws_jobs: list[tuple[str, _Grid, np.ndarray]] = []
    for s, (mode, tree) in enumerate(zip(model.modes, model.trees, strict=True)):
        fine, coarse = _Grid(tree, SUB), _Grid(tree, 1)
        asp = model.aspect_of[s]
        live = np.flatnonzero(tree.label != OUTSIDE)
        bnd = np.flatnonzero(tree.label == BOUNDARY)
        pairs = tree.touching(live, diagonal=True)
        pairs = np.concatenate([pairs, pairs[:, ::-1]])
        det = mech.enclose(*tree.bounds(bnd), mode).det_sign
        row_of = np.full(len(tree.label), -1, dtype=np.int64)
        row_of[bnd] = np.arange(len(bnd))
        rows, sub = fine.subcells(bnd)
        centre = fine.centres(sub)
        ik = mech.inverse_kinematics(centre, mode)
        sub_sign = np.where(ik.valid, np.sign(mech.det_a(centre, np.nan_to_num(ik.joints))), 0)
        in_all = np.flatnonzero(asp >= 0)
        ws_jobs.append(("inner", coarse, coarse.leaves(in_all)))
        ws_jobs.append(("outer", coarse, coarse.leaves(live)))
        ws_jobs.append(("estimate", fine, np.concatenate([fine.leaves(in_all), sub[sub_sign != 0]])))
        for sign in (1, -1):
            maybe = (det == 0) | (det == sign)
            bb = pairs[(row_of[pairs[:, 0]] >= 0) & (row_of[pairs[:, 1]] >= 0)]
            bb = bb[maybe[row_of[bb[:, 0]]] & maybe[row_of[bb[:, 1]]]]
            comp = connected_components(len(bnd), row_of[bb])
            ab = pairs[(row_of[pairs[:, 0]] >= 0) & (asp[pairs[:, 1]] >= 0)]
            ab = ab[(label_sign(tree.label[ab[:, 1]]) == sign) & maybe[row_of[ab[:, 0]]]]
            brow, basp = row_of[ab[:, 0]], asp[ab[:, 1]]
            owner = np.full(len(bnd), k, dtype=np.int64)
            np.minimum.at(owner, brow, basp)
            # boundary cells a few cells deep (free-configuration bands): nearest aspect's
            for _ in range(OWNER_STEPS):
                todo = bb[(owner[row_of[bb[:, 0]]] == k) & (owner[row_of[bb[:, 1]]] < k)]
                if len(todo) == 0:
                    break
                np.minimum.at(owner, row_of[todo[:, 0]], owner[row_of[todo[:, 1]]])
            for a in np.unique(basp):
                reach = np.isin(comp, np.unique(comp[brow[basp == a]])) & maybe
                boxes["outer"][a].append(bnd[reach])
                boxes["estimate"][a].append(sub[(owner[rows] == a) & (sub_sign == sign)])
        report(CELLS_SHARE * (s + 1) / len(model.trees))

    def aspect_shape(a: int) -> Shape:
        tree = model.trees[model.aspects[a].sheet]
        fine, coarse = _Grid(tree, SUB), _Grid(tree, 1)
        inner = np.flatnonzero(model.aspect_of[model.aspects[a].sheet] == a)
        return Shape(
            inner=coarse.shape(coarse.leaves(inner)),
            estimate=fine.shape(np.concatenate([fine.leaves(inner), *boxes["estimate"][a]])),
            outer=coarse.shape(coarse.leaves(np.concatenate([inner, *boxes["outer"][a]]))),
        )

    # GEOS releases the GIL: the shapes are independent, build them side by side
    with ThreadPoolExecutor(max_workers=WORKERS) as pool:
        sheet_parts = list(_map(pool, lambda job: job[1].shape(job[2]), ws_jobs))
        report(CELLS_SHARE + PIECES_SHARE)
        aspects = []
        for i, shape in enumerate(_map(pool, aspect_shape, range(k))):  # in order, as they come back
            aspects.append(shape)
            report(CELLS_SHARE + PIECES_SHARE + SHAPES_SHARE * (i + 1) / k)
        ws = {b: [g for (bound, _, _), g in zip(ws_jobs, sheet_parts, strict=True) if bound == b] for b in BOUNDS}
        jobs = [[aspects[i].get(b) for i in r.aspects] for r in model.regions for b in BOUNDS]
        jobs += [ws[b] for b in BOUNDS]
        unions = list(_map(pool, shapely.union_all, jobs))
    report(1.0)
    regions = tuple(Shape(*unions[3 * r : 3 * r + 3]) for r in range(len(model.regions)))
    workspace = Shape(*unions[-3:])
    return RegionGeometry(workspace=workspace, aspects=tuple(aspects), regions=regions)
