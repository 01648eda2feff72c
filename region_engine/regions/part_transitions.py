"""Transitions carried by connected leaves: a connected part whose closure meets one leg's serial
singularity with both branches valid there.

A connected leaf (labels.py) crossed by leg i's singular surface holds, on the reachable side, the
valid part P_w of its sign in sheet w. A configuration X* found on the surface inside the leaf
(bisection of the leg's reach margin, as for transition cells) and valid in both w and v (v: w
with leg i flipped; the two configurations coincide there) with every constraint but leg i's
reach strictly satisfied (margins beyond the IK's tolerances, `Mechanism.constraint_margins`)
has a neighbourhood whose reachable side is valid in both sheets: so X* lies in the closure of
P_w, and of the set of sheet v that holds it, a connected part of v's leaf around X* or a
transition cell of v (whose reachable part, valid in both sheets, touches the inside leaves
around it). The aspects of the two are one R_j. Found from the connected leaves of either sheet.
"""

from __future__ import annotations

import numpy as np

from ..mechanisms.mechanism import PARTIAL, Mechanism, WorkingMode
from ..paving.labels import BOUNDARY, INSIDE_NEG, INSIDE_POS, connected_signs, is_connected, transition_sign
from ..paving.retraction import has_certificate
from ..paving.tree import CellTree, unique_rows

INTERIOR = 1e-9  # X* at least this far (in widths of its leaf) inside the leaf


def _interior(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    pad = INTERIOR * (hi - lo)
    return np.all((points > lo + pad) & (points < hi - pad), axis=1)


def margins_hold(mech: Mechanism, points: np.ndarray, mode: WorkingMode, leg: int, sign: int) -> np.ndarray:
    """Every column but leg `leg`'s serial ones beyond the IK's tolerance at the points (the last,
    det A, with the sign)."""
    margin, above, _ = mech.constraint_margins(points, mode)
    margin = margin.copy()
    margin[:, -1] *= sign
    keep = np.ones(margin.shape[1], dtype=bool)
    keep[list(mech.serial_columns[leg])] = False
    return (margin[:, keep] > above[keep]).all(axis=1)


def _holders(
    mech: Mechanism,
    tree: CellTree,
    mode: WorkingMode,
    other: WorkingMode,
    leg: int,
    sign: int,
    points: np.ndarray,
    aspect_of: np.ndarray,
    part_of: np.ndarray,
) -> np.ndarray:
    """Pairs (row, aspect) of sheet `mode`'s aspects whose closure holds the configuration at
    points[row] (a verified transition configuration): the part of its connected leaf, X* inside
    it; or, in a finest boundary leaf that is a transition cell with `other`, the inside leaves of
    the sign touching that cell."""
    col = 0 if sign > 0 else 1
    leaf = tree.locate(points)
    ok = leaf >= 0
    rows = np.flatnonzero(ok)
    out = [np.zeros((0, 2), dtype=np.int64)]
    if len(rows) == 0:
        return out[0]
    lf = leaf[rows]
    lo, hi = tree.bounds(lf)
    conn = is_connected(tree.label[lf])
    has = np.zeros(len(lf), dtype=bool)
    has[conn] = connected_signs(tree.label[lf[conn]])[:, col]
    part = has & _interior(points[rows], lo, hi)
    got = part_of[lf[part], col] if len(part_of) else np.zeros(0, dtype=np.int64)
    out.append(np.stack([rows[part], got], axis=1))
    fine = np.flatnonzero((tree.label[lf] == BOUNDARY) & (tree.level[lf] == tree.depth))
    if len(fine):
        enc_here, enc_there = mech.enclose(lo[fine], hi[fine], mode), mech.enclose(lo[fine], hi[fine], other)
        cell = fine[transition_sign(enc_here, enc_there, leg) == sign]
        if len(cell):
            near = tree.around(tree.depth, tree.index[lf[cell]], diagonal=True)
            keep = tree.label[near[:, 1]] == (INSIDE_POS if sign > 0 else INSIDE_NEG)
            out.append(np.stack([rows[cell[near[keep, 0]]], aspect_of[near[keep, 1]]], axis=1))
    pairs = np.concatenate(out)
    return unique_rows(pairs[pairs[:, 1] >= 0])


def part_transitions(
    mech: Mechanism,
    trees: list[CellTree],
    modes: tuple[WorkingMode, ...],
    aspect_of: list[np.ndarray],
    part_of: list[np.ndarray],
    configurations,
) -> list[tuple[int, int, int, np.ndarray, np.ndarray, float]]:
    """(aspect a, aspect b, leg, point, joints, score) per verified transition configuration in a
    connected leaf of either sheet; `configurations` is transitions.transition_configurations."""
    if not (has_certificate(mech) and hasattr(mech, "serial_columns")):
        return []
    out = []
    for w, mode in enumerate(modes):
        tw = trees[w]
        conn = np.flatnonzero(is_connected(tw.label))
        if len(conn) == 0:
            continue
        lo, hi = tw.bounds(conn)
        enc = mech.enclose(lo, hi, mode)
        has = connected_signs(tw.label[conn])
        for leg in range(mech.n_legs):
            flipped = tuple(-s if i == leg else s for i, s in enumerate(mode))
            v = modes.index(flipped)
            if v == w:
                continue
            crossed = enc.reach[:, leg] == PARTIAL
            for col, sign in enumerate((1, -1)):
                rows = np.flatnonzero(crossed & has[:, col])
                if len(rows) == 0:
                    continue
                points, joints, score = configurations(mech, lo[rows], hi[rows], mode, flipped, leg, sign)
                ok = (score > 0) & _interior(points, lo[rows], hi[rows])
                for m in (mode, flipped):
                    ok[ok] = margins_hold(mech, points[ok], m, leg, sign)
                good = np.flatnonzero(ok)
                if len(good) == 0:
                    continue
                mine = part_of[w][conn[rows[good]], col]
                theirs = _holders(mech, trees[v], flipped, mode, leg, sign, points[good], aspect_of[v], part_of[v])
                for r, b in theirs:
                    g = good[r]
                    out.append((int(mine[r]), int(b), leg, points[g], joints[g], float(score[g])))
    return out
