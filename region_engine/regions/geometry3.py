"""Planar pictures of 3-D regions (x, y, phi): the xy projection and slices at one phi.

projection: the positions reachable with some orientation in the set: the union of the
cells' (x, y) footprints, taken on a raster of the deepest cells' footprints (so overlapping
footprints of cells at different phi are merged exactly), then assembled into polygons.
slice at phi: the cells whose phi range holds phi (for a periodic axis, phi modulo the
period; on a boundary between two layers of cells, the layer a pose at phi is located in);
within one sheet their footprints do not overlap.
Both with the three bounds of volumes.py: inner (certified), estimate, outer.
"""

from __future__ import annotations

import numpy as np
import shapely

from ..paving.tree import CellTree
from .geometry import RegionGeometry, Shape, union_of_cells
from .model import RegionModel
from .volumes import AspectParts, aspect_parts, sub_factor


def _xy_raster(tree: CellTree, ids: np.ndarray, extra: int = 0) -> np.ndarray:
    """Boolean raster (2^(depth+extra) per axis) of the (x, y) footprints of leaves."""
    out = np.zeros((1, 1), dtype=bool)
    for lev in range(tree.depth + 1):
        if lev:
            out = np.repeat(np.repeat(out, 2, axis=0), 2, axis=1)
        mine = ids[tree.level[ids] == lev]
        if len(mine):
            idx = tree.index[mine, :2].astype(np.int64)
            out[idx[:, 0], idx[:, 1]] = True
    for _ in range(extra):
        out = np.repeat(np.repeat(out, 2, axis=0), 2, axis=1)
    return out


def _raster_shape(raster: np.ndarray, origin: np.ndarray, step: np.ndarray) -> shapely.Geometry:
    """Polygons of the set cells: runs along y per x column merged into boxes."""
    if not raster.any():
        return shapely.Polygon()
    pad = np.zeros((raster.shape[0], raster.shape[1] + 2), dtype=np.int8)
    pad[:, 1:-1] = raster
    d = np.diff(pad, axis=1)
    xs, y0 = np.nonzero(d == 1)
    xe, y1 = np.nonzero(d == -1)
    order_s, order_e = np.lexsort((y0, xs)), np.lexsort((y1, xe))
    xs, y0, y1 = xs[order_s], y0[order_s], y1[order_e]
    boxes = np.stack([xs, y0, xs + 1, y1], axis=1)
    return union_of_cells(boxes, origin, step)


def _grid(model: RegionModel, extra: int = 0) -> tuple[np.ndarray, np.ndarray]:
    tree = model.trees[0]
    return tree.box_lo[:2], (tree.box_hi[:2] - tree.box_lo[:2]) / 2 ** (tree.depth + extra)


def _sub_raster(model: RegionModel, sub_idx: np.ndarray, extra: int) -> np.ndarray:
    n = 2 ** (model.trees[0].depth + extra)
    out = np.zeros((n, n), dtype=bool)
    if len(sub_idx):
        out[sub_idx[:, 0], sub_idx[:, 1]] = True
    return out


def projection_geometry(model: RegionModel, parts: list[AspectParts] | None = None) -> RegionGeometry:
    """The xy projection of every aspect, N-region and the workspace (union of aspects)."""
    parts = parts if parts is not None else aspect_parts(model)
    extra = int(np.log2(sub_factor(model.mechanism.dim)))
    rasters = []
    for p in parts:
        tree = model.trees[p.sheet]
        inner = _xy_raster(tree, p.inner, extra)
        est = inner | _sub_raster(model, p.sub, extra)
        outer = inner | _xy_raster(tree, p.outer, extra)
        rasters.append((inner, est, outer))
    origin, step = _grid(model, extra)

    def shape_of(members: list[int]) -> Shape:
        if not members:
            return Shape(shapely.Polygon(), shapely.Polygon(), shapely.Polygon())
        bounds = [np.logical_or.reduce([rasters[a][b] for a in members]) for b in range(3)]
        return Shape(*(_raster_shape(r, origin, step) for r in bounds))

    aspects = tuple(shape_of([a]) for a in range(len(parts)))
    regions = tuple(shape_of(list(r.aspects)) for r in model.regions)
    return RegionGeometry(workspace=shape_of(list(range(len(parts)))), aspects=aspects, regions=regions)


def _layer(tree: CellTree, phi: float, levels: int) -> int:
    """The layer (of 2^levels along phi) holding phi, chosen as `CellTree.cell_index` does
    (in index arithmetic: floating cell bounds leave a gap at a layer boundary); -1 (no cell)
    outside the box, whose upper face belongs to the last layer."""
    if not tree.box_lo[2] <= phi <= tree.box_hi[2]:
        return -1
    rel = (phi - tree.box_lo[2]) / (tree.box_hi[2] - tree.box_lo[2])
    return int(np.clip(np.floor(rel * 2**levels), 0, 2**levels - 1))


def _at_layer(tree: CellTree, ids: np.ndarray, layer: int, levels: int) -> np.ndarray:
    """The leaves among `ids` whose phi range holds finest layer `layer` (of 2^levels)."""
    shift = levels - tree.level[ids].astype(np.int64)
    return ids[(layer >> shift) == tree.index[ids, 2].astype(np.int64)]


def slice_geometry(model: RegionModel, phi: float, parts: list[AspectParts] | None = None) -> RegionGeometry:
    """Every aspect, N-region and the workspace cut at orientation phi."""
    parts = parts if parts is not None else aspect_parts(model)
    tree0 = model.trees[0]
    phi = float(tree0.wrap(np.array([[0.0, 0.0, phi]]))[0, 2])
    sub = sub_factor(model.mechanism.dim)
    extra = int(np.log2(sub))
    origin, step = _grid(model, extra)
    layer = _layer(tree0, phi, tree0.depth + extra)  # in sub-cells: the estimate's unit

    def boxes(tree: CellTree, ids: np.ndarray) -> np.ndarray:
        ids = _at_layer(tree, ids, layer, tree.depth + extra)
        scale = sub * 2 ** (tree.depth - tree.level[ids].astype(np.int64))
        lo = tree.index[ids, :2].astype(np.int64) * scale[:, None]
        return np.concatenate([lo, lo + scale[:, None]], axis=1)

    aspects = []
    for p in parts:
        tree = model.trees[p.sheet]
        inner = boxes(tree, p.inner)
        sub_here = p.sub[p.sub[:, 2] == layer] if len(p.sub) else p.sub
        est = np.concatenate([inner, np.concatenate([sub_here[:, :2], sub_here[:, :2] + 1], axis=1)])
        aspects.append(
            Shape(
                union_of_cells(inner, origin, step),
                union_of_cells(est, origin, step),
                union_of_cells(np.concatenate([inner, boxes(tree, p.outer)]), origin, step),
            )
        )

    def union(members: list[int]) -> Shape:
        return Shape(*(shapely.union_all([aspects[a].get(b) for a in members]) for b in ("inner", "estimate", "outer")))

    regions = tuple(union(list(r.aspects)) for r in model.regions)
    return RegionGeometry(workspace=union(list(range(len(parts)))), aspects=tuple(aspects), regions=regions)
