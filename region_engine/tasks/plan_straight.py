"""Straight segments of a plan proven at the cost of a walk: the segment's leaves read from the
model's lookup table by a compiled walk (plan_kernels.walk_pieces, paving.walk's walk), its runs
through leaves that are not the aspect's inside leaves (boundary cells near a singularity or a
limit) then proven by bisection with the enclosures (paving.certify) as short pieces. A segment
is proven when its accepted leaves and its proven pieces cover it. What that leaves unproven is
bisected whole, as before, so every segment proven before still is; the walk alone took
milliseconds per segment in numpy, the bisection of a whole segment ~1 ms per level.
"""

from __future__ import annotations

import numpy as np

from ..paving.certify import certify_segments_by_mode
from ..paving.walk import AHEAD, GAP, MAX_STEPS, walk_segments
from ..regions.model import RegionModel
from .locate import _sheets, leaf_finder
from .lookup import table
from .plan_cells import aspect_cells

MAX_PIECES = 32  # runs outside accepted leaves per segment proven as pieces (beyond: bisected whole)


def prove_straight(model: RegionModel, aspects: list[int], p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """For each segment p0[i] -> p1[i] (p0 != p1) of aspect aspects[i]: proven to stay in that
    aspect's inside set (its sheet, its det A sign)."""
    k = len(aspects)
    ok = np.zeros(k, dtype=bool)
    if k == 0:
        return ok
    asp = [model.aspects[a] for a in aspects]
    sheet, sign = np.array([a.sheet for a in asp]), np.array([a.sign for a in asp])
    seg, t0, t1 = [], [], []  # pieces to bisect: segment, parameter interval
    for a in sorted(set(aspects)):
        mine = np.flatnonzero(np.asarray(aspects) == a)
        status, a0, a1 = _walk(model, a, p0[mine], p1[mine])
        ok[mine[status == 1]] = True
        rows, cols = np.nonzero((status == 0)[:, None] & np.isfinite(a0))
        seg.append(mine[rows])
        t0.append(a0[rows, cols])
        t1.append(a1[rows, cols])
    seg_a, t0_a, t1_a = np.concatenate(seg), np.concatenate(t0), np.concatenate(t1)
    if len(seg_a):
        d = p1[seg_a] - p0[seg_a]
        good = certify_segments_by_mode(model.mechanism, model.modes, sheet[seg_a], sign[seg_a],
                                        p0[seg_a] + t0_a[:, None] * d, p0[seg_a] + t1_a[:, None] * d)  # fmt: skip
        pieces = np.unique(seg_a)
        bad = np.unique(seg_a[~good])
        ok[np.setdiff1d(pieces, bad)] = True
    rest = np.flatnonzero(~ok)
    if len(rest):
        ok[rest] = certify_segments_by_mode(model.mechanism, model.modes, sheet[rest], sign[rest], p0[rest], p1[rest])
    return ok


def _walk(model: RegionModel, aspect: int, p0: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, ...]:
    """(status, piece starts, piece ends) of walk_pieces for segments of one aspect; without a
    lookup table (locate's blocks stop above the deepest cells), paving.walk's walk: status 1
    where it proves the segment, else -1, no pieces."""
    cells = aspect_cells(model, aspect)
    tree = model.trees[cells.sheet]
    tab = table(model)
    if tab is None:
        proven = walk_segments(tree, cells.accept, p0, p1, leaf_finder(model, cells.sheet))
        none = np.full((len(p0), 1), np.nan)
        return np.where(proven, 1, -1).astype(np.int8), none, none.copy()
    from .plan_kernels import walk_pieces

    side = tab.cells.shape[1]
    return walk_pieces(
        np.ascontiguousarray(p0, dtype=float), np.ascontiguousarray(p1, dtype=float), tab.flat[0], tab.flat[1],
        side, tab.shift, cells.sheet * side**tree.dim, int(_sheets(model).offset[cells.sheet]),
        tree.index, tree.level, tree.depth, np.asarray(tree.box_lo, dtype=float), np.asarray(tree.box_hi, dtype=float),
        np.asarray(tree.periodic, dtype=np.bool_), cells.accept, AHEAD, GAP, MAX_STEPS, MAX_PIECES,
    )  # fmt: skip
