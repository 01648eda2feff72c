"""Certified straight moves: a segment lies in one sheet's inside(sign) set everywhere.

Bisection over the segment parameter with the mechanism's cell enclosures over each
piece's bounding box: proven pieces are dropped, refuted or too-small pieces fail the
segment. A success is a proof (up to the enclosures' padding); a failure only means
"not proven at this depth".

Speed: an enclosure call costs as much as hundreds of boxes, and a few pieces close to a
singularity need many halvings. So all working modes are bisected together, and when few
pieces are open their next halvings are enclosed in the same call (look-ahead), the piece at
the start p0 further still (in locate, p0 is the pose being located, where a close singularity
keeps the pieces undecided); the labels are then read level by level, only below pieces the
one-halving-at-a-time loop would have split. Pieces are dyadic (index i at level l is
[i, i + 1] / 2^l, exact in floating point), so every box, label and answer is that loop's.

Refuted by a pose (`witness`, locate's local check): a segment through a pose whose
configuration is not valid of its sign (|det A| <= det_tolerance: the pose a point query reports
singular) lies in no inside set, yet near a double zero of det A (the Delta's full-turn arms at
cos theta = (r - R) / a: all three rods parallel, det A >= 0 on both sides of that sphere) no
enclosure refutes it and its pieces stay open to MAX_HALVINGS, doubling. So from WITNESS_LEVEL
on, each open piece's |det A| is sampled at its ends and middle and at the vertex of the parabola
through them (twice, the second time closer in): an invalid pose found fails the segment.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..mechanisms.mechanism import Mechanism, WorkingMode
from .labels import BOUNDARY, label_cells

MAX_HALVINGS = 24
MAX_PIECES = 200_000  # open pieces of one working mode at one level: beyond, its open segments fail
LOOKAHEAD_PIECES = 64  # boxes per mode per call up to which further halvings are enclosed ahead
CHAIN_PIECES = 16  # ... and up to which the start's piece is halved further ahead
WITNESS_LEVEL = 3  # pieces open at this level or deeper are searched for an invalid pose
PoseCheck = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]  # poses -> (valid, det A), each [pose, mode]


def certify_segments(
    mech: Mechanism, mode: WorkingMode, sign: np.ndarray | int, p0: np.ndarray, p1: np.ndarray
) -> np.ndarray:
    """For each segment p0[i] -> p1[i]: proven to stay inside(sign[i]) of sheet `mode`."""
    k = len(np.asarray(p0))
    return certify_segments_by_mode(mech, [mode], np.zeros(k, dtype=np.int64), sign, p0, p1)


def certify_segments_by_mode(
    mech: Mechanism,
    modes: Sequence[WorkingMode],
    which: np.ndarray,
    sign: np.ndarray | int,
    p0: np.ndarray,
    p1: np.ndarray,
    lookahead: int | None = None,
    witness: bool | PoseCheck = False,
) -> np.ndarray:
    """certify_segments for segments of several sheets: segment i in sheet modes[which[i]].

    The answer of each segment is the one certify_segments gives in a call per mode.
    `lookahead`: boxes per mode per call up to which halvings are enclosed ahead (default
    LOOKAHEAD_PIECES; a caller with a few segments may spend more boxes to save calls).
    `witness`: open pieces searched for a pose that is not valid of the segment's sign (module
    docstring): such a segment fails at once rather than after MAX_HALVINGS. True: the poses'
    configurations by mech.all_modes; or a PoseCheck giving them in `modes`' order."""
    budget = LOOKAHEAD_PIECES if lookahead is None else lookahead
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    k = len(p0)
    which = np.asarray(which, dtype=np.int64).reshape(k)
    sign = np.broadcast_to(np.asarray(sign), (k,))
    want = np.where(sign > 0, 1, 2)  # INSIDE_POS, INSIDE_NEG
    ok = np.ones(k, dtype=bool)
    w = len(modes)
    seg, idx = np.arange(k), np.zeros(k, dtype=np.int64)  # open pieces: segment, dyadic index
    level = 0
    while len(seg) and level <= MAX_HALVINGS:
        widest = int(np.bincount(which[seg], minlength=w).max())
        ahead = 0
        while ahead < MAX_HALVINGS - level and widest * (2 ** (ahead + 2) - 1) <= budget:
            ahead += 1
        # depth j <= ahead below the open pieces: len(seg) * 2^j pieces, ordered (open piece, descendant)
        segs = [np.repeat(seg, 2**j) for j in range(ahead + 1)]
        idxs = [(idx[:, None] * 2**j + np.arange(2**j)).ravel() for j in range(ahead + 1)]
        # deeper, only the two halves of the piece at the segment's start (the point being located
        # sits there: near a singularity it is the piece that stays undecided)
        first = seg[idx == 0]
        chain = 0
        if len(first):
            widest = int(np.bincount(which[first], minlength=w).max())
            chain = min(MAX_HALVINGS - level - ahead, CHAIN_PIECES // (2 * widest))
        segs += [np.repeat(first, 2)] * chain
        idxs += [np.tile(np.arange(2), len(first))] * chain
        levs = [np.full(len(x), level + j) for j, x in enumerate(segs)]
        all_seg, all_idx, all_lev = np.concatenate(segs), np.concatenate(idxs), np.concatenate(levs)
        scale = np.power(2.0, -all_lev)
        t0, t1 = all_idx * scale, (all_idx + 1) * scale
        step = p1[all_seg] - p0[all_seg]
        a = p0[all_seg] + t0[:, None] * step
        b = p0[all_seg] + t1[:, None] * step
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        lab = np.empty(len(all_seg), dtype=np.int8)
        piece_mode = which[all_seg]
        per_box = getattr(mech, "enclose_modes", None)  # optional: every mode's boxes in one call
        if per_box is not None and len(np.unique(piece_mode)) > 1:
            lab[:] = label_cells(per_box(lo, hi, np.asarray(modes)[piece_mode]))
        else:
            for m in np.unique(piece_mode):
                mine = piece_mode == m
                lab[mine] = label_cells(mech.enclose(lo[mine], hi[mine], modes[m]))
        where_first = np.full(k, -1, dtype=np.int64)
        where_first[first] = np.arange(len(first))
        visited = np.ones(len(seg), dtype=bool)
        start = 0
        for j in range(ahead + chain + 1):
            s_j, i_j = segs[j], idxs[j]
            lab_j = lab[start : start + len(s_j)]
            start += len(s_j)
            refuted = visited & (lab_j != want[s_j]) & (lab_j != BOUNDARY)
            ok[s_j[refuted]] = False
            open_ = visited & (lab_j == BOUNDARY) & ok[s_j]
            over = np.bincount(which[s_j[open_]], minlength=w) > MAX_PIECES
            if over.any():  # too many pieces for that mode: its open segments fail
                stop = open_ & over[which[s_j]]
                ok[np.unique(s_j[stop])] = False
                open_ &= ~stop
            depth = j
            if j < ahead:
                visited = np.repeat(open_, 2)
            elif j < ahead + chain and (i_j[open_] == 0).all():  # the chain has all the children
                visited = np.zeros(2 * len(first), dtype=bool)
                q = where_first[s_j[open_]]
                visited[2 * q] = visited[2 * q + 1] = True
            else:
                break
        seg, idx = s_j[open_], i_j[open_]  # at level + depth
        if witness and len(seg) and level + depth >= WITNESS_LEVEL:
            check = witness if callable(witness) else modes
            ok[seg[_invalid_pose(mech, check, which, sign, p0, p1, seg, idx, level + depth)]] = False
            keep = ok[seg]
            seg, idx = seg[keep], idx[keep]
        level += depth + 1
        seg, idx = np.repeat(seg, 2), (2 * idx[:, None] + np.arange(2)).ravel()
    ok[seg] = False  # still undecided at the smallest piece
    return ok


def _invalid_pose(
    mech: Mechanism, modes: Sequence[WorkingMode] | PoseCheck, which: np.ndarray, sign: np.ndarray, p0: np.ndarray,
    p1: np.ndarray, seg: np.ndarray, idx: np.ndarray, level: int,
) -> np.ndarray:  # fmt: skip
    """Per open piece idx[i] / 2^level of segment seg[i]: a pose found on it whose configuration
    in the segment's mode is not valid of the segment's sign (the refutation: exact IK and det A
    at that pose). The search (det A near a double zero is about a parabola in t): the piece's
    ends and middle; the parabola's vertex through them and two poses h / 32 either side; the
    vertex of the parabola through those three."""
    h = np.power(2.0, -level)
    lo, hi = idx * h, (idx + 1) * h
    bad = np.zeros(len(seg), dtype=bool)
    centre, spread = lo + 0.5 * h, 0.5 * h
    for last in (False, False, True):
        ts = [centre] if last else [np.clip(centre - spread, lo, hi), centre, np.clip(centre + spread, lo, hi)]
        d = _signed_dets(mech, modes, which[seg], sign[seg], p0[seg], p1[seg], np.concatenate(ts))
        d = d.reshape(len(ts), len(seg))
        bad |= ~(d > mech.det_tolerance).all(axis=0)  # NaN (no valid configuration) included
        if last:
            break
        with np.errstate(divide="ignore", invalid="ignore"):  # the vertex, where the parabola is convex
            curve = d[0] - 2 * d[1] + d[2]
            shift = np.where(curve > 0, 0.5 * spread * (d[0] - d[2]) / curve, 0.0)
        centre, spread = np.clip(centre + np.nan_to_num(shift), lo, hi), h / 32
    return bad


def _signed_dets(
    mech: Mechanism, modes: Sequence[WorkingMode] | PoseCheck, which: np.ndarray, sign: np.ndarray, p0: np.ndarray,
    p1: np.ndarray, t: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """sign * det A of the configuration at p0 + t (p1 - p0) in mode modes[which] (t may hold
    several poses per segment, in blocks of len(p0)); NaN where it is not valid (out of reach or
    limits, constrained). `modes` may be a PoseCheck: its columns are then the modes."""
    reps = len(t) // len(p0)
    pose = np.tile(p0, (reps, 1)) + t[:, None] * np.tile(p1 - p0, (reps, 1))
    rows = np.arange(len(pose))
    if callable(modes):
        valid, det = modes(pose)
        w = np.tile(which, reps)
    else:
        order = {tuple(m): i for i, m in enumerate(mech.modes)}  # all_modes answers in mech.modes' order
        column = np.asarray([order[tuple(m)] for m in modes], dtype=np.int64)
        w = np.tile(column[which], reps)
        iks, dets = mech.all_modes(pose)
        valid, det = np.stack([ik.valid for ik in iks], axis=1), np.asarray(dets).T
    return np.where(valid[rows, w], np.tile(sign, reps) * det[rows, w], np.nan)
