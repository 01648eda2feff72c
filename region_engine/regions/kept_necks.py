"""The neck proofs of a build, kept with the model for the plans (tasks/plan_cells.py).

In 3-D a build joins pieces of an aspect through necks thinner than a cell by refining corridors
(necks.py); the inside children of the proofs that joined are inside(sign) boxes of their sheet. A
plan whose ends are in different pieces of an aspect routes through them. Proving them again on a
plan's first use cost seconds inside a request, so the build keeps, per sheet, every such child and
its links (the closed boxes it touches: other children, the sheet's inside leaves), immutable, and
the model's cache saves them (persistence.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..paving.labels import INSIDE_NEG, INSIDE_POS
from ..paving.tree import CellTree, unique_rows


@dataclass(frozen=True, eq=False)
class NeckBoxes:
    """One sheet's kept neck children: box i is (level[i], index[i]) (below the deepest cells);
    its links are to[start[i]:start[i + 1]]: a child j > i, or -1 - leaf for an inside leaf of the
    sheet (each pair of touching closed boxes once)."""

    level: np.ndarray  # (k,) int8
    index: np.ndarray  # (k, dim) int32
    start: np.ndarray  # (k + 1,) int64
    to: np.ndarray  # (links,) int32

    def links(self) -> tuple[np.ndarray, np.ndarray]:
        """(child, to) per link, `to` as in the class docstring."""
        return np.repeat(np.arange(len(self.level)), np.diff(self.start)), np.asarray(self.to, np.int64)


def unique_boxes(found: list[tuple[np.ndarray, np.ndarray]], dim: int) -> tuple[np.ndarray, np.ndarray]:
    """The (level, index) boxes of neck proofs' inside children (corridors.Proof.inside), each
    once, sorted by level then index (int8 levels, int32 indices: a child is at most
    corridors.LEVELS below the deepest cells)."""
    level = np.concatenate([np.zeros(0, np.int64), *(np.asarray(lv, np.int64) for lv, _ in found)])
    index = np.concatenate([np.zeros((0, dim), np.int64), *(np.asarray(ix, np.int64) for _, ix in found)])
    rows = unique_rows(np.concatenate([level[:, None], index], axis=1))
    return rows[:, 0].astype(np.int8), np.ascontiguousarray(rows[:, 1:], dtype=np.int32)


def touching_boxes(
    tree: CellTree, leaves: np.ndarray, level: np.ndarray, index: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(child, other) pairs of touching closed boxes (diagonal too, periodic axes wrapped) between
    the children (level, index) and the tree's `leaves` (other < len(leaves): leaves[other]) or
    other children (other - len(leaves)), found from the children's side; pairs repeated."""
    n = len(leaves)
    lv = np.concatenate([tree.level[leaves].astype(np.int64), np.asarray(level, np.int64)])
    ix = np.concatenate([tree.index[leaves].astype(np.int64), np.asarray(index, np.int64)])
    depth = int(lv.max()) if len(lv) else tree.depth
    pieces = CellTree(tree.box_lo, tree.box_hi, depth, lv, ix, np.zeros(len(lv), np.int8), 0, tree.periodic)
    pairs = pieces.touching(np.arange(n, len(lv)), diagonal=True)
    return pairs[:, 0] - n, pairs[:, 1]


def keep_necks(tree: CellTree, found: list[tuple[np.ndarray, np.ndarray]]) -> NeckBoxes:
    """The sheet's neck children (aspects.sheet_components' `necks`) and their links, read-only."""
    level, index = unique_boxes(found, tree.dim)
    inside = np.flatnonzero((tree.label == INSIDE_POS) | (tree.label == INSIDE_NEG))
    kid, other = touching_boxes(tree, inside, level, index) if len(level) else (np.zeros(0, np.int64),) * 2
    n = len(inside)
    to_kid = other >= n
    a, b = np.minimum(kid[to_kid], other[to_kid] - n), np.maximum(kid[to_kid], other[to_kid] - n)
    a, b = a[a != b], b[a != b]
    src = np.concatenate([a, kid[~to_kid]])
    dst = np.concatenate([b, -1 - inside[other[~to_kid]]])
    span = len(tree.label) + len(level)  # dst + len(tree.label) in [0, span): one 1-D key per link
    key = np.unique(src * span + (dst + len(tree.label)))
    src, dst = key // span, key % span - len(tree.label)
    start = np.searchsorted(src, np.arange(len(level) + 1)).astype(np.int64)
    out = NeckBoxes(level, index, start, np.ascontiguousarray(dst, dtype=np.int32))
    for arr in (out.level, out.index, out.start, out.to):
        arr.setflags(write=False)
    return out
