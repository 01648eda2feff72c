"""Transitions between aspects across one leg's serial singularity, and their witnesses.

A transition cell (labels.transition_sign) joins the inside cells of sheets w and v
(w with one leg flipped) that touch it; folds.py adds the joins through a folded leg that
the mechanism proves in joint space. Each join keeps one transition configuration,
found on the singularity inside the cell by bisection of the mechanism's reach margin
and verified exactly: the other legs reach, joints in limits, det A of the join's sign.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..mechanisms.mechanism import Mechanism, WorkingMode
from ..paving.labels import BOUNDARY, INSIDE_NEG, INSIDE_POS, transition_candidates, transition_sign
from ..paving.tree import CellTree, unique_rows
from .folds import fold_transitions
from .part_transitions import part_transitions

SNAP = 1e-9  # how far past the singularity a bisected point may be snapped onto it


@dataclass(frozen=True)
class Transition:
    """Edge of the aspect graph: aspects a and b meet across `leg`'s serial singularity."""

    a: int
    b: int
    leg: int
    point: tuple[float, ...]
    joints: tuple[float, ...]


def singular_points(mech: Mechanism, lo: np.ndarray, hi: np.ndarray, leg: int) -> tuple[np.ndarray, np.ndarray]:
    """A point on `leg`'s singularity per cell, by bisection between samples of both signs."""
    n = lo.shape[1]
    grid = np.asarray(list(itertools.product(np.linspace(0, 1, 5), repeat=n)))
    pts = lo[:, None, :] + grid[None] * (hi - lo)[:, None, :]
    margin = mech.reach_margin(pts.reshape(-1, n), leg)[:, 0].reshape(len(lo), -1)
    has = (margin > 0).any(axis=1) & (margin < 0).any(axis=1)
    rows = np.arange(len(lo))
    good = pts[rows, np.argmax(margin, axis=1)]
    bad = pts[rows, np.argmin(margin, axis=1)]
    for _ in range(60):
        mid = 0.5 * (good + bad)
        pos = mech.reach_margin(mid, leg)[:, 0] > 0
        new_good = np.where(pos[:, None], mid, good)
        new_bad = np.where(pos[:, None], bad, mid)
        if np.array_equal(new_good, good) and np.array_equal(new_bad, bad):
            break  # every pair is down to neighbouring floats: more halvings change nothing
        good, bad = new_good, new_bad
    return good, has


def transition_configurations(
    mech: Mechanism,
    lo: np.ndarray,
    hi: np.ndarray,
    mode: WorkingMode,
    flipped: WorkingMode,
    leg: int,
    sign: np.ndarray | int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A configuration on `leg`'s singularity in each cell, verified exactly: (points, joints,
    score). score is |det A| where the configuration is one of both sheets (same joints), the
    other legs reach, joints are in limits and det A has the strict sign `sign`; else -1."""
    points, ok = singular_points(mech, lo, hi, leg)
    ik_w = mech.inverse_kinematics(points, mode, tol=SNAP)
    ik_v = mech.inverse_kinematics(points, flipped, tol=SNAP)
    others = [i for i in range(mech.n_legs) if i != leg]
    det = mech.det_a(points, np.nan_to_num(ik_w.joints))
    ok &= ik_w.in_limits.all(axis=1) & ik_w.reach[:, others].all(axis=1)
    ok &= np.all(np.abs(ik_w.joints - ik_v.joints) < 1e-6, axis=1)
    ok &= (np.sign(det) == sign) & (np.abs(det) > mech.det_tolerance)
    if ik_w.violated is not None:  # a transition configuration must itself be free
        ok &= ik_w.violated < 0
    return points, ik_w.joints, np.where(ok, np.abs(det), -1.0)


def _touching_aspects(tree: CellTree, cells_index: np.ndarray, sign: np.ndarray, aspect_of: np.ndarray) -> np.ndarray:
    """Unique (row, aspect) for inside(sign[row]) leaves touching transition cell `row`."""
    near = tree.around(tree.depth, cells_index, diagonal=True)
    keep = tree.label[near[:, 1]] == np.where(sign[near[:, 0]] > 0, INSIDE_POS, INSIDE_NEG)
    pairs = np.stack([near[keep, 0], aspect_of[near[keep, 1]]], axis=1)
    return unique_rows(pairs) if len(pairs) else pairs


def _joins(
    tw: CellTree, tv: CellTree, cells: np.ndarray, sign: np.ndarray, asp_w: np.ndarray, asp_v: np.ndarray
) -> np.ndarray:
    """(row, aspect of w, aspect of v) for every transition cell touching both."""
    aw = _touching_aspects(tw, tw.index[cells], sign, asp_w)
    av = _touching_aspects(tv, tw.index[cells], sign, asp_v)
    if len(aw) == 0 or len(av) == 0:
        return np.zeros((0, 3), dtype=np.int64)
    start = np.searchsorted(av[:, 0], aw[:, 0], side="left")
    stop = np.searchsorted(av[:, 0], aw[:, 0], side="right")
    count = stop - start
    rep = np.repeat(np.arange(len(aw)), count)
    offs = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    return np.stack([aw[rep, 0], aw[rep, 1], av[start[rep] + offs, 1]], axis=1)


def find_transitions(
    mech: Mechanism,
    trees: list[CellTree],
    modes: tuple[WorkingMode, ...],
    aspect_of: list[np.ndarray],
    part_of: list[np.ndarray] | None = None,
    reach: dict[int, tuple[np.ndarray, np.ndarray]] | None = None,
) -> list[Transition]:
    """All aspect pairs joined by some transition cell, connected part crossed by a serial
    singularity (part_transitions.py, with `part_of`) or fold bridge, each with one verified
    witness. `reach`, if given, receives per sheet enclosed its finest boundary leaves and their
    reach enclosure (crossings.py reads them again)."""
    best: dict[tuple[int, int], tuple[float, Transition]] = {}
    for w, mode in enumerate(modes):
        tw = trees[w]
        finest = np.flatnonzero((tw.label == BOUNDARY) & (tw.level == tw.depth))
        enc_w = None  # the finest boundary cells enclosed in sheet w, once for all its legs
        for leg in range(mech.n_legs):
            flipped = tuple(-s if i == leg else s for i, s in enumerate(mode))
            v = modes.index(flipped)
            if v <= w or len(finest) == 0:  # v == w: a leg with one branch only (no singularity)
                continue
            tv = trees[v]
            if enc_w is None:
                enc_w = mech.enclose(*tw.bounds(finest), mode)
                if reach is not None:
                    reach[w] = (finest, enc_w.reach)
            cand = transition_candidates(enc_w, leg)
            if not cand.any():
                continue
            cells = finest[cand]
            lo, hi = tw.bounds(cells)
            sign = transition_sign(enc_w.take(cand), mech.enclose(lo, hi, flipped), leg)
            keep = sign != 0
            cells, lo, hi, sign = cells[keep], lo[keep], hi[keep], sign[keep]
            if len(cells) == 0:
                continue
            joins = _joins(tw, tv, cells, sign, aspect_of[w], aspect_of[v])
            if len(joins) == 0:
                continue
            rows = np.unique(joins[:, 0])
            points, joints, score = transition_configurations(mech, lo[rows], hi[rows], mode, flipped, leg, sign[rows])
            score = score[np.searchsorted(rows, joins[:, 0])]
            for i in np.flatnonzero(score > 0):
                row, a, b = joins[i]
                key = (int(min(a, b)), int(max(a, b)))
                if key not in best or score[i] > best[key][0]:
                    j = int(np.searchsorted(rows, row))
                    t = Transition(key[0], key[1], leg, tuple(points[j].tolist()), tuple(joints[j].tolist()))
                    best[key] = (float(score[i]), t)
    configurations = transition_configurations
    parts = [] if part_of is None else part_transitions(mech, trees, modes, aspect_of, part_of, configurations)
    for a, b, leg, point, joints, score in parts:
        key = (min(a, b), max(a, b))
        if key not in best or score > best[key][0]:
            best[key] = (score, Transition(key[0], key[1], leg, tuple(point.tolist()), tuple(joints.tolist())))
    for a, b, leg, point, joints in fold_transitions(mech, trees, modes, aspect_of, part_of):  # proven in joint space
        best.setdefault((a, b), (0.0, Transition(a, b, leg, point, joints)))
    return [best[k][1] for k in sorted(best)]
