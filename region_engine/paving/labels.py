"""Cell labels and what a cell enclosure proves (generic over mechanisms).

inside(+) / inside(-): every point of the cell has a configuration in this working
mode, within joint limits, free (when the mechanism has obstacles, link collisions or
passive limits), with det A strictly of that sign. outside: no point has
one. boundary: undecided at this size. connected(+), connected(-), connected(+-): undecided,
but the valid part of each sign is proven connected (non-empty for the signs named, empty for
the others) by the mechanism's `connected_parts`: such a cell stays a leaf above the deepest
level, and which part a point lies in is decided point by point (exact IK).
"""

from __future__ import annotations

import numpy as np

from ..mechanisms.mechanism import ALL, NONE, PARTIAL, CellEnclosure

OUTSIDE, INSIDE_POS, INSIDE_NEG, BOUNDARY = 0, 1, 2, 3
CONNECTED_POS, CONNECTED_NEG, CONNECTED_BOTH = 4, 5, 6
LABEL_NAMES = {
    OUTSIDE: "outside",
    INSIDE_POS: "inside(+)",
    INSIDE_NEG: "inside(-)",
    BOUNDARY: "boundary",
    CONNECTED_POS: "connected(+)",
    CONNECTED_NEG: "connected(-)",
    CONNECTED_BOTH: "connected(+-)",
}


def label_sign(label: np.ndarray) -> np.ndarray:
    return np.where(label == INSIDE_POS, 1, np.where(label == INSIDE_NEG, -1, 0))


def is_connected(label: np.ndarray) -> np.ndarray:
    """Leaves whose valid parts are proven connected (labels connected(+), (-), (+-))."""
    return label >= CONNECTED_POS


def connected_signs(label: np.ndarray) -> np.ndarray:
    """(k, 2) bool: the leaf has a connected valid part of det A sign + (column 0) / - (1)."""
    label = np.asarray(label)
    return np.stack([(label == CONNECTED_POS) | (label == CONNECTED_BOTH), label >= CONNECTED_NEG], axis=1)


def connected_label(parts: np.ndarray) -> np.ndarray:
    """Label of cells from `Mechanism.connected_parts`' (k, 2): connected(...) when both signs are
    proven (outside when both parts are empty), boundary when either is not."""
    pos, neg = parts[:, 0], parts[:, 1]
    out = np.full(len(parts), BOUNDARY, dtype=np.int8)
    proven = (pos >= 0) & (neg >= 0)
    out[proven & (pos == 1) & (neg == 1)] = CONNECTED_BOTH
    out[proven & (pos == 1) & (neg == 0)] = CONNECTED_POS
    out[proven & (pos == 0) & (neg == 1)] = CONNECTED_NEG
    out[proven & (pos == 0) & (neg == 0)] = OUTSIDE
    return out


def label_cells(enc: CellEnclosure) -> np.ndarray:
    full = (enc.reach == ALL).all(axis=1) & (enc.limits == ALL).all(axis=1)
    empty = (enc.reach == NONE).any(axis=1) | (enc.limits == NONE).any(axis=1)
    if enc.free is not None:  # free configurations: every one of the cell free / none
        full &= enc.free == ALL
        empty |= enc.free == NONE
    out = np.full(len(enc.det_sign), BOUNDARY, dtype=np.int8)
    out[full & (enc.det_sign > 0)] = INSIDE_POS
    out[full & (enc.det_sign < 0)] = INSIDE_NEG
    out[empty] = OUTSIDE
    return out


def _limits_and_free(enc: CellEnclosure) -> np.ndarray:
    ok = (enc.limits == ALL).all(axis=1)
    if enc.free is not None:
        ok &= enc.free == ALL
    return ok


def transition_candidates(enc_w: CellEnclosure, leg: int) -> np.ndarray:
    """Cells that sheet w's enclosure alone lets be transition cells across `leg` (the part of
    transition_sign's test on w): only that leg's reach undecided, joints within limits, free,
    det A of a strict sign. Only these need enclosing in the other sheet."""
    others = np.delete(np.arange(enc_w.reach.shape[1]), leg)
    ok = (enc_w.reach[:, leg] == PARTIAL) & (enc_w.reach[:, others] == ALL).all(axis=1)
    return ok & _limits_and_free(enc_w) & (enc_w.det_sign != 0)


def transition_sign(enc_w: CellEnclosure, enc_v: CellEnclosure, leg: int) -> np.ndarray:
    """Sign of cells that join sheet w to sheet v (v = w with `leg` flipped), else 0.

    Only the leg's reach is undecided (its serial singularity crosses the cell), every
    other leg reaches, every joint is in its limits over the reachable part, and det A
    has the same strict sign there in both sheets.
    """
    ok = transition_candidates(enc_w, leg) & _limits_and_free(enc_v) & (enc_w.det_sign == enc_v.det_sign)
    return np.where(ok, enc_w.det_sign, 0).astype(np.int8)
