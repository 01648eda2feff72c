"""Volumes of aspects, N-regions and the workspace (units^dim; for (x, y, phi): units^2 x rad).

Per aspect, three bounds, as for the planar geometry:
- inner: its inside cells (certified);
- outer: inner plus every boundary cell an aspect path could reach through boundary cells
  whose det A sign is not refuted (the true aspect is connected, so it lies within), plus the
  connected leaves (labels.py) whose part of its sign is the aspect's, whole;
- estimate: inner plus the sub-cells (SUB per axis) of the boundary cells attributed to the
  aspect (nearest aspect through that band) whose centre is exactly valid with its sign, and
  the same sub-cells of its connected leaves: the count a uniform grid of cell centres at the
  sub-cell resolution would give.
An N-region is the union of its aspects' projections onto the pose space; they lie in
different sheets and overlap, so its volumes are those of unions, on a raster of the
deepest cells (and keys of sub-cells), not sums.

`progress(fraction)`, if given, is called as the work goes (per sheet step, per chunk of exact
checks, per union), with increasing fractions up to 1.0: a 3-D build spends most of its time here.
"""

from __future__ import annotations

import itertools
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..paving.labels import BOUNDARY, label_sign
from ..paving.tree import CellTree, connected_components, unique_rows
from .model import RegionModel
from .parts import exact_sign

BOUNDS = ("inner", "estimate", "outer")
CHUNK = 65_536  # poses per exact check
MAX_RASTER_BITS = 28  # unions on a dense raster of at most 2^28 deepest cells
Progress = Callable[[float], None] | None
# Shares of the time (measured: the Innocenti 3-RPR and a 3-RRR at depths 6-7): the aspects' parts
# take about nine tenths of the volumes, the unions the rest; within a sheet, these steps (the
# last two once per det A sign)
PARTS_SHARE = 0.9
SHEET_STEPS = {"touching": 0.22, "enclose": 0.1, "centres": 0.06, "components": 0.14, "owners": 0.17}


def sub_factor(dim: int) -> int:
    """Sub-cells per axis of a boundary cell: 2 in the plane, 1 (the cell's centre) in 3-D."""
    return 2 if dim <= 2 else 1


@dataclass(frozen=True)
class AspectParts:
    """The cells of one aspect: inside leaves, reachable boundary leaves and connected leaves
    (outer), and the estimate's sub-cells as integer indices at depth + log2(sub)."""

    sheet: int
    inner: np.ndarray
    outer: np.ndarray
    sub: np.ndarray


def _sub_index(tree: CellTree, ids: np.ndarray, sub: int) -> tuple[np.ndarray, np.ndarray]:
    """(row of leaf, integer index at the sub-cell level) of the sub-cells of deepest leaves."""
    off = np.asarray(list(itertools.product(range(sub), repeat=tree.dim)), dtype=np.int64)
    base = tree.index[ids].astype(np.int64) * sub
    rows = np.repeat(np.arange(len(ids)), len(off))
    return rows, (base[:, None, :] + off[None]).reshape(-1, tree.dim)


def _groups(key: np.ndarray, values: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """(key, values with that key) for every key >= 0, by one sort."""
    order = np.argsort(key, kind="stable")
    key, values = key[order], values[order]
    start = np.searchsorted(key, 0)
    key, values = key[start:], values[start:]
    cut = np.flatnonzero(np.diff(key)) + 1
    bounds = np.concatenate([[0], cut, [len(key)]])
    return [(int(key[b]), values[b:e]) for b, e in itertools.pairwise(bounds) if e > b]


_PARTS: weakref.WeakKeyDictionary[RegionModel, list[AspectParts]] = weakref.WeakKeyDictionary()
_COMPUTING: weakref.WeakKeyDictionary[RegionModel, threading.Lock] = weakref.WeakKeyDictionary()
_PARTS_LOCK = threading.Lock()  # held only to read or write the two maps, never while computing


def aspect_parts(model: RegionModel, progress: Progress = None) -> list[AspectParts]:
    """The parts of every aspect, computed once per model (volumes and pictures share them);
    `progress(fraction)` while they are computed (not called when they were already). One lock
    per model: computing one model's parts (tens of seconds in 3-D) holds up no other model."""
    with _PARTS_LOCK:
        if model in _PARTS:
            return _PARTS[model]
        mine = _COMPUTING.setdefault(model, threading.Lock())
    with mine:
        with _PARTS_LOCK:
            if model in _PARTS:  # computed (or seeded) meanwhile
                return _PARTS[model]
        parts = _aspect_parts(model, progress)
        with _PARTS_LOCK:
            return _PARTS.setdefault(model, parts)


def seed_parts(model: RegionModel, outer: list[np.ndarray], sub: list[np.ndarray]) -> None:
    """Give a loaded model the parts saved with it (their outer and sub-cells are the costly part:
    an exact check of every boundary cell, about 20 s for a 3-RRR at depth 7); inner is the model's."""
    inner = _inner(model)
    parts = [AspectParts(a.sheet, inner[i], outer[i], sub[i]) for i, a in enumerate(model.aspects)]
    with _PARTS_LOCK:
        _PARTS.setdefault(model, parts)


def _inner(model: RegionModel) -> list[np.ndarray]:
    """The inside leaves of each aspect (in its sheet), in increasing order."""
    inner: list[np.ndarray] = [np.zeros(0, np.int64)] * len(model.aspects)
    for asp in model.aspect_of:
        for a, ids in _groups(asp, np.arange(len(asp))):
            inner[a] = ids
    return inner


class _Steps:
    """Reports the fraction of the sheets' steps done, each step a share of one sheet."""

    def __init__(self, progress: Progress, sheets: int) -> None:
        self.progress, self.sheets, self.done = progress, max(sheets, 1), 0.0

    def __call__(self, step: str, part: float = 1.0) -> None:
        self.done += SHEET_STEPS[step] * part / self.sheets
        if self.progress is not None:
            self.progress(min(self.done, 1.0))


def _aspect_parts(model: RegionModel, progress: Progress = None) -> list[AspectParts]:
    mech = model.mechanism
    k = len(model.aspects)
    step = _Steps(progress, len(model.trees))
    inner = _inner(model)
    outer: list[list[np.ndarray]] = [[] for _ in range(k)]
    subs: list[list[np.ndarray]] = [[] for _ in range(k)]
    sub = sub_factor(mech.dim)
    for s, (mode, tree) in enumerate(zip(model.modes, model.trees, strict=True)):
        asp = model.aspect_of[s]
        if len(model.part_of[s]):
            _connected_cells(model, s, outer, subs)
        bnd = np.flatnonzero(tree.label == BOUNDARY)
        if len(bnd) == 0:
            for name in SHEET_STEPS:
                step(name, 1 if name in ("touching", "enclose", "centres") else 2)
            continue
        # boundary cells are deepest cells: every pair that holds one is found from its side
        pairs = tree.touching(bnd, diagonal=True)
        step("touching")
        det = mech.enclose(*tree.bounds(bnd), mode).det_sign
        step("enclose")
        row_of = np.full(len(tree.label), -1, dtype=np.int64)
        row_of[bnd] = np.arange(len(bnd))
        rows, sub_idx = _sub_index(tree, bnd, sub)
        size = (tree.box_hi - tree.box_lo) / (2**tree.depth * sub)
        centre = tree.box_lo + (sub_idx + 0.5) * size
        starts = range(0, len(centre), CHUNK)
        sub_sign = np.zeros(len(centre), dtype=np.int8)
        for i in starts:
            sub_sign[i : i + CHUNK] = exact_sign(mech, centre[i : i + CHUNK], mode)
            step("centres", 1 / len(starts))
        # boundary-boundary pairs: both cells are deepest, so each pair is found from both sides
        bb_all = row_of[pairs[row_of[pairs[:, 1]] >= 0]]
        for sign in (1, -1):
            # the aspect of each leaf's valid set of this sign: inside leaves, connected leaves' parts
            asp_s = np.where(label_sign(tree.label) == sign, asp, -1)
            if len(model.part_of[s]):
                asp_s = np.where(asp_s >= 0, asp_s, model.part_of[s][:, 0 if sign > 0 else 1])
            maybe = (det == 0) | (det == sign)
            bb = bb_all[maybe[bb_all[:, 0]] & maybe[bb_all[:, 1]]]
            comp = connected_components(len(bnd), bb[bb[:, 0] < bb[:, 1]])  # one direction suffices
            step("components")
            ab = pairs[(asp_s[pairs[:, 1]] >= 0) & maybe[row_of[pairs[:, 0]]]]
            brow, basp = row_of[ab[:, 0]], asp_s[ab[:, 1]]
            # owner: the aspect nearest through the band (breadth first; ties to the first aspect)
            owner = np.full(len(bnd), k, dtype=np.int64)
            np.minimum.at(owner, brow, basp)
            pend = bb[owner[bb[:, 1]] == k]
            while len(pend):
                grow = pend[owner[pend[:, 0]] < k]
                if len(grow) == 0:
                    break
                np.minimum.at(owner, grow[:, 1], owner[grow[:, 0]])
                pend = pend[owner[pend[:, 1]] == k]
            # outer: the band components each aspect touches (cells of one sign class only)
            comp = np.where(maybe, comp, -1)
            by_comp = dict(_groups(comp, bnd))
            c_of = comp[brow]
            touched = np.unique(basp[c_of >= 0] * np.int64(len(bnd)) + c_of[c_of >= 0])  # (aspect, component)
            for a, c in zip(touched // len(bnd), touched % len(bnd), strict=True):
                outer[int(a)].append(by_comp[int(c)])
            mine = np.where(sub_sign == sign, owner[rows], -1)
            for a, cells in _groups(np.where(mine < k, mine, -1), sub_idx):
                subs[a].append(cells)
            step("owners")
    out = []
    for a, asp in enumerate(model.aspects):
        dim = mech.dim
        out.append(
            AspectParts(
                sheet=asp.sheet,
                inner=inner[a],
                outer=np.unique(np.concatenate(outer[a])) if outer[a] else np.zeros(0, np.int64),
                sub=np.concatenate(subs[a]) if subs[a] else np.zeros((0, dim), np.int64),
            )
        )
    return out


def _connected_cells(model: RegionModel, s: int, outer: list[list[np.ndarray]], subs: list[list[np.ndarray]]) -> None:
    """Sheet s's connected leaves (labels.py) in the parts of the aspects of their valid parts:
    outer, each whole leaf; estimate, its deepest cells (at the sub-cell level) whose centre is
    exactly valid with the part's sign, as a grid of those centres would count them."""
    tree, mode, sub = model.trees[s], model.modes[s], sub_factor(model.mechanism.dim)
    part = model.part_of[s]
    conn = np.flatnonzero((part >= 0).any(axis=1))
    for col in (0, 1):
        for a, ids in _groups(part[conn, col], conn):
            outer[a].append(ids)
    size = (tree.box_hi - tree.box_lo) / (2**tree.depth * sub)
    for lev in np.unique(tree.level[conn]):
        mine = conn[tree.level[conn] == lev]
        n = 2 ** (tree.depth - int(lev)) * sub  # sub-cells per axis of such a leaf
        cells_per_leaf = n**tree.dim
        per = max(1, CHUNK // cells_per_leaf)  # leaves per exact check (a coarse leaf: its cells in pieces)
        for o in range(0, cells_per_leaf, CHUNK):
            at = np.arange(o, min(o + CHUNK, cells_per_leaf))
            off = np.stack(np.unravel_index(at, (n,) * tree.dim), axis=1).astype(np.int64)
            for start in range(0, len(mine), per):
                ids = mine[start : start + per]
                cells = (tree.index[ids].astype(np.int64)[:, None, :] * n + off[None]).reshape(-1, tree.dim)
                sign = exact_sign(model.mechanism, tree.box_lo + (cells + 0.5) * size, mode)
                owner = part[np.repeat(ids, len(off)), np.where(sign > 0, 0, 1)]
                owner[sign == 0] = -1
                for a, got in _groups(owner, cells):
                    subs[a].append(got)


def _raster(tree: CellTree, ids_by_sheet: list[tuple[CellTree, np.ndarray]]) -> np.ndarray:
    """Dense boolean raster of the deepest cells covered by the given leaves (of any sheet)."""
    n, depth = tree.dim, tree.depth
    out = np.zeros((1,) * n, dtype=bool)
    for lev in range(depth + 1):
        if lev:
            for ax in range(n):
                out = np.repeat(out, 2, axis=ax)
        for t, ids in ids_by_sheet:
            mine = ids[t.level[ids] == lev]
            if len(mine):
                out[tuple(t.index[mine].astype(np.int64).T)] = True
    return out


def union_volumes(model: RegionModel, parts: list[AspectParts], members: list[int]) -> dict[str, float]:
    """Volumes of the union of some aspects' (inner, estimate, outer) sets: counted on the
    leaves when the aspects are of one sheet (`sheet_union`), else on a raster (`raster_union`)."""
    if len({parts[a].sheet for a in members}) <= 1:
        return sheet_union(model, parts, members)
    return raster_union(model, parts, members)


def sheet_union(model: RegionModel, parts: list[AspectParts], members: list[int]) -> dict[str, float]:
    """union_volumes of aspects of one sheet, without a raster: a sheet's leaves are disjoint, and
    so are its aspects' inside leaves (one aspect a leaf) and their sub-cells (each in a boundary
    or connected leaf, never an inside one, and given to one aspect by its centre's sign), so the
    counts are sums; only the outer leaves (a boundary leaf in several aspects' bands) are
    counted once each. The same deepest-cell counts as the raster's, times the same cell."""
    tree = model.trees[parts[members[0]].sheet] if members else model.trees[0]
    n, depth = tree.dim, tree.depth
    cell = float(np.prod((tree.box_hi - tree.box_lo) / 2**depth))
    sub = sub_factor(n)

    def count(ids: np.ndarray) -> int:  # deepest cells covered by distinct leaves
        return int((np.int64(1) << (n * (depth - tree.level[ids].astype(np.int64)))).sum()) if len(ids) else 0

    empty = np.zeros(0, np.int64)
    inner = np.concatenate([empty, *(parts[a].inner for a in members)])
    outer = np.unique(np.concatenate([inner, *(parts[a].outer for a in members)]))
    n_in = float(count(inner))
    fine = sum(len(parts[a].sub) for a in members)
    return {"inner": n_in * cell, "estimate": n_in * cell + fine * cell / sub**n, "outer": float(count(outer)) * cell}


def raster_union(model: RegionModel, parts: list[AspectParts], members: list[int]) -> dict[str, float]:
    """union_volumes of aspects of any sheets, on a dense raster of the deepest cells."""
    tree = model.trees[0]
    n, depth = tree.dim, tree.depth
    if depth * n > MAX_RASTER_BITS:
        raise ValueError(f"unions need a raster of 2^{depth * n} cells: too deep")
    sub = sub_factor(n)
    cell = float(np.prod((tree.box_hi - tree.box_lo) / 2**depth))
    inner = _raster(tree, [(model.trees[parts[a].sheet], parts[a].inner) for a in members])
    outer = _raster(
        tree, [(model.trees[parts[a].sheet], np.concatenate([parts[a].inner, parts[a].outer])) for a in members]
    )
    fine = np.concatenate([parts[a].sub for a in members]) if members else np.zeros((0, n), np.int64)
    fine = fine[~inner[tuple((fine // sub).T)]] if len(fine) else fine
    if len(fine):
        fine = unique_rows(fine)
    n_in = float(inner.sum())
    return {
        "inner": n_in * cell,
        "estimate": n_in * cell + len(fine) * cell / sub**n,
        "outer": float(outer.sum()) * cell,
    }


def compute_volumes(model: RegionModel, progress: Progress = None) -> dict[str, Any]:
    """{"aspects": [{inner, estimate, outer}], "regions": [...], "workspace": {...}};
    `progress(fraction)` as the module says."""
    parts = aspect_parts(model, None if progress is None else lambda f: progress(PARTS_SHARE * f))
    sub = sub_factor(model.mechanism.dim)
    aspects = []
    for p in parts:
        tree = model.trees[p.sheet]
        cell = float(np.prod((tree.box_hi - tree.box_lo) / 2**tree.depth))
        inner = float(tree.volume(p.inner).sum()) if len(p.inner) else 0.0
        aspects.append(
            {
                "inner": inner,
                "estimate": inner + len(p.sub) * cell / sub**tree.dim,
                "outer": inner + (float(tree.volume(p.outer).sum()) if len(p.outer) else 0.0),
            }
        )
    unions = [list(r.aspects) for r in model.regions] + [list(range(len(parts)))]  # the workspace last
    volumes = []
    for i, members in enumerate(unions):
        volumes.append(union_volumes(model, parts, members))
        if progress is not None:
            progress(PARTS_SHARE + (1 - PARTS_SHARE) * (i + 1) / len(unions))
    return {"aspects": aspects, "regions": volumes[:-1], "workspace": volumes[-1]}
