"""Connected parts as aspect nodes: the leaves labelled connected(...) (labels.py).

Each non-empty valid part of a connected leaf, one per det A sign, is a node of its sheet's
aspect graph beside the inside leaves. A part joins every inside leaf of its sign that it
touches with no check: that leaf is valid over its closed box, so the shared face (edge,
corner) lies in the part, and the union of two connected sets sharing a point is connected.
Two parts join when a valid pose of that sign lies on their shared face (both parts then hold
it): the corner K either part retracts to (kept with the tree, CellTree.corner) on the face, or a
pose of a grid on it (its corners first) found valid. (The face's own certificate, over the face
as a degenerate box, would only add its K, a corner of the face: the grid has it.) A missed join
splits an aspect (the grid comparisons would show it); a join is never a guess.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..mechanisms.mechanism import Mechanism, WorkingMode, exact_sign
from ..paving.certify import certify_segments
from ..paving.labels import connected_signs, is_connected, label_sign
from ..paving.retraction import connected_parts, corner_poses
from ..paving.tree import CellTree, unique_rows

FACE_SAMPLES = 5  # per axis of a shared face (ends included), where its corners are invalid


def part_nodes(tree: CellTree) -> tuple[np.ndarray, np.ndarray]:
    """(leaf, sign) of every connected part: the + parts first, then the - parts."""
    conn = np.flatnonzero(is_connected(tree.label))
    has = connected_signs(tree.label[conn])
    leaf = np.concatenate([conn[has[:, 0]], conn[has[:, 1]]])
    sign = np.concatenate([np.ones(int(has[:, 0].sum()), np.int64), -np.ones(int(has[:, 1].sum()), np.int64)])
    return leaf, sign


def _node_of(tree: CellTree, inside: np.ndarray, part_leaf: np.ndarray, part_sign: np.ndarray) -> np.ndarray:
    """(leaves, 2) [leaf, + / -] -> aspect-graph node: inside leaf i is node i, part p is node
    len(inside) + p; -1 where a leaf has no valid set of that sign."""
    node = np.full((len(tree.label), 2), -1, dtype=np.int64)
    node[inside, np.where(label_sign(tree.label[inside]) > 0, 0, 1)] = np.arange(len(inside))
    node[part_leaf, np.where(part_sign > 0, 0, 1)] = len(inside) + np.arange(len(part_leaf))
    return node


def _integer_boxes(tree: CellTree, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Leaves as integer boxes of the deepest cells' grid (exact)."""
    span = (np.int64(1) << (tree.depth - tree.level[ids].astype(np.int64)))[:, None]
    lo = tree.index[ids].astype(np.int64) * span
    return lo, lo + span


def _seam_shift(tree: CellTree, boxes_a: tuple, boxes_b: tuple) -> np.ndarray:
    """(k, n) integer shift taking leaf b (its `_integer_boxes`) to its copy touching leaf a (whole
    periods on periodic axes)."""
    (lo_a, hi_a), (lo_b, hi_b) = boxes_a, boxes_b
    out = np.zeros_like(lo_a)
    n = np.int64(1) << tree.depth
    for d in np.flatnonzero(tree.periodic):
        out[:, d] = n * np.round(((lo_a[:, d] + hi_a[:, d]) - (lo_b[:, d] + hi_b[:, d])) / (2.0 * n)).astype(np.int64)
    return out


def face_joins(
    mech: Mechanism, mode: WorkingMode, tree: CellTree, a: np.ndarray, b: np.ndarray, sign: np.ndarray
) -> np.ndarray:
    """Which touching pairs of connected leaves (a[i], b[i]) share a valid pose of sign[i]: the
    corner K a part retracts to on the shared face, else a corner of the face valid, else a pose
    of a FACE_SAMPLES grid on it (cheapest first)."""
    boxes_a, boxes_b = _integer_boxes(tree, a), _integer_boxes(tree, b)  # once: the faces and corners read them
    shift = _seam_shift(tree, boxes_a, boxes_b)
    f_lo, f_hi = np.maximum(boxes_a[0], boxes_b[0] + shift), np.minimum(boxes_a[1], boxes_b[1] + shift)
    out = np.zeros(len(a), dtype=bool)
    if tree.corner is not None:  # a part's own corner K (a valid pose) on the face: no more to do
        col = np.where(sign > 0, 0, 1)
        for leaf, (l_lo, l_hi), off in ((a, boxes_a, 0), (b, boxes_b, shift)):  # the face is in a's frame
            code = tree.corner[leaf, col]
            k = np.where((code[:, None] >> np.arange(tree.dim)) & 1, l_hi, l_lo) + off
            out |= (code >= 0) & np.all((k >= f_lo) & (k <= f_hi), axis=1)
    for n in (2, FACE_SAMPLES):  # (the face's own certificate would add nothing: its K is a corner)
        todo = np.flatnonzero(~out)
        out[todo] = _lattice_sampled(mech, mode, tree, f_lo[todo], f_hi[todo], sign[todo], n)
    return out


def _lattice_sampled(
    mech: Mechanism, mode: WorkingMode, tree: CellTree, f_lo: np.ndarray, f_hi: np.ndarray, sign: np.ndarray, n: int
) -> np.ndarray:
    """Faces [f_lo, f_hi] (on the deepest cells' integer grid) on which a pose of an n-per-axis grid
    (ends included; one value along a flat axis) is valid with det A of the sign. The grid's poses
    lie on a lattice of n - 1 points per deepest cell, where neighbouring faces share many (corners,
    edges): each lattice pose is checked once (across a periodic seam, as its copy in the box)."""
    out = np.zeros(len(f_lo), dtype=bool)
    if len(f_lo) == 0:
        return out
    scale = np.int64(max(n - 1, 1))  # lattice units per deepest cell, so that the grid is integral
    flat = f_lo == f_hi
    period = (np.int64(1) << tree.depth) * scale
    wrap = np.asarray(tree.periodic)
    code = flat @ (np.int64(1) << np.arange(tree.dim, dtype=np.int64))  # which axes are flat, as bits
    for c in np.unique(code):  # (np.unique(flat, axis=0) sorts rows as records: seconds at depth 8)
        rows = np.flatnonzero(code == c)
        axes = flat[rows[0]]
        frac = np.asarray(list(itertools.product(*[[0] if f else range(n) for f in axes])), dtype=np.int64)
        pts = f_lo[rows, None, :] * scale + frac[None] * (f_hi - f_lo)[rows, None, :]
        pts = np.where(wrap, np.mod(pts, period), pts).reshape(-1, tree.dim)
        uniq, inv = unique_rows(pts - pts.min(axis=0), return_inverse=True)
        uniq = uniq + pts.min(axis=0)
        size = (tree.box_hi - tree.box_lo) / (2**tree.depth * scale)
        got = np.empty(len(uniq), dtype=np.int8)
        for start in range(0, len(uniq), 65536):
            got[start : start + 65536] = exact_sign(mech, tree.box_lo + uniq[start : start + 65536] * size, mode)
        out[rows] = (got[inv].reshape(len(rows), -1) == sign[rows, None]).any(axis=1)
    return out


def leaf_corners(tree: CellTree, leaf: np.ndarray, col: np.ndarray) -> np.ndarray:
    """The poses (k, n) onto which the parts (leaf[i], sign column col[i]) retract, as the tree's
    `settle` proved them (CellTree.corner); NaN where the tree does not keep them."""
    if tree.corner is None:
        return np.full((len(leaf), tree.dim), np.nan)
    return corner_poses(*tree.bounds(leaf), tree.corner[leaf, col])


def part_edges(
    mech: Mechanism,
    mode: WorkingMode,
    tree: CellTree,
    inside: np.ndarray,
    pairs: np.ndarray,
    kept: dict | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(leaf, sign, edges) of the sheet's connected parts: nodes numbered after the inside
    leaves (node len(inside) + p is part p), edges between nodes (inside-part and part-part)
    from `pairs`, touching leaf pairs holding every pair among inside and connected leaves.
    `kept`: face_joins' answers of a build so far (a sheet's components found again after its
    orphan parts are split ask again for nearly every pair)."""
    leaf, sign = part_nodes(tree)
    node = _node_of(tree, inside, leaf, sign)
    edges = [np.zeros((0, 2), dtype=np.int64)]
    conn = is_connected(tree.label)
    for col, s in enumerate((1, -1)):
        i, j = node[pairs[:, 0], col], node[pairs[:, 1], col]
        both = (i >= 0) & (j >= 0)
        mixed = both & (conn[pairs[:, 0]] != conn[pairs[:, 1]])
        edges.append(np.stack([i[mixed], j[mixed]], axis=1))
        twin = pairs[both & conn[pairs[:, 0]] & conn[pairs[:, 1]]]
        twin = unique_rows(np.sort(twin, axis=1))
        ok = _kept_face_joins(mech, mode, tree, twin[:, 0], twin[:, 1], s, kept)
        edges.append(node[twin[ok], col].reshape(-1, 2))
    return leaf, sign, np.concatenate(edges)


class KeptJoins:
    """face_joins' answers of one sheet's pairs of one sign (`_kept_face_joins`): per pair one key
    for each leaf (its cell and the corner its part retracts to, `_leaf_keys`) and the answer."""

    __slots__ = ("keys", "values")

    def __init__(self) -> None:
        self.keys = np.zeros((0, 2), dtype=np.int64)
        self.values = np.zeros(0, dtype=bool)

    def __len__(self) -> int:
        return len(self.values)

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        """The kept answer of each pair key (k, 2): 1 / 0, or -1 where none is kept. Vectorised:
        the two columns ranked over kept and asked keys together, so that a pair is one int64."""
        got = np.full(len(keys), -1, dtype=np.int8)
        if len(self.values) == 0 or len(keys) == 0:
            return got
        both = np.concatenate([self.keys, keys])
        _, ra = np.unique(both[:, 0], return_inverse=True)
        ub, rb = np.unique(both[:, 1], return_inverse=True)
        pair = ra.ravel() * np.int64(len(ub)) + rb.ravel()
        have, asked = pair[: len(self.keys)], pair[len(self.keys) :]
        order = np.argsort(have)
        pos = np.minimum(np.searchsorted(have[order], asked), len(have) - 1)
        hit = have[order][pos] == asked
        got[hit] = self.values[order][pos[hit]]
        return got

    def add(self, keys: np.ndarray, values: np.ndarray) -> None:
        self.keys = np.concatenate([self.keys, keys])
        self.values = np.concatenate([self.values, values.astype(bool)])


def _leaf_keys(tree: CellTree, leaf: np.ndarray, corner: np.ndarray) -> np.ndarray | None:
    """One int64 per leaf: its level, the corner code + 1 (0: none) and its cell index, packed
    (depth bits per axis: 3-D trees up to depth 17); None where a tree's leaves do not fit."""
    bits = tree.depth
    corner_bits = tree.dim + 1
    if bits * tree.dim + corner_bits + int(tree.depth).bit_length() > 63:
        return None
    key = tree.level[leaf].astype(np.int64)
    key = (key << corner_bits) | (corner[leaf].astype(np.int64) + 1)
    for d in range(tree.dim):
        key = (key << bits) | tree.index[leaf, d].astype(np.int64)
    return key


def _kept_face_joins(
    mech: Mechanism, mode: WorkingMode, tree: CellTree, a: np.ndarray, b: np.ndarray, sign: int, kept: dict | None
) -> np.ndarray:
    """face_joins of pairs of one sign, each pair's answer kept in `kept` (None: none kept; nor for
    a tree too deep for `_leaf_keys`): it depends only on the two leaves' cells and the corners their
    parts of the sign retract to."""
    col = 0 if sign > 0 else 1
    corner = tree.corner[:, col] if tree.corner is not None else np.full(len(tree.label), -1, dtype=np.int8)
    key_a = None if kept is None else _leaf_keys(tree, a, corner)
    if kept is None or key_a is None:  # (None for one leaf of a tree: for all of them)
        return face_joins(mech, mode, tree, a, b, np.full(len(a), sign))
    keys = np.stack([key_a, _leaf_keys(tree, b, corner)], axis=1)
    mine = kept.setdefault((mode, sign, tree.depth, tree.box_lo.tobytes(), tree.box_hi.tobytes()), KeptJoins())
    got = mine.lookup(keys)
    todo = np.flatnonzero(got < 0)
    if len(todo):
        new = face_joins(mech, mode, tree, a[todo], b[todo], np.full(len(todo), sign))
        got[todo] = new
        mine.add(keys[todo], new)
    return got > 0


SMALL = 64  # components of at most this many inside leaves link their parts by segments ...
REACH = 8  # ... to inside leaves of other components within this many deepest cells of the part's pose
CANDIDATES = 3  # nearest such leaves tried per part
INSET = 0.05  # a segment ends this far (in widths of its leaf) inside the leaf


def _corners(
    mech: Mechanism,
    mode: WorkingMode,
    tree: CellTree,
    part_leaf: np.ndarray,
    part_sign: np.ndarray,
    out: np.ndarray,
    parts: np.ndarray,
) -> None:
    """Fill out[p] for the parts p not yet filled: the valid pose each part retracts to."""
    parts = parts[np.isnan(out[parts]).any(axis=1)]
    if len(parts):
        out[parts] = leaf_corners(tree, part_leaf[parts], np.where(part_sign[parts] > 0, 0, 1))
        parts = parts[np.isnan(out[parts]).any(axis=1)]
    if len(parts):  # not kept with the tree (a tree loaded from a cache): prove the leaves again
        _, at = connected_parts(mech, *tree.bounds(part_leaf[parts]), mode, corners=True)
        out[parts] = at[np.arange(len(parts)), np.where(part_sign[parts] > 0, 0, 1)]


def part_joins(
    mech: Mechanism,
    mode: WorkingMode,
    tree: CellTree,
    inside: np.ndarray,
    comp: np.ndarray,
    part_leaf: np.ndarray,
    part_sign: np.ndarray,
) -> np.ndarray:
    """Node pairs that a certified segment links (certify.py): from the valid pose a part of a
    small component retracts to (`connected_parts`' corner, in the part) to a nearby inside leaf
    of its sign (ending INSET inside it) or to another part's corner, in another component. A
    part crossed by a boundary band may touch no node of its aspect, only boundary leaves."""
    n_in = len(inside)
    sizes = np.bincount(comp[:n_in], minlength=len(comp))
    small = np.flatnonzero(sizes[comp[n_in:]] <= SMALL)
    if len(small) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    part_corner = np.full((len(part_leaf), tree.dim), np.nan)  # filled for segment ends only
    _corners(mech, mode, tree, part_leaf, part_sign, part_corner, small)
    small = small[np.isfinite(part_corner[small]).all(axis=1)]
    if len(small) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    node = _node_of(tree, inside, part_leaf, part_sign)
    pose = part_corner[small]
    n = 2**tree.depth
    width = tree.box_hi - tree.box_lo
    rel = (tree.wrap(pose) - tree.box_lo) / width
    idx = np.clip(np.floor(rel * n).astype(np.int64), 0, n - 1)
    offs = np.asarray(list(itertools.product(range(-REACH, REACH + 1), repeat=tree.dim)))
    nb = (idx[:, None, :] + offs[None]).reshape(-1, tree.dim)
    row = np.repeat(np.arange(len(small)), len(offs))
    tree.wrap_cells(nb, tree.depth)
    ok = np.all((nb >= 0) & (nb < n), axis=1)
    leaf, row = tree.deepest_leaves(nb[ok]), row[ok]
    col = np.where(part_sign[small[row]] > 0, 0, 1)
    other = np.where(leaf >= 0, node[np.maximum(leaf, 0), col], -1)
    hit = other >= 0
    hit[hit] = comp[other[hit]] != comp[n_in + small[row[hit]]]
    pair = unique_rows(np.stack([row[hit], other[hit]], axis=1))
    if len(pair) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    row, other = pair[:, 0], pair[:, 1]
    start = pose[row]
    is_part = other >= n_in
    _corners(mech, mode, tree, part_leaf, part_sign, part_corner, np.unique(other[is_part] - n_in))
    is_part_ok = ~is_part | np.isfinite(part_corner[np.maximum(other - n_in, 0)]).all(axis=1)
    row, other, start, is_part = row[is_part_ok], other[is_part_ok], start[is_part_ok], is_part[is_part_ok]
    end = np.empty_like(start)
    end[is_part] = part_corner[other[is_part] - n_in]
    l_lo, l_hi = tree.bounds(inside[other[~is_part]])
    pad = INSET * (l_hi - l_lo)
    mid = 0.5 * (l_lo + l_hi)
    end[~is_part] = mid
    for d in np.flatnonzero(tree.periodic):  # the target's copy nearest the pose
        shift = width[d] * np.round((end[:, d] - start[:, d]) / width[d])
        end[:, d] -= shift
        l_lo[:, d] -= shift[~is_part]
        l_hi[:, d] -= shift[~is_part]
    end[~is_part] = np.clip(start[~is_part], l_lo + pad, l_hi - pad)
    dist = np.linalg.norm((end - start) / width, axis=1)
    order = np.lexsort((dist, row))
    row, other, start, end = row[order], other[order], start[order], end[order]
    rank = np.arange(len(row)) - np.searchsorted(row, row)
    out, done = [], np.zeros(len(small), dtype=bool)
    for r in range(CANDIDATES):
        now = np.flatnonzero((rank == r) & ~done[row])
        if len(now) == 0:
            break
        good = now[certify_segments(mech, mode, part_sign[small[row[now]]], start[now], end[now])]
        done[row[good]] = True
        out.append(np.stack([n_in + small[row[good]], other[good]], axis=1))
    return np.concatenate(out) if out else np.zeros((0, 2), dtype=np.int64)
