"""Connected valid parts of a cell: the certificate that lets a crossed cell stay a leaf.

A cell the enclosures leave undecided is a leaf all the same when, for each sign s of det A,
its valid part {f_c >= 0 for every constraint c, s det A > 0} is proven connected and whether it
is empty is known. The mechanism supplies interval enclosures of its constraint functions and
of their gradients over boxes (`Mechanism.constraint_boxes`, mechanism.py), and their exact
margins at poses; nothing here names a mechanism.

The proof (`_retract`): for some order of the axes, every constraint undecided over the cell is
monotone along the first axis with its valid side growing toward one common face; every one
still undecided on that face is monotone along the second axis toward one common edge; and
every one still undecided on the edge along the third toward one common end K (in n dimensions,
n such stages). Sliding a valid pose toward the face, then the edge, then K keeps it valid (the
constraints proven over a face stay proven there), so the part retracts onto the point K within
itself: it is connected, and non-empty exactly when K is valid, one exact evaluation
(`_corner_status`: K must be valid, or invalid, by more than the IK's tolerances; a K on a limit
surface or on det A = 0 leaves the cell unproven, since the part could be flat). A constraint
proven violated over the face or edge means the part is empty. Where a gradient enclosure is
unbounded (a serial singularity in the cell), no order is monotone and the cell is split.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..mechanisms.mechanism import ALL, NONE, PARTIAL, ConstraintBoxes, WorkingMode, exact_sign

CHUNK = 4000  # cells of the first certificate call (bounded temporaries) ...
CHUNK_VALUES = 112_000  # ... then this many cell-constraints per call: fewer, larger calls where a
# mechanism has few constraints (the 3-RPR's 7: 16,000 cells, its trees 15% less CPU than at 4,000;
# the 3-RRR's 13: 8,600 cells, the full-turn design's depth-7 trees 23.2 -> 18.6 s CPU, their peak
# memory 392 -> 538 MB)
SIGNS = (1, -1)  # columns of the result: det A > 0, det A < 0


def has_certificate(mech: Any) -> bool:
    """The mechanism supplies what the proof reads (constraint enclosures and margins)."""
    return hasattr(mech, "constraint_boxes") and hasattr(mech, "constraint_margins")


def signed(value: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """value (k, m, ...) with the det column (the last) multiplied by sign (k,): the functions
    valid where >= 0 (> 0) for that det A sign; an interval's ends are swapped where negated."""
    out = value.copy()
    neg = sign < 0
    out[neg, -1] = -value[neg, -1, ..., ::-1]
    return out


def status(value: np.ndarray, closed: np.ndarray) -> np.ndarray:
    """(k, m) ALL / PARTIAL / NONE of f_c >= 0 (closed) or > 0 over the boxes, value (k, m, 2)."""
    lo, hi = value[..., 0], value[..., 1]
    full = np.where(closed, lo >= 0, lo > 0)
    return np.where(full, ALL, np.where(hi < 0, NONE, PARTIAL)).astype(np.int8)


def connected_parts(
    mech: Any, lo: np.ndarray, hi: np.ndarray, mode: WorkingMode, corners: bool = False
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """(k, 2) int8 per det A sign (+, -): 1 when the cell's valid part of that sign is proven
    connected and non-empty, 0 when proven empty, -1 when unproven. With `corners`, also
    (k, 2, dim): where 1, the valid pose K the part retracts to (NaN elsewhere). `mode`: one
    working mode, or an array (k, legs) of one per cell (the mechanism's constraint_boxes then
    takes one per box: all sheets' cells of a tree level in one call)."""
    lo = np.asarray(lo, dtype=float).reshape(len(lo), -1)
    hi = np.asarray(hi, dtype=float).reshape(lo.shape)
    out = np.full((len(lo), 2), -1, dtype=np.int8)
    at = np.full((len(lo), 2, lo.shape[1]), np.nan)
    start, size = 0, CHUNK
    while start < len(lo):
        rows = slice(start, start + size)
        out[rows], at[rows], columns = _chunk(mech, lo[rows], hi[rows], _take(mode, rows))
        start, size = start + size, max(CHUNK, CHUNK_VALUES // max(columns, 1))
    return (out, at) if corners else out


def retractions(
    mech: Any, lo: np.ndarray, hi: np.ndarray, mode: Any, sign: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ok, corner K, order) per cell for its valid part of det A sign sign[i]: ok where the part
    is proven connected and non-empty (as connected_parts), K the valid pose it retracts to, and
    order (k, dim) the axes slid along, first to last: a valid pose X of the cell slides along
    order[0] to K's value on that axis, then along order[1], and so on, valid all the way (how a
    motion plan crosses a part, tasks/plan_path.py)."""
    lo = np.asarray(lo, dtype=float).reshape(len(lo), -1)
    hi = np.asarray(hi, dtype=float).reshape(lo.shape)
    sign = np.broadcast_to(np.asarray(sign), (len(lo),))
    k, n = lo.shape
    ok = np.zeros(k, dtype=bool)
    corner = np.full((k, n), np.nan)
    order = np.full((k, n), -1, dtype=np.int64)
    if k == 0:
        return ok, corner, order
    enc = mech.constraint_boxes(lo, hi, mode, gradients=True)
    st = status(signed(enc.value, sign), enc.closed)
    rows = np.flatnonzero((enc.extra == ALL) & ~(st == NONE).any(axis=1))
    if len(rows) == 0:
        return ok, corner, order
    enc0 = ConstraintBoxes(enc.value[rows], enc.grad[rows], enc.extra[rows], enc.closed)
    res, k_at, axes = _retract(mech, lo[rows], hi[rows], _take(mode, rows), sign[rows], st[rows] == PARTIAL, enc0)
    good = np.flatnonzero(res == 1)
    good = good[_corner_status(mech, k_at[good], _take(_take(mode, rows), good), sign[rows[good]]) == 1]
    ok[rows[good]] = True
    corner[rows[good]], order[rows[good]] = k_at[good], axes[good]
    return ok, corner, order


def corner_codes(lo: np.ndarray, hi: np.ndarray, corner: np.ndarray) -> np.ndarray:
    """(k, 2) int8: each part's corner K (k, 2, n) as the vertex of its box [lo, hi] (bit d set:
    K_d = hi_d); -1 where there is none."""
    up = corner == hi[:, None, :]
    code = (up * (1 << np.arange(lo.shape[1]))).sum(axis=-1)
    return np.where(np.isnan(corner).any(axis=-1), -1, code).astype(np.int8)


def corner_poses(lo: np.ndarray, hi: np.ndarray, code: np.ndarray) -> np.ndarray:
    """The vertices (k, n) of boxes [lo, hi] named by `code` (k,) (corner_codes); NaN where -1."""
    bits = (code[:, None] >> np.arange(lo.shape[1])) & 1
    out = np.where(bits == 1, hi, lo)
    return np.where((code < 0)[:, None], np.nan, out)


def _per_box(mode: Any) -> bool:
    return isinstance(mode, np.ndarray) and mode.ndim == 2


def _take(mode: Any, rows: Any) -> Any:
    """The modes of boxes `rows`: one working mode for all, or rows of a per-box array."""
    return mode[rows] if _per_box(mode) else mode


def _by_mode(fn: Any, points: np.ndarray, mode: Any) -> list[tuple[np.ndarray, Any]]:
    """fn(points, m) per working mode m of the points (one call when `mode` is one mode):
    [(rows, result)]."""
    if not _per_box(mode):
        return [(np.arange(len(points)), fn(points, mode))]
    modes, which = np.unique(mode, axis=0, return_inverse=True)
    which = which.ravel()
    out = []
    for m, row in enumerate(modes):
        rows = np.flatnonzero(which == m)
        out.append((rows, fn(points[rows], tuple(int(x) for x in row))))
    return out


def _chunk(mech: Any, lo: np.ndarray, hi: np.ndarray, mode: Any) -> tuple[np.ndarray, np.ndarray, int]:
    """connected_parts' (status, corners) of one chunk of cells, and the mechanism's number of
    constraint columns."""
    k, n = lo.shape
    enc = mech.constraint_boxes(lo, hi, mode, gradients=True)
    out = np.full((k, 2), -1, dtype=np.int8)
    at = np.full((k, 2, n), np.nan)
    cells = np.repeat(np.arange(k), 2)  # one row per (cell, sign)
    sign = np.tile(np.asarray(SIGNS), k)
    col = np.tile(np.arange(2), k)
    st = status(signed(enc.value[cells], sign), enc.closed)
    extra = enc.extra[cells]
    empty = (extra == NONE) | (st == NONE).any(axis=1)
    out[cells[empty], col[empty]] = 0
    todo = np.flatnonzero(~empty & (extra == ALL))
    if len(todo):
        enc0 = ConstraintBoxes(enc.value[cells[todo]], enc.grad[cells[todo]], extra[todo], enc.closed)
        row_mode = _take(mode, cells[todo])
        res, corner, _ = _retract(mech, lo[cells[todo]], hi[cells[todo]], row_mode, sign[todo], st[todo] == PARTIAL,
                                  enc0)  # fmt: skip
        check = np.flatnonzero(res == 1)
        if len(check):
            res[check] = _corner_status(mech, corner[check], _take(row_mode, check), sign[todo[check]])
        out[cells[todo], col[todo]] = res
        got = res == 1
        at[cells[todo[got]], col[todo[got]]] = corner[got]
    return out, at, enc.value.shape[1]


def _retract(
    mech: Any,
    lo: np.ndarray,
    hi: np.ndarray,
    mode: Any,
    sign: np.ndarray,
    active: np.ndarray,
    enc0: ConstraintBoxes,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(result, corner, order) per box and sign: 1 the retraction holds for some axis order (corner
    K found, still to be checked; `order` the axes slid along, first to last), 0 a constraint
    proven violated on the face or edge it retracts to (empty), -1 no order works. Orders are tried
    as itertools.permutations lists them, the first that decides wins; orders sharing their first
    axes share those faces' enclosures."""
    k, n = lo.shape
    result = np.full(k, -1, dtype=np.int8)
    corner = np.full((k, n), np.nan)
    order = np.full((k, n), -1, dtype=np.int64)
    grad0 = signed(enc0.grad, sign)

    def descend(rows: np.ndarray, b_lo: np.ndarray, b_hi: np.ndarray, act: np.ndarray, grad: np.ndarray,
                axes: tuple[int, ...], done: tuple[int, ...] = ()) -> None:  # fmt: skip
        """Cells `rows` with box [b_lo, b_hi] (axes already fixed), undecided constraints act and
        their gradients over the box: try every order of the remaining `axes`."""
        for axis in axes:
            live = np.flatnonzero(result[rows] < 0)  # decided by an earlier order: skip
            if len(live) == 0:
                return
            d = grad[live][:, :, axis]  # (j, m, 2)
            a = act[live]
            inc = (~a | (d[..., 0] >= 0)).all(axis=1)  # every undecided f_c grows with x_axis
            dec = (~a | (d[..., 1] <= 0)).all(axis=1)
            ok = np.flatnonzero(inc | dec)
            if len(ok) == 0:
                continue
            live = live[ok]
            to_lo = dec[ok]  # as the first version: the low end when both hold
            f_lo, f_hi = b_lo[live].copy(), b_hi[live].copy()
            end = np.where(to_lo, f_lo[:, axis], f_hi[:, axis])
            f_lo[:, axis] = f_hi[:, axis] = end
            rest = tuple(x for x in axes if x != axis)
            if not rest:
                result[rows[live]] = 1
                corner[rows[live]] = f_lo
                order[rows[live]] = (*done, axis)
                continue
            enc = _boxes_once(mech, f_lo, f_hi, _take(mode, rows[live]))
            st = status(signed(enc.value, sign[rows[live]]), enc0.closed)
            a = act[live]
            gone = (a & (st == NONE)).any(axis=1)  # nothing valid on the face: the part is empty
            result[rows[live[gone]]] = 0
            keep = ~gone
            descend(rows[live[keep]], f_lo[keep], f_hi[keep], a[keep] & (st[keep] != ALL),
                    signed(enc.grad[keep], sign[rows[live[keep]]]), rest, (*done, axis))  # fmt: skip

    descend(np.arange(k), lo, hi, active, grad0, tuple(range(n)))
    return result, corner, order


def _boxes_once(mech: Any, lo: np.ndarray, hi: np.ndarray, mode: Any) -> ConstraintBoxes:
    """constraint_boxes with gradients over boxes some of which repeat with their mode (the faces
    of both det A signs' retractions, or of several sheets, often coincide): each once."""
    key = np.concatenate([lo, hi] + ([np.asarray(mode, dtype=float)] if _per_box(mode) else []), axis=1)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    if len(first) == len(lo):
        return mech.constraint_boxes(lo, hi, mode, gradients=True)
    enc = mech.constraint_boxes(lo[first], hi[first], _take(mode, first), gradients=True)
    inv = inv.ravel()
    return ConstraintBoxes(enc.value[inv], enc.grad[inv], enc.extra[inv], enc.closed)


def _corner_status(mech: Any, poses: np.ndarray, mode: Any, sign: np.ndarray) -> np.ndarray:
    """Per retraction corner K: 1 when K is valid with margins (every margin above the IK's
    tolerance, s det A above det_tolerance, and the IK itself finds it valid of sign s): the part
    then holds a neighbourhood of K in the cell, a set of positive volume; 0 when K is invalid
    beyond them (a constraint violated at K was undecided through every retraction, since K lies
    on every face and edge where one was proven, so it is smallest at K over the whole cell: no
    pose of the cell is valid, even to the IK's tolerances); -1 in between (K on a limit or on
    det A = 0: the cell is split)."""
    out = np.full(len(poses), -1, dtype=np.int8)
    for rows, (margin, valid_above, invalid_below) in _by_mode(mech.constraint_margins, poses, mode):
        margin = margin.copy()
        margin[:, -1] *= sign[rows]
        strict = (margin > valid_above).all(axis=1)
        if strict.any():
            strict[strict] = _exact_sign(mech, poses[rows[strict]], _take(mode, rows[strict])) == sign[rows[strict]]
        empty = (margin <= invalid_below).any(axis=1)
        out[rows] = np.where(strict, 1, np.where(empty, 0, -1))
    return out


def _exact_sign(mech: Any, poses: np.ndarray, mode: Any) -> np.ndarray:
    """mechanism.exact_sign with one mode per call or one per pose."""
    out = np.zeros(len(poses), dtype=np.int8)
    for rows, got in _by_mode(lambda p, m: exact_sign(mech, p, m), poses, mode):
        out[rows] = got
    return out
