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
import math
import threading
import weakref
from dataclasses import dataclass
from typing import Any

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
    flat: tuple[memoryview, memoryview, memoryview]  # the three arrays above, flat: Python ints per read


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
    cells = np.where(finer, -2 - block_of, sheets.raster).astype(kind)
    return Table(
        cells=cells,
        blocks=blocks,
        shift=shift,
        certified=certified,
        region_of=model.region_of.tolist(),
        distance=model.distance.tolist(),
        flat=(memoryview(cells.reshape(-1)), memoryview(blocks.reshape(-1)), memoryview(certified.reshape(-1))),
    )


def table(model: RegionModel) -> Table | None:
    """The model's lookup table (None when its fine blocks would exceed MAX_BLOCK_CELLS)."""
    with _LOCK:
        if model not in _TABLES:
            _TABLES[model] = _build(model)
        return _TABLES[model]


@dataclass(frozen=True)
class FewLocation:
    """`Location`'s fields as Python lists [point][mode] (joints [point][mode][leg])."""

    valid: list[list[bool]]
    joints: list[list[list[float]]]
    det_sign: list[list[int]]
    aspect: list[list[int]]
    certified: list[list[bool]]
    legs: int

    def location(self) -> Location:
        k, w = len(self.valid), len(self.valid[0]) if self.valid else 0
        return Location(
            valid=np.array(self.valid, dtype=bool).reshape(k, w),
            joints=np.array(self.joints, dtype=float).reshape(k, w, self.legs),
            det_sign=np.array(self.det_sign, dtype=np.int8).reshape(k, w),
            aspect=np.array(self.aspect, dtype=np.int64).reshape(k, w),
            certified=np.array(self.certified, dtype=bool).reshape(k, w),
        )


def _inverse_kinematics(model: RegionModel, p: np.ndarray) -> tuple[list[Any], list[Any], list[Any]]:
    """(valid, joints, det A) per [point][mode]: the mechanism's list form when it has one."""
    mech = model.mechanism
    few = getattr(mech, "all_modes_lists", None)
    out = few(p.tolist()) if few is not None else None
    if out is not None:
        return out
    iks, dets = mech.all_modes(p)
    valid = np.stack([ik.valid for ik in iks], axis=1)
    return valid.tolist(), np.stack([ik.joints for ik in iks], axis=1).tolist(), np.asarray(dets).T.tolist()


def locate_lists(model: RegionModel, points: np.ndarray, tab: Table) -> FewLocation:
    """`locate(model, points)` for a few points, as lists: the same values, step for step."""
    mech, tree0 = model.mechanism, model.trees[0]
    p = np.asarray(points, dtype=float).reshape(-1, mech.dim)
    q = p
    if any(tree0.periodic):  # as locate (periodic axes modulo), then as tree.cell_index (once more)
        p = tree0.wrap(p)
        q = tree0.wrap(p)
    valid, joints, det = _inverse_kinematics(model, p)
    tol, legs, w = mech.det_tolerance, mech.n_legs, len(model.modes)
    lo, hi = tree0.box_lo.tolist(), tree0.box_hi.tolist()
    width, n = (tree0.box_hi - tree0.box_lo).tolist(), 2**tree0.depth
    cells, blocks, certified = tab.flat
    no_leaf, shift, fine = len(tab.certified) - 1, tab.shift, (1 << tab.shift) - 1
    side, block = tab.cells.shape[1], 1 << tab.shift
    sheet = [s * side ** len(lo) for s in range(w)]  # first flat raster cell of each sheet
    nan = [math.nan] * legs
    ok_all, joints_all, sign_all, aspect_all, cert_all = [], [], [], [], []
    todo: dict[int, list[int]] = {}
    for i, (x, v_i, q_i, d_i) in enumerate(zip(q.tolist(), valid, joints, det, strict=True)):
        ok = [v and abs(d) > tol for v, d in zip(v_i, d_i, strict=True)]  # NaN compares False
        sign = [(1 if d > 0 else -1) if o else 0 for o, d in zip(ok, d_i, strict=True)]
        row_a = [-1] * w
        if all(a <= c <= b for a, c, b in zip(lo, x, hi, strict=True)):  # the cell of tree.cell_index
            flat_c = flat_f = 0
            for c, a, d in zip(x, lo, width, strict=True):
                index = min(max(math.floor((c - a) / d * n), 0), n - 1)
                flat_c, flat_f = flat_c * side + (index >> shift), flat_f * block + (index & fine)
            for s in range(w):
                leaf = cells[sheet[s] + flat_c]
                if leaf < 0:  # finer than the raster: the deepest cell in its block
                    leaf = blocks[(-2 - leaf) * block ** len(lo) + flat_f]
                row_a[s] = certified[(leaf if leaf >= 0 else no_leaf) * 3 + sign[s] + 1]
        for s in range(w):
            if ok[s] and row_a[s] < 0:
                todo.setdefault(s, []).append(i)
        ok_all.append(ok)
        joints_all.append([qq if o else nan for qq, o in zip(q_i, ok, strict=True)])
        sign_all.append(sign)
        aspect_all.append(row_a)
        cert_all.append([a >= 0 for a in row_a])
    if todo:  # near a boundary: locate's local exact check, every sheet in one call as locate makes it
        pairs = sorted((i, s) for s, rows in todo.items() for i in rows)  # locate's order (np.nonzero)
        rows = np.array([i for i, _ in pairs], dtype=np.int64)
        cols = np.array([s for _, s in pairs], dtype=np.int64)
        signs = np.array([sign_all[i][s] for i, s in pairs], dtype=np.int8)
        for (i, s), a in zip(pairs, _resolve(model, _sheets(model), rows, cols, p, signs).tolist(), strict=True):
            aspect_all[i][s] = a
    return FewLocation(ok_all, joints_all, sign_all, aspect_all, cert_all, legs)


def locate_few(model: RegionModel, points: np.ndarray, tab: Table | None = None) -> Location:
    """`locate(model, points)`, faster for a few points (the same arrays); `tab`: table(model)."""
    tab = tab or table(model)
    if tab is None:
        return locate(model, points)
    return locate_lists(model, points, tab).location()
