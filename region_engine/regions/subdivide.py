"""Finest cells split further only where a question is still open.

Splitting finest cells EXTRA more levels at once costs 2^(dim EXTRA) children a cell (1024 in
the plane at EXTRA = 5), although only the children along the cells' boundary curves are
undecided. Here each level's children are judged and only the open ones split again: a
decided child is kept whole (every descendant would say the same) or dropped (nothing it could
hold is asked for). Kept boxes are integer boxes at depth + extra, their real bounds computed
as the tree computes its cells' (box_lo + k * size, so boxes that share an integer face share
it exactly in floating point); `touching` finds the pairs that share a point as closed boxes
from the pixels along their borders.
"""

from __future__ import annotations

import collections
import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from ..paving.tree import CellTree

# (real lo, real hi) -> (flags: what is proven of each box, nonzero makes it a node;
# open: split it further, its children replacing it)
Judge = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Subdivision:
    """Kept boxes: integer lower corners `lo` and side `span` at level `level`, and their flags."""

    lo: np.ndarray  # (k, dim) int64
    span: np.ndarray  # (k,) int64
    flags: np.ndarray  # (k,) the judge's nonzero flags
    level: int  # depth + extra: the pixels' level
    box_lo: np.ndarray
    size: np.ndarray  # a pixel's side

    def bounds(self, rows: np.ndarray | slice = slice(None)) -> tuple[np.ndarray, np.ndarray]:
        lo, span = self.lo[rows], self.span[rows][:, None]
        return self.box_lo + lo * self.size, self.box_lo + (lo + span) * self.size


def refinements(tree: CellTree, cells: np.ndarray, extra: int, judge: Judge) -> Iterator[Subdivision]:
    """The tree's deepest cells `cells` split level by level, `extra` levels down, where the judge
    leaves a child open; the judge is asked once per child. After each level: the boxes kept so
    far and that level's open boxes with nonzero flags (what is proven of them holds already: a
    caller may stop there)."""
    dim = tree.dim
    level = tree.depth + extra
    size = (tree.box_hi - tree.box_lo) / 2**level
    child = np.asarray(list(itertools.product((0, 1), repeat=dim)), dtype=np.int64)
    idx = tree.index[np.asarray(cells, dtype=np.int64)].astype(np.int64)
    kept: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = [
        (np.zeros((0, dim), np.int64), np.zeros(0, np.int64), np.zeros(0, np.int8))
    ]

    def boxes(parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> Subdivision:
        lo, span, flags = (np.concatenate(x) for x in zip(*parts, strict=True))
        return Subdivision(lo, span, flags, level, tree.box_lo, size)

    if len(idx) == 0:  # no cells: the judge is not asked about an empty level
        yield boxes(kept)
        return
    for e in range(1, extra + 1):
        idx = (idx[:, None, :] * 2 + child[None]).reshape(-1, dim)
        span = 2 ** (extra - e)
        lo = idx * span
        flags, open_ = judge(tree.box_lo + lo * size, tree.box_lo + (lo + span) * size)
        open_ = open_ & (e < extra)
        closed, shown = (flags != 0) & ~open_, (flags != 0) & open_
        kept.append((lo[closed], np.full(int(closed.sum()), span), flags[closed]))
        yield boxes([*kept, (lo[shown], np.full(int(shown.sum()), span), flags[shown])])
        idx = idx[open_]
        if len(idx) == 0:
            return


def subdivide(tree: CellTree, cells: np.ndarray, extra: int, judge: Judge) -> Subdivision:
    """The boxes `refinements` keeps, all levels down."""
    return collections.deque(refinements(tree, cells, extra, judge), maxlen=1)[0]


def _border(lo: np.ndarray, span: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(box row, pixel) of every pixel on a box's border (a box of span 1 is one pixel)."""
    dim = lo.shape[1]
    rows, pix = [np.zeros(0, np.int64)], [np.zeros((0, dim), np.int64)]
    for s in np.unique(span):
        grid = np.asarray(list(itertools.product(range(int(s)), repeat=dim)), dtype=np.int64)
        off = grid[np.any((grid == 0) | (grid == s - 1), axis=1)]
        mine = np.flatnonzero(span == s)
        rows.append(np.repeat(mine, len(off)))
        pix.append((lo[mine][:, None, :] + off[None]).reshape(-1, dim))
    return np.concatenate(rows), np.concatenate(pix)


def outer_pixels(sub: Subdivision, wrap: tuple[bool, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(box row, pixel) of the pixels just outside each box that share a point with it: the border
    of the box grown by one pixel (periodic axes wrap; pixels beyond the workspace are left out)."""
    n = 2**sub.level
    rows, pix = _border(sub.lo - 1, sub.span + 2)
    for d in np.flatnonzero(wrap):
        pix[:, d] %= n
    ok = np.all((pix >= 0) & (pix < n), axis=1)
    rows, pix = rows[ok], pix[ok]
    if any(wrap) and len(sub.span) and sub.span.max() + 2 > n:  # a box about a turn wide meets itself
        lo, hi = sub.lo[rows], sub.lo[rows] + sub.span[rows][:, None]
        out = np.any((pix < lo) | (pix >= hi), axis=1)
        _, first = np.unique(_keys(pix[out], sub.level) * np.int64(len(sub.lo)) + rows[out], return_index=True)
        rows, pix = rows[out][first], pix[out][first]
    return rows, pix


def touching(sub: Subdivision, wrap: tuple[bool, ...]) -> np.ndarray:
    """Pairs (i, j), i < j, of kept boxes that share a point (closed boxes)."""
    rows, pix = _border(sub.lo, sub.span)
    if len(rows) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    key = _keys(pix, sub.level)
    order = np.argsort(key)
    sk = key[order]
    row, nb = outer_pixels(sub, wrap)
    nk = _keys(nb, sub.level)
    pos = np.minimum(np.searchsorted(sk, nk), len(sk) - 1)
    hit = sk[pos] == nk
    i, j = row[hit], rows[order[pos[hit]]]
    i, j = i[i != j], j[i != j]
    m = np.int64(len(sub.lo))
    pair = np.unique(np.minimum(i, j) * m + np.maximum(i, j))
    return np.stack([pair // m, pair % m], axis=1)


def _keys(pix: np.ndarray, level: int) -> np.ndarray:
    bits = level + 1
    key = np.zeros(len(pix), dtype=np.int64)
    for d in range(pix.shape[1]):
        key |= pix[:, d].astype(np.int64) << (bits * d)
    return key
