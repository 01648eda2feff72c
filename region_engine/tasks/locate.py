"""Point location: every configuration of each point, with its aspect and R_j.

A configuration is certified when its point's cell is an inside cell of its sheet.
Near a boundary it is resolved by a local exact check instead: a certified straight
segment (certify.py) from the point to a nearby inside cell of the same sheet and sign
proves that both lie in one aspect. What neither settles is reported unresolved.
Neighbours wrap across a periodic axis (the platform angle phi over a full turn): a cell
on the other side of the seam is reached by a segment to its copy shifted by the period.
"""

from __future__ import annotations

import itertools
import threading
import weakref
from dataclasses import dataclass

import numpy as np

from ..errors import QueryError
from ..mechanisms.mechanism import angular_joints
from ..paving.certify import certify_segments_by_mode
from ..paving.labels import label_sign
from ..paving.tree import CellTree
from ..regions.model import RegionModel

REACH = 3  # cells around a point searched for an inside cell to link to (in the plane) ...
REACH_3D = 1  # ... and in 3-D, where (2 REACH + 1)^3 neighbours per point cost too much
CANDIDATES = 3  # nearest such cells tried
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
    vectorised lookups serve all working modes at once (small queries are numpy-call bound)."""

    offset: np.ndarray  # (W,) first global id of each sheet
    aspect: np.ndarray  # (leaves,) aspect index, -1 if none
    sign: np.ndarray  # (leaves,) +1 / -1 for inside(+/-) leaves, else 0
    raster: np.ndarray  # (W, R, ..., R) global leaf id at the coarse raster level, -1 where finer
    trees: tuple[CellTree, ...] = ()  # the sheets' trees (their per-level lookups, below the raster)

    def containing(self, sheet: np.ndarray, index: np.ndarray) -> np.ndarray:
        """Global id of the leaf of sheet[i] holding deepest-level cell index[i] (CellTree.containing
        for many sheets at once); -1 if none."""
        depth = self.trees[0].depth
        lev0 = self.raster.shape[1].bit_length() - 1
        out = self.raster[(sheet, *(index >> (depth - lev0)).T)]
        for lev in range(depth, lev0, -1):
            todo = np.flatnonzero(out < 0)
            if len(todo) == 0:
                break
            cell = index[todo] >> (depth - lev)
            key = sheet[todo].astype(np.int64)
            for d in range(cell.shape[1] - 1, -1, -1):  # the trees' key order (last axis highest)
                key = key * 2 ** (depth + 1) + cell[:, d]
            order = np.argsort(key)  # grouped by sheet, sorted: searchsorted walks the keys in order
            todo, cell = todo[order], cell[order]
            cut = np.searchsorted(sheet[todo], np.arange(len(self.trees) + 1))
            for s in np.flatnonzero(np.diff(cut)):
                mine = slice(cut[s], cut[s + 1])
                local = self.trees[s].find(lev, cell[mine])
                out[todo[mine]] = np.where(local >= 0, local + self.offset[s], -1)
        return out


_SHEETS: weakref.WeakKeyDictionary[RegionModel, _Sheets] = weakref.WeakKeyDictionary()
_SHEETS_LOCK = threading.Lock()


def _sheets(model: RegionModel) -> _Sheets:
    with _SHEETS_LOCK:
        found = _SHEETS.get(model)
        if found is None:
            sizes = [len(t.label) for t in model.trees]
            offset = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
            raster = np.stack(
                [np.where(t._raster[0] >= 0, t._raster[0] + o, -1) for t, o in zip(model.trees, offset, strict=True)]
            )
            found = _SHEETS[model] = _Sheets(
                offset=offset,
                aspect=np.concatenate(model.aspect_of),
                sign=np.concatenate([label_sign(t.label) for t in model.trees]).astype(np.int8),
                raster=raster,
                trees=tuple(model.trees),
            )
        return found


def _candidates(
    tree: CellTree, sheets: _Sheets, cols: np.ndarray, idx: np.ndarray, sign: np.ndarray, need: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(configuration, global leaf, rank, periods crossed per axis): the `need` nearest distinct
    inside leaves of the configuration's sheet and sign among the cells around deepest-level
    cell idx[i], nearest offset first; a periodic axis wraps. Offsets are searched a ring (one
    squared length) at a time, only for the configurations with fewer than `need` so far: the
    same leaves as one search of all."""
    n = 2**tree.depth
    reach = REACH if tree.dim <= 2 else REACH_3D
    offs = sorted(itertools.product(range(-reach, reach + 1), repeat=tree.dim), key=lambda o: sum(x * x for x in o))
    offs = np.asarray(offs[1:])
    ring = (offs**2).sum(axis=1)
    active = np.arange(len(idx))
    found_row, found_leaf, found_at, found_turns = [], [], [], []
    seen = np.zeros(0, dtype=np.int64)
    for r2 in np.unique(ring):
        at = np.flatnonzero(ring == r2)
        raw = (idx[active][:, None, :] + offs[at][None]).reshape(-1, tree.dim)
        nb = tree.wrap_cells(raw.copy(), tree.depth)
        row = np.repeat(active, len(at))
        pos = np.tile(at, len(active))
        ok = np.all((nb >= 0) & (nb < n), axis=1)
        nb, row, pos, raw = nb[ok], row[ok], pos[ok], raw[ok]
        leaf = sheets.containing(cols[row], nb)
        hit = (leaf >= 0) & (sheets.sign[np.maximum(leaf, 0)] == sign[row])
        found_row.append(row[hit])
        found_leaf.append(leaf[hit])
        found_at.append(pos[hit])
        found_turns.append((raw[hit] - nb[hit]) // n)  # periods crossed to reach the cell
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
    segment to an inside cell of its sheet and sign, -1 where none is proven.

    All sheets at once: neighbours looked up in the sheets' common leaf numbering, candidates
    certified nearest first (the nearest success wins, so the next candidate is tried only
    where the nearer ones failed), every sheet's segments in one bisection."""
    out = np.full(len(rows), -1, dtype=np.int64)
    if len(rows) == 0:
        return out
    tree = model.trees[0]  # every sheet's tree spans the same box and depth
    n = 2**tree.depth
    rel = (points[rows] - tree.box_lo) / (tree.box_hi - tree.box_lo)
    idx = np.clip(np.floor(rel * n).astype(np.int64), 0, n - 1)
    todo = np.arange(len(rows))
    for r in range(CANDIDATES):  # the r-th nearest candidate, where the nearer ones all failed
        if len(todo) == 0:
            break
        row, leaf, rank, turns = _candidates(tree, sheets, cols[todo], idx[todo], sign[todo], r + 1)
        row, leaf, turns = todo[row[rank == r]], leaf[rank == r], turns[rank == r]
        if len(row) == 0:
            break
        sheet = cols[row]
        centre = np.empty((len(row), tree.dim))
        for s in np.unique(sheet):
            mine = sheet == s
            lo, hi = model.trees[s].bounds(leaf[mine] - sheets.offset[s])
            centre[mine] = 0.5 * (lo + hi)
        centre += turns * (tree.box_hi - tree.box_lo)  # a cell across a periodic seam: its near copy
        good = certify_segments_by_mode(model.mechanism, model.modes, sheet, sign[row], points[rows[row]], centre)
        out[row[good]] = sheets.aspect[leaf[good]]
        todo = row[~good]
    return out


def locate(model: RegionModel, points: np.ndarray) -> Location:
    mech = model.mechanism
    p = model.trees[0].wrap(np.asarray(points, dtype=float).reshape(-1, mech.dim))  # periodic axes: modulo
    k, w = len(p), len(model.modes)
    sheets = _sheets(model)
    iks, dets = mech.all_modes(p)
    det = np.asarray(dets).T  # (k, W)
    ok = np.stack([ik.valid for ik in iks], axis=1) & (np.abs(det) > mech.det_tolerance)  # NaN compares False
    sign = np.where(ok, np.sign(det), 0).astype(np.int8)
    # every sheet's tree spans the same box and depth: one cell index, one raster lookup for all
    tree0 = model.trees[0]
    inside, idx = tree0.cell_index(p)
    shift = tree0.depth - (sheets.raster.shape[1].bit_length() - 1)
    leaf = np.full((w, k), -1, dtype=np.int64)
    leaf[:, inside] = sheets.raster[(slice(None), *(idx >> shift).T)]
    fine_sheet, fine_row = np.nonzero(leaf[:, inside] < 0)  # leaves finer than the raster
    leaf[fine_sheet, np.flatnonzero(inside)[fine_row]] = sheets.containing(fine_sheet, idx[fine_row])
    leaf = leaf.T  # (k, W)
    safe = np.maximum(leaf, 0)
    asp = np.where(leaf >= 0, sheets.aspect[safe], -1)
    certified = ok & (asp >= 0) & (sheets.sign[safe] == sign)
    aspect = np.where(certified, asp, -1)
    todo = ok & ~certified
    rows, cols = np.nonzero(todo)
    aspect[rows, cols] = _resolve(model, sheets, rows, cols, p, sign[rows, cols])
    joints = np.stack([ik.joints for ik in iks], axis=1)  # (k, W, legs)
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
