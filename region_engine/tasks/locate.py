"""Point location: every configuration of each point, with its aspect and R_j.

A configuration is certified when its point's cell is an inside cell of its sheet, or a
connected cell (labels.py), whose valid part of the configuration's det A sign is connected
and so lies in one aspect.
Near a boundary it is resolved by a local exact check instead: a certified straight
segment (certify.py) from the point to a nearby inside cell of the same sheet and sign (or a
connected cell with a part of that sign: the segment's end lies in the part)
(ending just inside that cell, at its point nearest to the point: the shortest segment is
proven soonest) proves that both lie in one aspect. What neither settles is reported unresolved.
Neighbours wrap across a periodic axis (the platform angle phi over a full turn): a cell
on the other side of the seam is reached by a segment to its copy shifted by the period.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import QueryError
from ..mechanisms.mechanism import angular_joints
from ..paving.certify import certify_segments_by_mode
from ..paving.labels import label_sign
from ..paving.tree import CellTree
from ..regions.model import RegionModel
from .warmth import warmed

REACH = 3  # cells around a point searched for a cell to link to (nearest first: farther
# rings are searched only for the configurations the nearer ones leave without one)
CANDIDATES = 3  # nearest such cells tried
GROUP_LOOKUPS = 32_768  # neighbour lookups per call of the candidates' search, when rings are merged
INSET = 0.05  # a segment ends this far (in widths of its cell) inside the cell it links to
AT_ONCE = 32  # configurations up to which all their candidates are certified in one call, with
AT_ONCE_LOOKAHEAD = 512  # this look-ahead budget (paving/certify.py): an enclosure call costs as much
# as some 500 boxes (the Delta's and the five-bar's alike), so for a few segments fewer calls win;
# past AT_ONCE every configuration's nearest candidate first, then where it failed all the others at
ROUNDS_LOOKAHEAD = 256  # once (most of those fail: one call instead of one per rank), this look-ahead
CERTIFIED, LOCAL_CHECK, UNRESOLVED = "cell", "local-check", "unresolved"


@dataclass(frozen=True)
class Location:
    """Arrays over (point, working mode): the working modes in the model's order."""

    valid: np.ndarray  # configuration exists, joints in limits, det A != 0
    joints: np.ndarray  # (k, modes, legs)
    det_sign: np.ndarray  # (k, modes) +1/-1, 0 where not valid
    aspect: np.ndarray  # (k, modes) aspect index, -1 where none or unresolved
    certified: np.ndarray  # (k, modes) the point's own cell proves the aspect


@dataclass(frozen=True)
class _Sheets:
    """Every sheet's leaves in one numbering (sheet s's leaf i is offset[s] + i), so a few
    vectorised lookups serve all working modes at once (small queries are numpy-call bound).

    A leaf is found by reads, not searches (a binary search of millions of keys costs a cache
    miss a step): a coarse raster at level lev0 and, under each of its cells that is finer, a
    dense block of the cells of level lev1 (the deepest level for which all blocks fit in
    MAX_BLOCK_CELLS); only leaves deeper still are searched, in their own tree's lookups."""

    offset: np.ndarray  # (W,) first global id of each sheet
    aspect: np.ndarray  # (leaves,) aspect index, -1 if none
    sign: np.ndarray  # (leaves,) +1 / -1 for inside(+/-) leaves, else 0
    part: np.ndarray | None  # (leaves, 2) aspect of a connected leaf's + / - part, -1 if none; None: no such leaf
    raster: np.ndarray  # (W, R, ..., R) at level lev0: global leaf id, or -2 - block where finer
    blocks: np.ndarray  # (blocks or 1, 2^(dim (lev1 - lev0))) global leaf id at level lev1, -1 finer
    trees: tuple[CellTree, ...]  # the sheets' trees: their per-level lookups below lev1
    lev1: int
    near: np.ndarray  # (W, 2, C, ..., C) at level depth - NEAR_SHIFT: a target leaf of sign +, - meets the cell

    def may_find(self, sheet: np.ndarray, index: np.ndarray, sign: np.ndarray) -> np.ndarray:
        """False where no target leaf of sheet[i] for sign[i] meets the cells within REACH of
        deepest-level cell index[i] (read from `near`: the coarse cells of index +- REACH and
        index itself on each axis hold them all, as a coarse cell is at least REACH wide)."""
        tree = self.trees[0]
        n, shift = 2**tree.depth, tree.depth - _near_level(tree.depth)
        out = np.zeros(len(index), dtype=bool)
        half = np.where(sign > 0, 0, 1)
        for step in itertools.product((-REACH, 0, REACH), repeat=tree.dim):
            cell = index + np.asarray(step)
            cell = tree.wrap_cells(cell, tree.depth)
            cell = np.clip(cell, 0, n - 1) >> shift
            out |= self.near[(sheet, half, *cell.T)]
        return out

    def target(self, leaf: np.ndarray, sign: np.ndarray) -> np.ndarray:
        """The aspect global leaf leaf[i] proves for a valid pose of det A sign sign[i] in it (the
        pose located, or a certified segment's end): the leaf's, if inside of that sign; its
        part's of that sign, if connected (parts.py); else -1."""
        safe = np.maximum(leaf, 0)
        out = np.where((leaf >= 0) & (self.sign[safe] == sign), self.aspect[safe], -1)
        if self.part is not None:
            part = self.part[safe, np.where(sign > 0, 0, 1)]
            out = np.where((out < 0) & (leaf >= 0), part, out)
        return out

    def containing(self, sheet: np.ndarray, index: np.ndarray) -> np.ndarray:
        """Global id of the leaf of sheet[i] holding deepest-level cell index[i] (CellTree.containing
        for many sheets at once); -1 if none."""
        depth, lev1 = self.trees[0].depth, self.lev1
        lev0 = self.raster.shape[1].bit_length() - 1
        top = index >> (depth - lev0)
        out = self.raster.reshape(-1).take(_flat(top, lev0, sheet)).astype(np.int64)
        fine = np.flatnonzero(out < 0)
        if len(fine) and lev1 > lev0:
            cell = (index[fine] >> (depth - lev1)) - (top[fine] << (lev1 - lev0))  # within its block
            at = (-2 - out[fine]) * self.blocks.shape[1] + _flat(cell, lev1 - lev0)
            out[fine] = self.blocks.reshape(-1).take(at)
        out[out < -1] = -1
        for lev in range(depth, lev1, -1):  # below the blocks (models too large for them): search
            todo = np.flatnonzero(out < 0)
            if len(todo) == 0:
                break
            for s in np.unique(sheet[todo]):
                mine = todo[sheet[todo] == s]
                local = self.trees[s].find(lev, index[mine] >> (depth - lev))
                out[mine] = np.where(local >= 0, local + self.offset[s], -1)
        return out


MAX_BLOCK_CELLS = 1 << 22  # cells in all blocks of a model at most (int32: 16 MB)
NEAR_SHIFT = max(REACH - 1, 0).bit_length()  # `near` cells are 2^NEAR_SHIFT >= REACH deepest cells wide


def _near_level(depth: int) -> int:
    return max(depth - NEAR_SHIFT, 0)


def _near_mask(trees: list[CellTree], target: Callable[[np.ndarray, np.ndarray], np.ndarray],
               offset: np.ndarray) -> np.ndarray:  # fmt: skip
    """_Sheets.near: per sheet and sign, the cells of level depth - NEAR_SHIFT that a target leaf
    meets (a leaf at that level or deeper marks its ancestor, a coarser one every cell under it)."""
    depth, dim = trees[0].depth, trees[0].dim
    lev = _near_level(depth)
    near = np.zeros((len(trees), 2) + (2**lev,) * dim, dtype=bool)
    for s, tree in enumerate(trees):
        ids = np.arange(len(tree.label)) + offset[s]
        for half, sign in enumerate((1, -1)):
            mine = np.flatnonzero(target(ids, np.full(len(ids), sign)) >= 0)
            level, index = tree.level[mine], tree.index[mine].astype(np.int64)
            deep = level >= lev
            cells = [index[deep] >> (level[deep] - lev)[:, None]]
            for up in np.unique(level[~deep]):
                at = index[level == up] << (lev - up)
                off = np.asarray(list(itertools.product(range(2 ** (lev - up)), repeat=dim)), dtype=np.int64)
                cells.append((at[:, None, :] + off[None]).reshape(-1, dim))
            near[s, half][tuple(np.concatenate(cells).T)] = True
    return near


def _flat(cell: np.ndarray, levels: int, lead: np.ndarray | None = None) -> np.ndarray:
    """Row-major offset of cell indices within a block of side 2^levels (after a leading index)."""
    out = np.zeros(len(cell), dtype=np.int64) if lead is None else lead.astype(np.int64)
    for d in range(cell.shape[1]):
        out = out * 2**levels + cell[:, d]
    return out


def _sheets_of(model: RegionModel) -> _Sheets:
    trees = model.trees
    sizes = [len(t.label) for t in trees]
    offset = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    kind = np.int32 if sum(sizes) < 2**31 else np.int64
    raster = np.stack([np.where(t._raster[0] >= 0, t._raster[0] + o, -1) for t, o in zip(trees, offset, strict=True)])
    depth, dim = trees[0].depth, trees[0].dim
    lev0 = raster.shape[1].bit_length() - 1
    finer = raster < 0
    n_blocks = int(finer.sum())
    lev1 = lev0
    while lev1 < depth and n_blocks * 2 ** (dim * (lev1 + 1 - lev0)) <= MAX_BLOCK_CELLS:
        lev1 += 1
    raster[finer] = -2 - np.arange(n_blocks)
    rows = max(n_blocks, 1) if lev1 > lev0 else 1  # one spare: no block
    blocks = np.full((rows, 2 ** (dim * (lev1 - lev0))), -1, dtype=kind)
    for lev in range(lev0 + 1, lev1 + 1):
        for s, t in enumerate(trees):
            mine = np.flatnonzero(t.level == lev)
            n = 2 ** (lev1 - lev)  # the leaf covers n^dim cells of level lev1
            off = np.asarray(list(itertools.product(range(n), repeat=dim)), dtype=np.int64)
            cell = ((t.index[mine].astype(np.int64) << (lev1 - lev))[:, None, :] + off[None]).reshape(-1, dim)
            top = cell >> (lev1 - lev0)
            row = -2 - raster[(np.full(len(cell), s), *top.T)]
            blocks[row, _flat(cell - (top << (lev1 - lev0)), lev1 - lev0)] = np.repeat(mine + offset[s], len(off))
    part = None
    if any(len(p) for p in model.part_of):
        part = np.concatenate(
            [p if len(p) else np.full((len(t.label), 2), -1) for p, t in zip(model.part_of, trees, strict=True)]
        )
    sheets = _Sheets(
        offset=offset,
        part=part,
        aspect=np.concatenate(model.aspect_of),
        sign=np.concatenate([label_sign(t.label) for t in trees]).astype(np.int8),
        raster=raster.astype(kind),
        blocks=blocks,
        trees=tuple(trees),
        lev1=lev1,
        near=np.zeros(0, dtype=bool),
    )
    return dataclasses.replace(sheets, near=_near_mask(trees, sheets.target, offset))


_SHEETS: weakref.WeakKeyDictionary[RegionModel, _Sheets] = weakref.WeakKeyDictionary()
_SHEETS_LOCK = threading.Lock()


def _sheets(model: RegionModel) -> _Sheets:
    """The model's _Sheets, built on first use outside the lock (a build takes up to a second and
    must not hold up other models' first calls; two threads may both build one, the first kept)."""
    with _SHEETS_LOCK:
        found = _SHEETS.get(model)
    if found is None:
        built = _sheets_of(model)
        with _SHEETS_LOCK:
            found = _SHEETS.setdefault(model, built)
    return found


@functools.cache
def _offsets(dim: int, reach: int) -> np.ndarray:
    """Offsets to the cells at most `reach` out (the cell itself left out), nearest first."""
    cube = sorted(itertools.product(range(-reach, reach + 1), repeat=dim), key=lambda o: sum(x * x for x in o))
    out = np.asarray(cube[1:])
    out.setflags(write=False)  # shared by every call
    return out


def _candidates(
    tree: CellTree, sheets: _Sheets, cols: np.ndarray, idx: np.ndarray, sign: np.ndarray, need: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(configuration, global leaf, rank, periods crossed per axis): the `need` nearest distinct
    target leaves (`_Sheets.target`: inside of the configuration's sign, or connected with a part
    of it) of the configuration's sheet among the cells around deepest-level
    cell idx[i], nearest offset first; a periodic axis wraps. Offsets are searched a few rings
    (squared lengths) at a time, up to GROUP_LOOKUPS lookups a call, only for the configurations
    with fewer than `need` so far, and not at all where no target leaf meets the coarse cells
    about the configuration (`_Sheets.may_find`): the same leaves as one search of all."""
    n = 2**tree.depth
    offs = _offsets(tree.dim, REACH)
    ring = (offs**2).sum(axis=1)  # ascending
    ends = np.flatnonzero(np.diff(np.append(ring, -1)))  # last offset of each ring
    active = np.flatnonzero(sheets.may_find(cols, idx, sign))  # the others would find none
    none = np.zeros(0, dtype=np.int64)
    found_row, found_leaf, found_at, found_turns = [none], [none], [none], [np.zeros((0, tree.dim), dtype=np.int64)]
    seen, count = np.zeros(0, dtype=np.int64), np.zeros(len(idx), dtype=np.int64)
    start = 0
    while start < len(offs) and len(active):
        fits = ends[(ends + 1 - start) * len(active) <= GROUP_LOOKUPS]
        stop = int(fits[-1]) + 1 if len(fits) and fits[-1] >= start else int(ends[ends >= start][0]) + 1
        at, start = np.arange(start, stop), stop
        raw = (idx[active][:, None, :] + offs[at][None]).reshape(-1, tree.dim)
        nb = tree.wrap_cells(raw.copy(), tree.depth)
        row = np.repeat(active, len(at))
        pos = np.tile(at, len(active))
        ok = np.all((nb >= 0) & (nb < n), axis=1)
        nb, row, pos, raw = nb[ok], row[ok], pos[ok], raw[ok]
        leaf = sheets.containing(cols[row], nb)
        hit = sheets.target(leaf, sign[row]) >= 0
        found_row.append(row[hit])
        found_leaf.append(leaf[hit])
        found_at.append(pos[hit])
        found_turns.append((raw[hit] - nb[hit]) // n)  # periods crossed to reach the cell
        if need == 1:  # any leaf found will do
            count = count + np.bincount(row[hit], minlength=len(idx))
        else:
            seen = np.unique(np.concatenate([found_row[-1] * len(sheets.sign) + found_leaf[-1], seen]))
            count = np.bincount(seen // len(sheets.sign), minlength=len(idx))  # distinct leaves found
        active = active[count[active] < need]
        if len(active) == 0:
            break
    row, leaf, at = np.concatenate(found_row), np.concatenate(found_leaf), np.concatenate(found_at)
    turns = np.concatenate(found_turns)
    order = np.lexsort((at, row))
    row, leaf, turns = row[order], leaf[order], turns[order]
    _, first = np.unique(row * len(sheets.sign) + leaf, return_index=True)  # first occurrence: nearest
    first = np.sort(first)
    row, leaf, turns = row[first], leaf[first], turns[first]
    rank = np.arange(len(row)) - np.searchsorted(row, row)
    keep = rank < need
    return row[keep], leaf[keep], rank[keep], turns[keep]


def _resolve(
    model: RegionModel, sheets: _Sheets, rows: np.ndarray, cols: np.ndarray, points: np.ndarray, sign: np.ndarray
) -> np.ndarray:
    """Aspect of each uncertified, valid configuration (point rows[i], sheet cols[i]) by a certified
    segment to an inside cell of its sheet and sign (or a connected cell's part of that sign), -1
    where none is proven.

    All sheets at once: neighbours looked up in the sheets' common leaf numbering, candidates
    certified nearest first (the nearest success wins: each configuration's nearest candidate,
    then where it failed all the others in one call, the nearest success kept; up to AT_ONCE
    configurations, all candidates in one call: the same answer in fewer enclosure calls), every
    sheet's segments in one bisection."""
    return _links(model, sheets, rows, cols, points, sign)[0]


def _links(
    model: RegionModel, sheets: _Sheets, rows: np.ndarray, cols: np.ndarray, points: np.ndarray, sign: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`_resolve`'s aspects, with the global leaf each certified segment ends in and its end (the
    segment points[rows[i]] -> end[i] is proven; leaf -1 and end NaN where none is)."""
    out = np.full(len(rows), -1, dtype=np.int64)
    leaves = np.full(len(rows), -1, dtype=np.int64)
    ends = np.full((len(rows), points.shape[1]), np.nan)
    if len(rows) == 0:
        return out, leaves, ends
    tree = model.trees[0]  # every sheet's tree spans the same box and depth
    n = 2**tree.depth
    rel = (points[rows] - tree.box_lo) / (tree.box_hi - tree.box_lo)
    idx = np.clip(np.floor(rel * n).astype(np.int64), 0, n - 1)
    if len(rows) <= AT_ONCE:  # few: every candidate in one certification, the nearest proven one kept
        rounds, lookahead = ((0, CANDIDATES),), AT_ONCE_LOOKAHEAD
    else:  # the nearest candidate; where it failed, all the others
        rounds, lookahead = ((0, 1), (1, CANDIDATES)), ROUNDS_LOOKAHEAD
    check = _pose_check(model)
    todo = np.arange(len(rows))
    for first, last in rounds:
        if len(todo) == 0:
            break
        row, leaf, rank, turns = _candidates(tree, sheets, cols[todo], idx[todo], sign[todo], last)
        take = (rank >= first) & (rank < last)
        row, leaf, turns = todo[row[take]], leaf[take], turns[take]  # by row, nearest first
        if len(row) == 0:
            break
        sheet = cols[row]
        p0 = points[rows[row]]
        end = _near_ends(model, sheets, sheet, leaf, turns, p0)
        good = np.flatnonzero(certify_segments_by_mode(model.mechanism, model.modes, sheet, sign[row], p0, end,
                                                       lookahead, witness=check))  # fmt: skip
        good = good[np.unique(row[good], return_index=True)[1]]  # each configuration's nearest
        out[row[good]] = sheets.target(leaf[good], sign[row[good]])
        leaves[row[good]], ends[row[good]] = leaf[good], end[good]
        todo = np.setdiff1d(row, row[good])
    return out, leaves, ends


def anchor(
    model: RegionModel, points: np.ndarray, sheet: np.ndarray, sign: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """How each valid configuration (points[i] in sheet[i], det A sign sign[i]) reaches the model's
    cells: (aspect, sheet-local leaf, end). The point's own leaf when it proves the aspect (end =
    the point); else locate's local check, a certified segment points[i] -> end[i] into a target
    leaf (end in the points' frame: a periodic coordinate is not taken modulo its period);
    aspect -1, leaf -1 and end NaN where neither settles it."""
    p = np.asarray(points, dtype=float).reshape(-1, model.mechanism.dim)
    sheet, sign = np.asarray(sheet, dtype=np.int64), np.asarray(sign, dtype=np.int64)
    wrapped = model.trees[0].wrap(p)
    sheets = _sheets(model)
    inside, idx = model.trees[0].cell_index(wrapped)
    leaf = np.full(len(p), -1, dtype=np.int64)
    leaf[inside] = sheets.containing(sheet[inside], idx)
    aspect = sheets.target(leaf, sign)
    end = np.where((aspect >= 0)[:, None], p, np.nan)
    rows = np.flatnonzero(aspect < 0)
    found, far, ends = _links(model, sheets, rows, sheet[rows], wrapped, sign[rows])
    aspect[rows], leaf[rows] = found, far
    end[rows] = ends + (p[rows] - wrapped[rows])  # back to the points' frame
    local = np.where(leaf >= 0, leaf - sheets.offset[sheet], -1)
    return aspect, local, end


def _near_ends(
    model: RegionModel, sheets: _Sheets, sheet: np.ndarray, leaf: np.ndarray, turns: np.ndarray, points: np.ndarray
) -> np.ndarray:
    """Where each segment from points[i] ends in its target leaf: the leaf's point nearest to
    it, kept INSET of a cell width inside (the short segment is the one a certificate proves
    soonest, and its last pieces lie in the leaf); a leaf across a periodic seam is
    taken as its copy shifted by the period."""
    tree = model.trees[0]
    lo, hi = np.empty((2, len(leaf), tree.dim))
    for s in np.unique(sheet):
        mine = sheet == s
        lo[mine], hi[mine] = model.trees[s].bounds(leaf[mine] - sheets.offset[s])
    shift = turns * (tree.box_hi - tree.box_lo)
    lo, hi = lo + shift, hi + shift
    pad = INSET * (hi - lo)
    return np.clip(points, lo + pad, hi - pad)


def leaf_finder(model: RegionModel, sheet: int) -> Callable[[np.ndarray], np.ndarray]:
    """points -> the leaf of sheet `sheet` holding each (-1 outside the box), read from the model's
    raster and dense blocks: what tree.locate answers, in one gather for most points."""
    sheets, tree = _sheets(model), model.trees[sheet]

    def find(points: np.ndarray) -> np.ndarray:
        inside, idx = tree.cell_index(points)
        out = np.full(len(inside), -1, dtype=np.int64)
        got = sheets.containing(np.full(len(idx), sheet), idx)
        out[inside] = np.where(got >= 0, got - sheets.offset[sheet], -1)
        return out

    return find


def _pose_check(model: RegionModel) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """The local check's test of single poses (paving/certify.py, `witness`): locate's IK, compiled
    once the model is warm, (valid, det A) per pose and working mode in the model's order."""
    compiled = warmed(model)

    def check(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        valid, _, det = inverse_kinematics(model, poses, compiled)
        return valid, det

    return check


def inverse_kinematics(model: RegionModel, p: np.ndarray, compiled: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(valid, joints, det A) arrays [point, mode] of the mechanism's `all_modes`; `compiled`: by its
    compiled form where it has one (`all_modes_small`: the same values bit for bit, about 3x faster
    for 10,000 points; only once the model is warm, so that no call waits for numba)."""
    mech = model.mechanism
    few = getattr(mech, "all_modes_small", None) if compiled else None
    out = few(p) if few is not None else None
    if out is not None:
        return out
    iks, dets = mech.all_modes(p)
    valid = np.stack([ik.valid for ik in iks], axis=1)
    return valid, np.stack([ik.joints for ik in iks], axis=1), np.ascontiguousarray(np.asarray(dets).T)


def locate(model: RegionModel, points: np.ndarray) -> Location:
    mech = model.mechanism
    p = model.trees[0].wrap(np.asarray(points, dtype=float).reshape(-1, mech.dim))  # periodic axes: modulo
    k, w = len(p), len(model.modes)
    sheets = _sheets(model)
    valid, joints, det = inverse_kinematics(model, p, compiled=warmed(model))
    ok = valid & (np.abs(det) > mech.det_tolerance)  # NaN compares False
    sign = np.where(ok, np.sign(det), 0).astype(np.int8)
    # every sheet's tree spans the same box and depth: one cell index, one lookup for all sheets
    inside, idx = model.trees[0].cell_index(p)
    leaf = np.full((k, w), -1, dtype=np.int64)
    leaf[inside] = sheets.containing(np.tile(np.arange(w), len(idx)), np.repeat(idx, w, axis=0)).reshape(-1, w)
    asp = sheets.target(leaf, sign)  # inside of the configuration's sign, or a connected leaf's part
    certified = ok & (asp >= 0)
    aspect = np.where(certified, asp, -1)
    todo = ok & ~certified
    rows, cols = np.nonzero(todo)
    aspect[rows, cols] = _resolve(model, sheets, rows, cols, p, sign[rows, cols])
    joints[~ok] = np.nan
    return Location(valid=ok, joints=joints, det_sign=sign, aspect=aspect, certified=certified)


def regions_of_aspects(model: RegionModel, aspect: np.ndarray) -> np.ndarray:
    """N-region index of each aspect index, -1 where it is -1 (a model may have no aspect)."""
    if not model.aspects:
        return np.full(np.shape(aspect), -1)
    return np.where(aspect >= 0, model.region_of[np.maximum(aspect, 0)], -1)


def region_of(model: RegionModel, loc: Location) -> np.ndarray:
    """(k, modes) N-region index of each configuration, -1 where it has no aspect."""
    return regions_of_aspects(model, loc.aspect)


def resolution(loc: Location) -> np.ndarray:
    """How each valid configuration's aspect was settled: cell, local-check, unresolved."""
    out = np.full(loc.valid.shape, "", dtype=object)
    out[loc.valid & loc.certified] = CERTIFIED
    out[loc.valid & ~loc.certified & (loc.aspect >= 0)] = LOCAL_CHECK
    out[loc.valid & (loc.aspect < 0)] = UNRESOLVED
    return out


def match_start(model: RegionModel, loc: Location, joints: np.ndarray, field: str = "start.joints") -> int:
    """The working mode (index) whose configuration of point 0 has these joints.

    Angular joints compare modulo 2 pi, others (the 3-RPR's leg lengths) as they are. Raises
    QueryError when the joints are not a valid, non-singular configuration of that point.
    """
    q = np.asarray(joints, dtype=float).reshape(-1)
    if len(q) != model.mechanism.n_legs:
        raise QueryError(field, f"needs {model.mechanism.n_legs} joint values")
    if not np.isfinite(q).all():
        raise QueryError(field, "joint values must be finite numbers")
    diff = loc.joints[0] - q[None]  # (modes, legs)
    diff = np.abs(np.where(angular_joints(model.mechanism), np.angle(np.exp(1j * diff)), diff))
    close = loc.valid[0] & np.all(diff < 1e-6, axis=1)
    if not close.any():
        raise QueryError(
            field, "not a regular configuration (within joint limits, off singularities) of the first point"
        )
    return int(np.flatnonzero(close)[0])
