"""The local check of point location as it was before it was vectorised (one sheet at a time,
every candidate certified, one halving per enclosure call): a frozen reference that the fast
path (region_engine/tasks/locate.py, paving/certify.py) must answer exactly like.

`wrap_seam=False` is the version before the local check wrapped across a periodic axis. Segments
end in their candidate leaf at its point nearest to the point located (INSET inside), the
search reaches REACH cells out in 3-D as in the plane, and a connected leaf with a part of the
configuration's sign is a candidate too (the segment's end lies in that part)."""

from __future__ import annotations

import itertools

import numpy as np

from region_engine.paving.labels import BOUNDARY, label_cells, label_sign
from region_engine.tasks.locate import CANDIDATES, INSET, REACH

MAX_HALVINGS = 24
MAX_PIECES = 200_000


def certify_segments(mech, mode, sign, p0, p1) -> np.ndarray:
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    k = len(p0)
    sign = np.broadcast_to(np.asarray(sign), (k,))
    want = np.where(sign > 0, 1, 2)
    ok = np.ones(k, dtype=bool)
    seg = np.arange(k)
    t0, t1 = np.zeros(k), np.ones(k)
    for _ in range(MAX_HALVINGS + 1):
        if len(seg) == 0:
            break
        a = p0[seg] + t0[:, None] * (p1[seg] - p0[seg])
        b = p0[seg] + t1[:, None] * (p1[seg] - p0[seg])
        lab = label_cells(mech.enclose(np.minimum(a, b), np.maximum(a, b), mode))
        refuted = (lab != want[seg]) & (lab != BOUNDARY)
        ok[seg[refuted]] = False
        open_ = (lab == BOUNDARY) & ok[seg]
        seg, t0, t1 = seg[open_], t0[open_], t1[open_]
        if len(seg) > MAX_PIECES:
            ok[np.unique(seg)] = False
            break
        mid = 0.5 * (t0 + t1)
        seg, t0, t1 = np.concatenate([seg, seg]), np.concatenate([t0, mid]), np.concatenate([mid, t1])
    ok[seg] = False
    return ok


def _resolve(model, s: int, points: np.ndarray, sign: np.ndarray, wrap_seam: bool) -> np.ndarray:
    tree = model.trees[s]
    out = np.full(len(points), -1, dtype=np.int64)
    if len(points) == 0:
        return out
    n = 2**tree.depth
    rel = (points - tree.box_lo) / (tree.box_hi - tree.box_lo)
    idx = np.clip(np.floor(rel * n).astype(np.int64), 0, n - 1)
    offs = sorted(itertools.product(range(-REACH, REACH + 1), repeat=tree.dim), key=lambda o: sum(x * x for x in o))
    offs = np.asarray(offs[1:])
    raw = (idx[:, None, :] + offs[None]).reshape(-1, tree.dim)
    nb = raw.copy()
    if wrap_seam:
        for d in np.flatnonzero(tree.periodic):
            nb[:, d] %= n
    row = np.repeat(np.arange(len(points)), len(offs))
    ok = np.all((nb >= 0) & (nb < n), axis=1)
    nb, row, turns = nb[ok], row[ok], (raw[ok] - nb[ok]) // n
    leaf = tree.containing(tree.depth, nb)
    target = _target_aspect(model, s, leaf, sign[row])  # an inside leaf of the sign, or a connected leaf's part
    hit = (leaf >= 0) & (target >= 0)
    row, leaf, turns = row[hit], leaf[hit], turns[hit]
    _, first = np.unique(np.stack([row, leaf], 1), axis=0, return_index=True)
    first = np.sort(first)
    row, leaf, turns = row[first], leaf[first], turns[first]
    rank = np.arange(len(row)) - np.searchsorted(row, row)
    keep = rank < CANDIDATES
    row, leaf, turns = row[keep], leaf[keep], turns[keep]
    if len(row) == 0:
        return out
    lo, hi = tree.bounds(leaf)
    lo, hi = lo + turns * (tree.box_hi - tree.box_lo), hi + turns * (tree.box_hi - tree.box_lo)  # its near copy
    end = np.clip(points[row], lo + INSET * (hi - lo), hi - INSET * (hi - lo))  # the leaf's point nearest to it
    good = certify_segments(model.mechanism, model.modes[s], sign[row], points[row], end)
    aspect = _target_aspect(model, s, leaf, sign[row])
    for r, a in zip(row[good][::-1], aspect[good][::-1], strict=True):  # nearest success wins
        out[r] = a
    return out


def _target_aspect(model, s: int, leaf: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """The aspect a certified segment of this det A sign ending in the leaf reaches: the leaf's,
    if inside of that sign; its part's of that sign, if connected; else -1."""
    safe = np.maximum(leaf, 0)
    out = np.where(label_sign(model.trees[s].label[safe]) == sign, model.aspect_of[s][safe], -1)
    if len(model.part_of[s]):
        out = np.where(out >= 0, out, model.part_of[s][safe, np.where(sign > 0, 0, 1)])
    return np.where(leaf >= 0, out, -1)


def reference_locate(model, points: np.ndarray, wrap_seam: bool = True) -> dict[str, np.ndarray]:
    """valid, joints, det_sign, aspect, certified as region_engine.tasks.locate.locate gives them."""
    mech = model.mechanism
    p = model.trees[0].wrap(np.asarray(points, dtype=float).reshape(-1, mech.dim))
    iks, dets = mech.all_modes(p)
    det = np.asarray(dets).T
    ok = np.stack([ik.valid for ik in iks], axis=1) & (np.abs(det) > mech.det_tolerance)
    sign = np.where(ok, np.sign(det), 0).astype(np.int8)
    aspect = np.full(ok.shape, -1, dtype=np.int64)
    certified = np.zeros(ok.shape, dtype=bool)
    for s, tree in enumerate(model.trees):
        leaf = tree.locate(p)
        safe = np.maximum(leaf, 0)
        asp = np.where(leaf >= 0, model.aspect_of[s][safe], -1)
        certified[:, s] = ok[:, s] & (asp >= 0) & (label_sign(tree.label[safe]) == sign[:, s])
        aspect[certified[:, s], s] = asp[certified[:, s]]
        if len(model.part_of[s]):  # a connected leaf: its part of the configuration's sign
            part = np.where(leaf >= 0, model.part_of[s][safe, np.where(sign[:, s] > 0, 0, 1)], -1)
            got = ok[:, s] & (part >= 0)
            aspect[got, s] = part[got]
            certified[:, s] |= got
        rows = np.flatnonzero(ok[:, s] & ~certified[:, s])
        aspect[rows, s] = _resolve(model, s, p[rows], sign[rows, s], wrap_seam)
    joints = np.stack([ik.joints for ik in iks], axis=1)
    joints[~ok] = np.nan
    return {"valid": ok, "joints": joints, "det_sign": sign, "aspect": aspect, "certified": certified}


def block_read_mismatches(model, monkeypatch, cells: int = 100_000, seed: int = 0) -> dict[int, int]:
    """For each level lev1 locate's dense blocks can stop at (forced through MAX_BLOCK_CELLS, from
    the raster's level to the depth), how many of `cells` random deepest cells per sheet
    `_Sheets.containing` places in another leaf than the sheet's own `CellTree.containing`."""
    import importlib

    loc = importlib.import_module("region_engine.tasks.locate")
    tree0 = model.trees[0]
    lev0 = tree0._raster[0].shape[0].bit_length() - 1
    n_blocks = sum(int((t._raster[0] < 0).sum()) for t in model.trees)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, 2**tree0.depth, size=(cells, tree0.dim))
    idx[0], idx[1] = 0, 2**tree0.depth - 1  # the box's corners
    out = {}
    for lev1 in range(lev0, tree0.depth + 1):
        monkeypatch.setattr(loc, "MAX_BLOCK_CELLS", max(n_blocks, 1) * 2 ** (tree0.dim * (lev1 - lev0)))
        sheets = loc._sheets_of(model)
        assert sheets.lev1 == lev1
        bad = 0
        for s, tree in enumerate(model.trees):
            mine = tree.containing(tree.depth, idx)
            got = sheets.containing(np.full(len(idx), s), idx)
            bad += int((got != np.where(mine >= 0, mine + sheets.offset[s], -1)).sum())
        out[lev1] = bad
    return out
