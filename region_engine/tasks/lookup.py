"""Point location for a few points: one table read per configuration, no tree descent.

`locate` is vectorised for many points; for a handful (a typical point-to-point request)
its numpy calls cost more than the work, chiefly the descent below the coarse raster in
every sheet that has finer leaves there. Here each sheet's raster cell that is finer than
the raster points to a dense block of the deepest cells under it, each holding its leaf:
a point's leaf in every working mode is one or two reads. The inverse kinematics and the
local exact check are locate's own calls, so the answer is locate's, array for array.
"""

from __future__ import annotations

import itertools
import threading
import weakref
from dataclasses import dataclass

import numpy as np

from ..regions.model import RegionModel
from .locate import Location, _resolve, _sheets, locate

MAX_BLOCK_CELLS = 1 << 22  # deepest cells kept in blocks per model (int32: 16 MB); beyond: locate()


@dataclass(frozen=True)
class Table:
    """Per model, read by every small request (built once, shared read-only)."""

    cells: np.ndarray  # (W, R, ..., R) per raster cell: global leaf id, or -2 - block where leaves are finer
    blocks: np.ndarray  # (blocks, B, ..., B) global leaf id of each deepest cell, -1 if none
    shift: int  # depth - raster level: deepest cell index >> shift = raster cell
    certified: np.ndarray  # (leaves + 1, 3) [leaf, det sign + 1] -> aspect if the leaf proves it, else -1
    region_of: list[int]  # aspect -> N-region index
    distance: list[list[float]]  # aspect-graph distance (number of branch changes)


_TABLES: weakref.WeakKeyDictionary[RegionModel, Table | None] = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


def _build(model: RegionModel) -> Table | None:
    sheets = _sheets(model)
    dim, depth = model.trees[0].dim, model.trees[0].depth
    lev0 = sheets.raster.shape[1].bit_length() - 1
    shift = depth - lev0
    finer = sheets.raster < 0
    n_blocks = int(finer.sum())
    if n_blocks * 2 ** (shift * dim) > MAX_BLOCK_CELLS:
        return None
    block_of = np.full(sheets.raster.shape, -1, dtype=np.int64)
    block_of[finer] = np.arange(n_blocks)
    kind = np.int32 if len(sheets.aspect) < 2**31 else np.int64
    blocks = np.full((max(n_blocks, 1), *(2**shift,) * dim), -1, dtype=kind)  # one spare: no block
    for s, tree in enumerate(model.trees):
        for lev in range(lev0 + 1, depth + 1):
            ids = np.flatnonzero(tree.level == lev)
            if len(ids) == 0:
                continue
            index = tree.index[ids].astype(np.int64)
            cell = index >> (lev - lev0)
            b = block_of[(s, *cell.T)]
            base = (index << (depth - lev)) - (cell << shift)  # first deepest cell inside the block
            for off in itertools.product(range(2 ** (depth - lev)), repeat=dim):
                blocks[(b, *(base + np.asarray(off)).T)] = ids + sheets.offset[s]
    # what locate certifies: an inside leaf of the configuration's det A sign gives its aspect
    certified = np.full((len(sheets.aspect) + 1, 3), -1, dtype=kind)  # the last row: no leaf (index -1)
    for sign in (-1, 1):
        certified[:-1, sign + 1] = np.where((sheets.aspect >= 0) & (sheets.sign == sign), sheets.aspect, -1)
    return Table(
        cells=np.where(finer, -2 - block_of, sheets.raster).astype(kind),
        blocks=blocks,
        shift=shift,
        certified=certified,
        region_of=model.region_of.tolist(),
        distance=model.distance.tolist(),
    )


def table(model: RegionModel) -> Table | None:
    """The model's lookup table (None when its fine blocks would exceed MAX_BLOCK_CELLS)."""
    with _LOCK:
        if model not in _TABLES:
            _TABLES[model] = _build(model)
        return _TABLES[model]


def locate_few(model: RegionModel, points: np.ndarray, tab: Table | None = None) -> Location:
    """`locate(model, points)`, faster for a few points (the same arrays); `tab`: table(model)."""
    tab = tab or table(model)
    if tab is None:
        return locate(model, points)
    mech = model.mechanism
    tree0 = model.trees[0]
    p = tree0.wrap(np.asarray(points, dtype=float).reshape(-1, mech.dim))  # as locate: periodic axes modulo
    iks, dets = mech.all_modes(p)
    det = np.asarray(dets).T  # (k, W)
    ok = np.stack([ik.valid for ik in iks], axis=1) & (np.abs(det) > mech.det_tolerance)
    sign = np.where(ok, np.sign(det), 0).astype(np.int8)
    # the deepest cell of each point, as tree.cell_index computes it (same float operations)
    q = tree0.wrap(p) if any(tree0.periodic) else p
    inside = ((q >= tree0.box_lo) & (q <= tree0.box_hi)).all(axis=1)
    n = 2**tree0.depth
    idx = np.floor((q - tree0.box_lo) / (tree0.box_hi - tree0.box_lo) * n)
    idx = np.minimum(np.maximum(np.where(inside[:, None], idx, 0), 0), n - 1).astype(np.int64)
    # its leaf in every sheet: the raster cell's, or the deepest cell's in that raster cell's block
    cell = tab.cells[(slice(None), *(idx >> tab.shift).T)]  # (W, k)
    fine = tab.blocks[(np.maximum(-2 - cell, 0), *(idx & ((1 << tab.shift) - 1)).T)]
    leaf = np.where(inside, np.where(cell >= 0, cell, fine), -1).T  # (k, W)
    aspect_a = tab.certified[leaf, sign + 1].astype(np.int64)
    certified_a = aspect_a >= 0
    todo = ok & ~certified_a
    for s in np.flatnonzero(todo.any(axis=0)):  # near a boundary: locate's local exact check
        rows = np.flatnonzero(todo[:, s])
        aspect_a[rows, s] = _resolve(model, s, p[rows], sign[rows, s])
    joints = np.stack([ik.joints for ik in iks], axis=1)  # (k, W, legs)
    joints[~ok] = np.nan
    return Location(valid=ok, joints=joints, det_sign=sign, aspect=aspect_a, certified=certified_a)
