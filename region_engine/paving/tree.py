"""A dimension-generic adaptive 2^n-tree (quadtree for n = 2, octree for n = 3).

The tree knows nothing of mechanisms: it asks a classifier for a label per cell,
level by level (one vectorised call over all cells of a level), and splits the cells
labelled BOUNDARY until the deepest level. Leaves are stored flat and compact: level
(int8), integer index at that level (int32 per axis), label (int8); lookups are by integer
keys per level (searchsorted), so millions of leaves fit in tens of megabytes.

Axes may be periodic (a platform angle over a full turn): the first and the last cell
along such an axis touch, and points are taken modulo the period (the box's width).
"""

from __future__ import annotations

import itertools
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .labels import BOUNDARY

Classifier = Callable[[np.ndarray, np.ndarray], np.ndarray]
RASTER_LEVEL = 9  # level of the dense lookup table for locate (2^(9 n) entries) ...
RASTER_BITS = 18  # ... capped at 2^18 entries (level 6 for an octree)
INDEX = np.int32  # per-axis cell index: enough for any depth below 31
TOUCH_CHUNK = 32_768  # cells whose neighbours are looked up together
DENSE_BITS = 24  # touching() looks neighbours up in a transient raster of the deepest cells up to 2^24 entries
# (weak reference to a tree, its padded deepest raster): the last PADDED_KEPT built, newest last; one,
# since a kept raster lives as long as its tree (68 MB at 2^24 cells: a model's trees live on in the
# service; with two, the full-turn 3-RRR's peak at depth 8 rose from 2311 to 2390 MB)
_LAST_PADDED: list = []
PADDED_KEPT = 1
_LAST_LOCK = threading.Lock()
# touching() of fewer than TOUCH_CHUNK leaves builds the raster when the deepest leaves asked for are
# at least its size / RASTER_PER_LEAF (measured on 3-RRR sheets at depth 7: 49,710 deepest leaves'
# neighbours 0.22 s level by level, 0.04 s with a raster of 2^21 cells built for them)
RASTER_PER_LEAF = 512


def _keys(index: np.ndarray, bits: int) -> np.ndarray:
    key = np.zeros(len(index), dtype=np.int64)
    for d in range(index.shape[1]):
        key |= index[:, d].astype(np.int64) << (bits * d)
    return key


@dataclass(frozen=True, eq=False)
class CellTree:
    """Leaves of one adaptive tree over the box [box_lo, box_hi]."""

    box_lo: np.ndarray
    box_hi: np.ndarray
    depth: int
    level: np.ndarray  # (k,) leaf level
    index: np.ndarray  # (k, n) integer cell index at that level
    label: np.ndarray  # (k,) int8
    evaluations: int = 0
    periodic: tuple[bool, ...] = ()  # per axis; empty: none periodic
    # (k, 2) int8 or None: per det A sign (+, -), the vertex of a connected leaf onto which its
    # part retracts (bit d set: the high end on axis d; -1: none), as `settle` proved it; transient
    # (not saved): the region layer's joins read it instead of proving the leaf again
    corner: np.ndarray | None = None
    _lookup: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False)
    _raster: list[np.ndarray] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        if not self.periodic:
            object.__setattr__(self, "periodic", (False,) * self.dim)
        if len(self.periodic) != self.dim:
            raise ValueError("periodic needs one flag per axis")
        object.__setattr__(self, "index", np.asarray(self.index, dtype=INDEX))
        object.__setattr__(self, "level", np.asarray(self.level, dtype=np.int8))
        bits = self.depth + 1
        for lev in np.unique(self.level):
            ids = np.flatnonzero(self.level == lev)
            keys = _keys(self.index[ids], bits)
            order = np.argsort(keys)
            self._lookup[int(lev)] = (keys[order], ids[order])
        # dense index at a coarse level: cell -> leaf (at that level or coarser), -1 if finer
        lev0 = min(self.depth, RASTER_LEVEL, RASTER_BITS // self.dim)
        raster = np.full((2**lev0,) * self.dim, -1, dtype=np.int64)
        for lev in range(lev0 + 1):
            ids = np.flatnonzero(self.level == lev)
            if len(ids) == 0:
                continue
            span = 2 ** (lev0 - lev)
            off = np.asarray(list(itertools.product(range(span), repeat=self.dim)), dtype=np.int64)
            cells = (self.index[ids].astype(np.int64)[:, None, :] * span + off[None]).reshape(-1, self.dim)
            raster[tuple(cells.T)] = np.repeat(ids, len(off))
        self._raster.append(raster)

    @property
    def dim(self) -> int:
        return len(self.box_lo)

    def cell_size(self, level: np.ndarray | int) -> np.ndarray:
        return (self.box_hi - self.box_lo) / np.power(2.0, np.asarray(level))[..., None]

    def bounds(self, ids: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        ids = np.arange(len(self.level)) if ids is None else np.asarray(ids)
        size = self.cell_size(self.level[ids])
        lo = self.box_lo + self.index[ids] * size
        return lo, lo + size

    def volume(self, ids: np.ndarray) -> np.ndarray:
        return np.prod(self.cell_size(self.level[np.asarray(ids)]), axis=-1)

    def find(self, level: int, index: np.ndarray) -> np.ndarray:
        """Leaf ids of cells (level, index) that are leaves themselves, else -1."""
        out = np.full(len(index), -1, dtype=np.int64)
        if level not in self._lookup or len(index) == 0:
            return out
        keys, ids = self._lookup[level]
        want = _keys(index, self.depth + 1)
        pos = np.minimum(np.searchsorted(keys, want), len(keys) - 1)
        hit = keys[pos] == want
        out[hit] = ids[pos[hit]]
        return out

    def containing(self, level: int, index: np.ndarray) -> np.ndarray:
        """The leaf holding each cell (level, index), at that level or coarser, else -1."""
        out = np.full(len(index), -1, dtype=np.int64)
        raster = self._raster[0]
        lev0 = raster.shape[0].bit_length() - 1
        stop = -1
        if level >= lev0 and len(index):  # leaves at the raster's level or coarser: one lookup
            out = raster[tuple((np.asarray(index, dtype=np.int64) >> (level - lev0)).T)].copy()
            stop = lev0
        levels = [lev for lev in range(level, stop, -1) if lev in self._lookup]
        if not levels:
            return out
        todo = np.flatnonzero(out < 0)  # the cells still unplaced, shrinking level by level
        sub = np.asarray(index, dtype=np.int64)[todo]
        for lev in levels:
            if len(todo) == 0:
                break
            found = self.find(lev, sub >> (level - lev))
            hit = found >= 0
            out[todo[hit]] = found[hit]
            todo, sub = todo[~hit], sub[~hit]
        return out

    def deepest_leaves(self, index: np.ndarray) -> np.ndarray:
        """`containing(self.depth, index)` for cells inside the box, from the padded deepest
        raster where it fits and enough cells are asked to pay for it (RASTER_PER_LEAF)."""
        big = len(index) * RASTER_PER_LEAF >= 2 ** (self.dim * self.depth)
        padded = self._padded_raster() if big and self.dim * self.depth <= DENSE_BITS else None
        if padded is None:
            return self.containing(self.depth, index)
        return padded[tuple((np.asarray(index, dtype=np.int64) + 1).T)].astype(np.int64)

    def wrap(self, points: np.ndarray) -> np.ndarray:
        """Points with their periodic coordinates taken into [box_lo, box_hi)."""
        p = np.array(points, dtype=float).reshape(-1, self.dim)
        for d in np.flatnonzero(self.periodic):
            width = self.box_hi[d] - self.box_lo[d]
            p[:, d] = self.box_lo[d] + np.mod(p[:, d] - self.box_lo[d], width)
        return p

    def wrap_cells(self, index: np.ndarray, level: int) -> np.ndarray:
        """Integer cell indices at `level`, periodic axes taken modulo 2^level (the first and last
        cells of such an axis touch); `index` is changed in place and returned."""
        for d in np.flatnonzero(self.periodic):
            index[:, d] %= 2**level
        return index

    def cell_index(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(inside-the-box mask, deepest-level cell index of the points inside)."""
        p = self.wrap(points) if any(self.periodic) else np.asarray(points, dtype=float).reshape(-1, self.dim)
        inside = np.all((p >= self.box_lo) & (p <= self.box_hi), axis=1)
        rel = (p[inside] - self.box_lo) / (self.box_hi - self.box_lo)
        n = 2**self.depth
        return inside, np.clip(np.floor(rel * n).astype(np.int64), 0, n - 1)

    def locate(self, points: np.ndarray, index: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Leaf id holding each point, -1 outside the box (`index`: a cell_index result to reuse)."""
        inside, idx = index if index is not None else self.cell_index(points)
        out = np.full(len(inside), -1, dtype=np.int64)
        raster = self._raster[0]
        shift = self.depth - (raster.shape[0].bit_length() - 1)
        found = raster[tuple((idx >> shift).T)]
        fine = found < 0
        for lev in range(self.depth, self.depth - shift, -1):
            todo = np.flatnonzero(fine & (found < 0))
            if len(todo) == 0:
                break
            found[todo] = self.find(lev, idx[todo] >> (self.depth - lev))
        out[inside] = found
        return out

    def deepest_raster(self) -> np.ndarray | None:
        """Dense leaf id of every deepest-level cell (int32), or None above 2^DENSE_BITS cells:
        one gather per lookup, where `containing` descends the levels; built per use (64 MB at
        2^24 cells), not kept with the tree."""
        if self.dim * self.depth > DENSE_BITS:
            return None
        out = np.full((1,) * self.dim, -1, dtype=np.int32)
        for lev in range(self.depth + 1):
            if lev:
                for ax in range(self.dim):
                    out = np.repeat(out, 2, axis=ax)
            ids = np.flatnonzero(self.level == lev)
            out[tuple(self.index[ids].T)] = ids
        return out

    def around(
        self, level: int, index: np.ndarray, diagonal: bool = False, padded: np.ndarray | None = None
    ) -> np.ndarray:
        """Pairs (row, leaf) of leaves at `level` or coarser touching cell `index[row]`.

        With diagonal=True, cells sharing only an edge or a corner count as touching.
        `padded`: this tree's deepest raster padded by a cell (`_padded`), to look them up in.
        """
        off = self._offsets(diagonal)
        nb = (np.asarray(index, dtype=np.int64)[:, None, :] + off[None]).reshape(-1, self.dim)
        rows = np.repeat(np.arange(len(index)), len(off))
        ok = np.all((self.wrap_cells(nb, level) >= 0) & (nb < 2**level), axis=1)
        if padded is None:
            found = self.containing(level, nb[ok])
        else:  # the leaf over the cell's first deepest sub-cell, if it is that cell or holds it
            found = padded[tuple(((nb[ok] << (self.depth - level)) + 1).T)].astype(np.int64)
            found[self.level[np.maximum(found, 0)] > level] = -1
        hit = found >= 0
        return np.stack([rows[ok][hit], found[hit]], axis=1)

    def _offsets(self, diagonal: bool) -> np.ndarray:
        offsets = [o for o in itertools.product((-1, 0, 1), repeat=self.dim) if any(o)]
        if not diagonal:
            offsets = [o for o in offsets if sum(map(abs, o)) == 1]
        return np.asarray(offsets, dtype=np.int64)

    def _padded(self, dense: np.ndarray) -> np.ndarray:
        """deepest_raster with one more cell on each side: the wrapped cells along a periodic
        axis, -1 (no leaf) elsewhere, so a deepest cell's neighbours are one flat gather."""
        return pad_raster(dense, self.periodic)

    def _padded_raster(self) -> np.ndarray | None:
        """The padded deepest raster (`_padded`), or None above 2^DENSE_BITS cells; the last
        PADDED_KEPT built are kept for the next calls on the same trees (a build asks for one sheet's
        several times in a row; 68 MB each at 2^24 cells)."""
        with _LAST_LOCK:
            for tree, padded in _LAST_PADDED:
                if tree() is self:
                    return padded
        dense = self.deepest_raster()
        padded = None if dense is None else self._padded(dense)
        with _LAST_LOCK:
            live = [e for e in _LAST_PADDED if e[0]() is not None]
            _LAST_PADDED[:] = live[max(0, len(live) - PADDED_KEPT + 1) :]
            _LAST_PADDED.append((weakref.ref(self), padded))
        return padded

    def _around_deepest(self, index: np.ndarray, diagonal: bool, padded: np.ndarray) -> np.ndarray:
        """`around` for deepest-level cells, from the padded raster (same pairs, same order)."""
        stride = np.asarray(padded.strides, dtype=np.int64) // padded.itemsize
        off = self._offsets(diagonal) @ stride
        lin = ((np.asarray(index, dtype=np.int64) + 1) @ stride)[:, None] + off[None]
        found = padded.ravel()[lin.ravel()].astype(np.int64)
        rows = np.repeat(np.arange(len(index)), len(off))
        hit = found >= 0
        return np.stack([rows[hit], found[hit]], axis=1)

    def touching(self, ids: np.ndarray, diagonal: bool = False, raster: bool | None = None) -> np.ndarray:
        """Pairs (i, j) of touching leaves, i in `ids`, found from i's side.

        A pair is found from its finer (or equal) side, so asking for all leaves of
        interest finds every touching pair among them. `raster`: look neighbours up in the
        transient deepest raster (default: for more than TOUCH_CHUNK leaves, or enough deepest ones
        to pay for it: RASTER_PER_LEAF; where it fits).
        """
        ids = np.asarray(ids, dtype=np.int64)
        pairs = [np.zeros((0, 2), dtype=np.int64)]
        if raster is None:
            deepest = int(np.count_nonzero(self.level[ids] == self.depth))
            fits = self.dim * self.depth <= DENSE_BITS
            raster = fits and (len(ids) > TOUCH_CHUNK or deepest * RASTER_PER_LEAF >= 2 ** (self.dim * self.depth))
        want = raster
        padded = self._padded_raster() if want else None
        for lev in np.unique(self.level[ids]):
            level_ids = ids[self.level[ids] == lev]
            for start in range(0, len(level_ids), TOUCH_CHUNK):  # bounded temporaries
                mine = level_ids[start : start + TOUCH_CHUNK]
                if padded is not None and lev == self.depth:
                    rp = self._around_deepest(self.index[mine], diagonal, padded)
                else:
                    rp = self.around(int(lev), self.index[mine], diagonal, padded)
                pairs.append(np.stack([mine[rp[:, 0]], rp[:, 1]], axis=1))
        return np.concatenate(pairs)


def build_tree(
    classify: Classifier,
    box_lo: np.ndarray,
    box_hi: np.ndarray,
    depth: int,
    periodic: tuple[bool, ...] = (),
    progress: Callable[[float, int], None] | None = None,
    settle: Classifier | None = None,
) -> CellTree:
    """Classify level by level; split BOUNDARY cells until `depth`.

    `settle(lo, hi)`, if given, is asked for a label of the BOUNDARY cells above the deepest
    level (a stronger certificate than the classifier's, e.g. connected(...)); the cells it
    leaves BOUNDARY are split. It adds no cell evaluation: the cells were evaluated. It may return
    (labels, corner codes (k, 2)), kept as the tree's `corner`.

    `progress(fraction, cells evaluated)` is called after each level; the fraction weights
    level l by 2^((n-1) l), the growth of a boundary's cell count (it may raise to stop)."""
    trees, _ = build_trees(
        lambda lo, hi, _: classify(lo, hi),
        box_lo,
        box_hi,
        depth,
        1,
        periodic,
        progress,
        None if settle is None else (lambda lo, hi, _: settle(lo, hi)),
    )
    return trees[0]


SheetClassifier = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def build_trees(
    classify: SheetClassifier,
    box_lo: np.ndarray,
    box_hi: np.ndarray,
    depth: int,
    sheets: int,
    periodic: tuple[bool, ...] = (),
    progress: Callable[[float, int], None] | None = None,
    settle: SheetClassifier | None = None,
) -> tuple[list[CellTree], int]:
    """`build_tree` for several sheets over one box at once, level by level: each level's cells of
    every sheet go to one `classify(lo, hi, sheet)` call (sheet: (k,) the sheet of each box), and
    the boundary ones to one `settle` call, so that a classifier may enclose a box once for all the
    sheets that ask for it (a mechanism's working modes share their legs). Returns the trees and
    the number of distinct boxes classified (a box asked by several sheets counted once); each
    tree's `evaluations` counts its own."""
    box_lo = np.asarray(box_lo, dtype=float)
    box_hi = np.asarray(box_hi, dtype=float)
    n = len(box_lo)
    children = np.asarray(list(itertools.product((0, 1), repeat=n)), dtype=np.int64)
    index = [np.zeros((1, n), dtype=np.int64) for _ in range(sheets)]
    levels, indices, labels, corners = ([[] for _ in range(sheets)] for _ in range(4))
    evaluations = [0] * sheets
    boxes = 0
    for lev in range(depth + 1):
        size = (box_hi - box_lo) / 2**lev
        sheet = np.repeat(np.arange(sheets), [len(i) for i in index])
        idx = np.concatenate(index)
        if len(idx) == 0:
            break
        boxes += len(np.unique(_keys(idx, lev + 1))) if sheets > 1 else len(idx)
        lo = box_lo + idx * size
        lab = np.asarray(classify(lo, lo + size, sheet), dtype=np.int8)
        code = np.full((len(lab), 2), -1, dtype=np.int8)
        if settle is not None and lev < depth:
            rows = np.flatnonzero(lab == BOUNDARY)
            if len(rows):
                got = settle(lo[rows], lo[rows] + size, sheet[rows])
                if isinstance(got, tuple):
                    got, code[rows] = got
                lab[rows] = np.asarray(got, dtype=np.int8)
        for s in range(sheets):
            mine = sheet == s
            evaluations[s] += int(mine.sum())
            split = (lab[mine] == BOUNDARY) if lev < depth else np.zeros(int(mine.sum()), dtype=bool)
            keep = ~split
            levels[s].append(np.full(int(keep.sum()), lev, dtype=np.int8))
            indices[s].append(idx[mine][keep])
            labels[s].append(lab[mine][keep])
            corners[s].append(code[mine][keep])
            index[s] = (2 * idx[mine][split][:, None, :] + children[None]).reshape(-1, n)
        if progress is not None:
            progress((2.0 ** ((n - 1) * (lev + 1)) - 1) / (2.0 ** ((n - 1) * (depth + 1)) - 1), sum(evaluations))
    trees = [
        CellTree(
            box_lo=box_lo,
            box_hi=box_hi,
            depth=depth,
            level=np.concatenate(levels[s]),
            index=np.concatenate(indices[s]),
            label=np.concatenate(labels[s]),
            evaluations=evaluations[s],
            periodic=tuple(periodic),
            corner=np.concatenate(corners[s]) if settle is not None else None,
        )
        for s in range(sheets)
    ]
    return trees, boxes


def split_leaves(tree: CellTree, ids: np.ndarray, classify: Classifier) -> CellTree:
    """The tree with leaves `ids` split as `build_tree` without `settle` would have: down to the
    deepest level, BOUNDARY children split again (e.g. connected leaves whose parts the region
    layer could not link: finer cells may). Their evaluations are added to the tree's. Leaves
    at the deepest level cannot split: they are kept as they are."""
    ids = np.unique(np.asarray(ids, dtype=np.int64))
    ids = ids[tree.level[ids] < tree.depth]
    keep = np.ones(len(tree.label), dtype=bool)
    keep[ids] = False
    n = tree.dim
    children = np.asarray(list(itertools.product((0, 1), repeat=n)), dtype=np.int64)
    levels, indices, labels = [tree.level[keep]], [tree.index[keep]], [tree.label[keep]]
    corners = [] if tree.corner is None else [tree.corner[keep]]
    evaluations = tree.evaluations
    index = np.zeros((0, n), dtype=np.int64)
    for lev in range(int(tree.level[ids].min()) + 1 if len(ids) else tree.depth + 1, tree.depth + 1):
        parents = tree.index[ids[tree.level[ids] == lev - 1]].astype(np.int64)
        index = np.concatenate([index, parents])
        index = (2 * index[:, None, :] + children[None]).reshape(-1, n)
        size = (tree.box_hi - tree.box_lo) / 2**lev
        lo = tree.box_lo + index * size
        lab = np.asarray(classify(lo, lo + size), dtype=np.int8)
        evaluations += len(index)
        split = (lab == BOUNDARY) if lev < tree.depth else np.zeros(len(lab), dtype=bool)
        levels.append(np.full(int((~split).sum()), lev, dtype=np.int8))
        indices.append(index[~split])
        labels.append(lab[~split])
        if tree.corner is not None:
            corners.append(np.full((int((~split).sum()), 2), -1, dtype=np.int8))
        index = index[split]
    return CellTree(
        box_lo=tree.box_lo,
        box_hi=tree.box_hi,
        depth=tree.depth,
        level=np.concatenate(levels),
        index=np.concatenate(indices),
        label=np.concatenate(labels),
        evaluations=evaluations,
        periodic=tree.periodic,
        corner=np.concatenate(corners) if tree.corner is not None else None,
    )


def pad_raster(dense: np.ndarray, periodic: tuple[bool, ...]) -> np.ndarray:
    """np.pad of `dense` by one cell per side, mode "wrap" along the periodic axes and -1 along
    the others, one axis after the other; in one buffer (one copy of the raster, not one per axis)."""
    n = dense.ndim
    out = np.full(tuple(s + 2 for s in dense.shape), -1, dtype=dense.dtype)
    out[(slice(1, -1),) * n] = dense
    for ax in range(n):
        if ax < len(periodic) and periodic[ax]:
            m = dense.shape[ax]
            to, at = [slice(None)] * n, [slice(None)] * n
            for dst, src in ((0, m), (m + 1, 1)):
                to[ax], at[ax] = dst, src
                out[tuple(to)] = out[tuple(at)]
    return out


def unique_rows(rows: np.ndarray, return_index: bool = False, return_inverse: bool = False) -> Any:
    """np.unique(rows, axis=0) for integer rows of non-negative entries (pairs of ids, cell
    indices), through one int64 key per row: a 1-D sort, where axis=0 sorts rows as bytes (several
    times slower). Same results, rows in the same (lexicographic) order."""
    rows = np.asarray(rows, dtype=np.int64)
    if rows.ndim != 2 or rows.shape[1] == 0 or len(rows) == 0:
        return np.unique(rows, axis=0, return_index=return_index, return_inverse=return_inverse)
    top = rows.max(axis=0).astype(np.int64) + 1
    bits = [int(t - 1).bit_length() for t in top]
    if sum(bits) > 62 or rows.min() < 0:
        return np.unique(rows, axis=0, return_index=return_index, return_inverse=return_inverse)
    key = np.zeros(len(rows), dtype=np.int64)
    for d, b in enumerate(bits):
        key = (key << b) | rows[:, d]
    _, first, inv = np.unique(key, return_index=True, return_inverse=True)
    out = rows[first]
    extra = ([first] if return_index else []) + ([inv.ravel()] if return_inverse else [])
    return (out, *extra) if extra else out


def connected_components(n: int, pairs: np.ndarray) -> np.ndarray:
    """Component label (smallest member id) of n nodes joined by `pairs`: scipy's components of
    the undirected graph (C, linear in nodes and pairs; the vectorised pointer jumping it replaced
    took seconds on a depth-8 sheet's millions of cells), each labelled by its first member."""
    if len(pairs) == 0 or n == 0:
        return np.arange(n, dtype=np.int64)
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components as components

    pairs = np.asarray(pairs)
    graph = coo_matrix((np.ones(len(pairs), dtype=np.int32), (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()
    _, label = components(graph, directed=False)
    first = np.unique(label, return_index=True)[1]  # labels are numbered in order of their first member
    return first[label].astype(np.int64)
