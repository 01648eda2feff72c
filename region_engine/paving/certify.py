"""Certified straight moves: a segment lies in one sheet's inside(sign) set everywhere.

Bisection over the segment parameter with the mechanism's cell enclosures over each
piece's bounding box: proven pieces are dropped, refuted or too-small pieces fail the
segment. A success is a proof (up to the enclosures' padding); a failure only means
"not proven at this depth".
"""

from __future__ import annotations

import numpy as np

from ..mechanisms.mechanism import Mechanism, WorkingMode
from .labels import BOUNDARY, label_cells

MAX_HALVINGS = 24
MAX_PIECES = 200_000


def certify_segments(
    mech: Mechanism, mode: WorkingMode, sign: np.ndarray | int, p0: np.ndarray, p1: np.ndarray
) -> np.ndarray:
    """For each segment p0[i] -> p1[i]: proven to stay inside(sign[i]) of sheet `mode`."""
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    k = len(p0)
    sign = np.broadcast_to(np.asarray(sign), (k,))
    want = np.where(sign > 0, 1, 2)  # INSIDE_POS, INSIDE_NEG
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
    ok[seg] = False  # still undecided at the smallest piece
    return ok
