"""Transitions through a folded leg, from the mechanism's joint-space bridges.

A mechanism may offer `fold_bridges()`: proven paths of regular configurations (det A of one
strict sign, joints in limits) through one leg's serial singularity, whose two ends are in
working modes that differ in that leg (five_bar_folds.py proves them for the five-bar). Such a
path joins the aspects holding its ends, wherever the cells are too coarse to see it; bridges
of one family join every aspect their ends reach in one sheet to every one in the other. An end is
placed in its aspect only by a proof: its point lies in an inside cell of its sheet with the
bridge's sign, or a certified segment links it to one nearby; and the sheet's configuration at
that point is the end's (same joints), so the aspect is the one the path reaches.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..mechanisms.mechanism import JointBridge, Mechanism, WorkingMode
from ..paving.certify import certify_segments
from ..paving.labels import is_connected, label_sign
from ..paving.tree import CellTree, unique_rows

REACH = 3  # cells around an end searched for an inside cell to link to by a certified segment
MAX_GAP_CELLS = 64  # bridges for singular circles up to this many finest cells across (larger: cells see them)


def _place(
    mech: Mechanism,
    tree: CellTree,
    mode: WorkingMode,
    aspect_of: np.ndarray,
    p: np.ndarray,
    q: np.ndarray,
    sign: np.ndarray,
    part_of: np.ndarray | None = None,
) -> np.ndarray:
    """Aspect of each configuration (p[i], q[i]) of sheet `mode` with det A sign sign[i], proven, else -1:
    its point in an inside leaf of the sign, or in a connected leaf with a part of the sign (the
    valid configuration is in that part), or a certified segment away from an inside leaf."""
    ik = mech.inverse_kinematics(p, mode)
    same = np.all(np.abs(np.angle(np.exp(1j * (ik.joints - q)))) < 1e-9, axis=1)
    out = np.full(len(p), -1, dtype=np.int64)
    leaf = tree.locate(p)
    hit = ik.valid & same & (leaf >= 0)
    hit[hit] &= label_sign(tree.label[leaf[hit]]) == sign[hit]
    out[hit] = aspect_of[leaf[hit]]
    if part_of is not None and len(part_of):
        d = mech.det_a(p, np.nan_to_num(ik.joints))
        in_part = ik.valid & same & (leaf >= 0) & (out < 0) & (np.sign(d) == sign) & (np.abs(d) > mech.det_tolerance)
        rows = np.flatnonzero(in_part)
        rows = rows[is_connected(tree.label[leaf[rows]])]
        col = np.where(sign[rows] > 0, 0, 1)
        out[rows] = part_of[leaf[rows], col]
    todo = np.flatnonzero(ik.valid & same & (out < 0))
    if len(todo) == 0:
        return out
    n = 2**tree.depth
    idx = np.clip(np.floor((p[todo] - tree.box_lo) / (tree.box_hi - tree.box_lo) * n).astype(np.int64), 0, n - 1)
    offs = sorted(itertools.product(range(-REACH, REACH + 1), repeat=tree.dim), key=lambda o: sum(x * x for x in o))
    off = np.asarray(offs[1:])
    nb = (idx[:, None, :] + off[None]).reshape(-1, tree.dim)
    row = np.repeat(np.arange(len(todo)), len(off))
    ok = np.all((nb >= 0) & (nb < n), axis=1)
    nb, row = nb[ok], row[ok]
    lf = tree.containing(tree.depth, nb)
    good = lf >= 0
    row, lf = row[good], lf[good]
    good = (label_sign(tree.label[lf]) == sign[todo][row]) & (aspect_of[lf] >= 0)
    row, lf = row[good], lf[good]
    _, first = unique_rows(np.stack([row, lf], 1), return_index=True)
    first = np.sort(first)
    row, lf = row[first], lf[first]
    keep = (np.arange(len(row)) - np.searchsorted(row, row)) < 4  # the 4 nearest per end
    row, lf = row[keep], lf[keep]
    if len(row) == 0:
        return out
    lo, hi = tree.bounds(lf)
    cert = certify_segments(mech, mode, sign[todo][row], p[todo][row], 0.5 * (lo + hi))
    for r, a in zip(row[cert][::-1], aspect_of[lf[cert]][::-1], strict=True):  # nearest success wins
        out[todo[r]] = a
    return out


def fold_transitions(
    mech: Mechanism,
    trees: list[CellTree],
    modes: tuple[WorkingMode, ...],
    aspect_of: list[np.ndarray],
    part_of: list[np.ndarray] | None = None,
) -> list[tuple[int, int, int, tuple[float, ...], tuple[float, ...]]]:
    """(aspect a < b, leg, via point, via joints) per pair of aspects that some bridge joins,
    with its via farthest from a parallel singularity (largest |det A|)."""
    bridges_of = getattr(mech, "fold_bridges", None)
    if bridges_of is None:
        return []
    tree = trees[0]
    cell = float(np.linalg.norm((tree.box_hi - tree.box_lo) / 2**tree.depth))
    bridges = bridges_of(MAX_GAP_CELLS * cell)
    if not bridges:
        return []
    placed = np.full((len(bridges), 2), -1, dtype=np.int64)
    for s, mode in enumerate(modes):
        rows = [(i, e) for i, br in enumerate(bridges) for e in range(2) if br.ends[e][0] == mode]
        if not rows:
            continue
        p = np.asarray([bridges[i].ends[e][1] for i, e in rows])
        q = np.asarray([bridges[i].ends[e][2] for i, e in rows])
        sign = np.asarray([bridges[i].sign for i, _ in rows])
        got = _place(mech, trees[s], mode, aspect_of[s], p, q, sign, None if part_of is None else part_of[s])
        for (i, e), a in zip(rows, got, strict=True):
            placed[i, e] = a
    via_p = np.asarray([br.via_point for br in bridges])
    score = np.abs(mech.det_a(via_p, np.asarray([br.via_joints for br in bridges])))
    found: dict[tuple[int, int], tuple[float, tuple]] = {}

    def join(a: int, b: int, br: JointBridge, sc: float) -> None:
        key = (int(min(a, b)), int(max(a, b)))
        if a != b and (key not in found or sc > found[key][0]):  # the via farthest from det A = 0
            found[key] = (sc, (key[0], key[1], br.leg, br.via_point, br.via_joints))

    families: dict[int, tuple[set[int], set[int], list[tuple[JointBridge, float]]]] = {}
    for br, (a, b), sc in zip(bridges, placed, score, strict=True):
        if a >= 0 and b >= 0:
            join(int(a), int(b), br, float(sc))
        if br.family >= 0:  # every end of one family lies in one R_j: join across its two sheets
            up, down, vias = families.setdefault(br.family, (set(), set(), []))
            for (mode, _, _), asp in zip(br.ends, (a, b), strict=True):
                if asp >= 0:
                    (up if mode[br.leg] > 0 else down).add(int(asp))
            vias.append((br, float(sc)))
    for up, down, vias in families.values():
        br, sc = max(vias, key=lambda v: v[1])
        for a in up:
            for b in down:
                join(a, b, br, sc)
    return [found[k][1] for k in sorted(found)]
