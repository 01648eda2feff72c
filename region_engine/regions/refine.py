"""Joins a cell too coarse to see: local refinement around aspects not yet joined.

A join needs a transition cell. Where two aspects of one sign meet only across a serial
singularity a few cells small (a leg folded with the platform near its base, say), no
finest cell qualifies. Around such places (clusters of finest boundary cells touching
both aspects), the cells are split up to EXTRA more levels where still open in either sheet
(subdivide.py) and classified in both; a path inside(w) children -> transition child ->
inside(v) children between the two aspects' inside cells is a join, as certain as any other
(children touch as closed boxes).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..mechanisms.mechanism import NONE, PARTIAL, CellEnclosure, Mechanism, WorkingMode
from ..paving.labels import BOUNDARY, INSIDE_NEG, INSIDE_POS, OUTSIDE, label_cells, transition_sign
from ..paving.tree import CellTree, connected_components
from .subdivide import Judge, Subdivision, outer_pixels, refinements, touching
from .transitions import Transition, transition_configurations

EXTRA = 5  # levels below the deepest cells
MAX_CLUSTER = 400  # finest cells refined together at most
GROW = {2: 3, 3: 1}  # by dimension: boundary cells this many cells around a seed join its cluster


def refined_transitions(
    mech: Mechanism,
    trees: list[CellTree],
    modes: tuple[WorkingMode, ...],
    aspect_of: list[np.ndarray],
    aspect_sign: np.ndarray,
    joined: np.ndarray,
) -> list[Transition]:
    """Transitions found by refinement between aspects whose components (`joined`) differ."""
    found: dict[tuple[int, int], Transition] = {}
    finest: dict[int, tuple[np.ndarray, CellEnclosure]] = {}  # sheet -> its finest boundary cells, enclosed
    for w, mode in enumerate(modes):
        for leg in range(mech.n_legs):
            flipped = tuple(-s if i == leg else s for i, s in enumerate(mode))
            v = modes.index(flipped)
            if v <= w:  # v == w: a leg with one branch only (no serial singularity to cross)
                continue
            seeds = None
            for sign in (1, -1):
                a_set = np.flatnonzero((aspect_sign > 0) == (sign > 0))
                a_w = [a for a in a_set if np.any(aspect_of[w] == a)]
                a_v = [a for a in a_set if np.any(aspect_of[v] == a)]
                if not any(joined[a] != joined[b] for a in a_w for b in a_v):
                    continue
                pair = _Pair(mech, trees[w], trees[v], modes, aspect_of, joined, w, v, leg, sign)
                seeds = _seeds(pair, finest) if seeds is None else seeds
                found.update(_refine_pair(pair, seeds))
    return [found[k] for k in sorted(found)]


def _neighbourhood(tree: CellTree, index: np.ndarray, reach: int, with_self: bool) -> np.ndarray:
    """Pairs (row, leaf) of leaves holding the deepest cells within `reach` cells of index[row]
    (a periodic axis wraps: the first and last cells touch)."""
    offs = [o for o in itertools.product(range(-reach, reach + 1), repeat=tree.dim) if with_self or any(o)]
    off = np.asarray(offs, dtype=np.int64)
    nb = (index[:, None, :] + off[None]).reshape(-1, tree.dim)
    rows = np.repeat(np.arange(len(index)), len(off))
    tree.wrap_cells(nb, tree.depth)
    ok = np.all((nb >= 0) & (nb < 2**tree.depth), axis=1)
    leaf = tree.containing(tree.depth, nb[ok])
    hit = leaf >= 0
    key = np.unique(rows[ok][hit] * np.int64(len(tree.label)) + leaf[hit])  # one sort of int64 keys
    return np.stack([key // len(tree.label), key % len(tree.label)], axis=1)


@dataclass(frozen=True)
class _Pair:
    """Sheets w and v (w with `leg` flipped), the sign looked at, and what is joined so far."""

    mech: Mechanism
    tw: CellTree
    tv: CellTree
    modes: tuple[WorkingMode, ...]
    aspect_of: list[np.ndarray]
    joined: np.ndarray
    w: int
    v: int
    leg: int
    sign: int

    @property
    def inside(self) -> int:
        return INSIDE_POS if self.sign > 0 else INSIDE_NEG


def _seeds(pair: _Pair, finest: dict[int, tuple[np.ndarray, CellEnclosure]]) -> np.ndarray:
    """Sheet w's finest boundary cells the leg's serial singularity may cross, not proven
    transition cells: a transition may hide below them. `finest` keeps each sheet's cells and
    their enclosure (every leg and both signs read them); sheet v's is of the crossed cells only."""
    mech, tw, w, leg = pair.mech, pair.tw, pair.w, pair.leg
    if w not in finest:
        cells = np.flatnonzero((tw.label == BOUNDARY) & (tw.level == tw.depth))
        finest[w] = (cells, mech.enclose(*tw.bounds(cells), pair.modes[w]))
    cells, enc = finest[w]
    crossed = enc.reach[:, leg] == PARTIAL
    cells, enc_w = cells[crossed], enc.take(crossed)
    enc_v = mech.enclose(*tw.bounds(cells), pair.modes[pair.v])
    seeds = transition_sign(enc_w, enc_v, leg) == 0
    if enc_w.free is not None:  # no child of a cell with no free configuration in a sheet is a transition
        seeds &= (enc_w.free != NONE) & (enc_v.free != NONE)
    return cells[seeds]


def _refine_pair(pair: _Pair, seeds: np.ndarray) -> dict[tuple[int, int], Transition]:
    tw, tv, aspect_of, joined = pair.tw, pair.tv, pair.aspect_of, pair.joined
    w, v, inside = pair.w, pair.v, pair.inside
    depth = tw.depth
    if len(seeds) == 0:
        return {}
    # the seeds and the boundary cells around them (other conditions undecided there too)
    around = _neighbourhood(tw, tw.index[seeds], GROW.get(tw.dim, 1), with_self=True)[:, 1]
    cells = np.unique(around[(tw.label[around] == BOUNDARY) & (tw.level[around] == depth)])
    near = {}
    for t, side in ((tw, w), (tv, v)):
        rp = _neighbourhood(t, tw.index[cells], 1, with_self=True)
        near[side] = rp[t.label[rp[:, 1]] == inside]
    local = np.full(len(tw.label), -1, dtype=np.int64)
    local[cells] = np.arange(len(cells))
    pairs = local[tw.touching(cells, diagonal=True)]
    cluster = connected_components(len(cells), pairs[(pairs >= 0).all(axis=1)])
    is_seed = np.isin(cells, seeds)
    out = {}
    for c in np.unique(cluster):
        members = np.flatnonzero(cluster == c)
        if len(members) > MAX_CLUSTER or not is_seed[members].any():
            continue
        mset = set(members.tolist())
        asp_w = {int(aspect_of[w][lf]) for r, lf in near[w] if r in mset}
        asp_v = {int(aspect_of[v][lf]) for r, lf in near[v] if r in mset}
        if all(joined[a] == joined[b] for a in asp_w for b in asp_v):
            continue
        out.update(_refine_cluster(pair, cells[members]))
    return out


def _refine_cluster(pair: _Pair, cells: np.ndarray) -> dict[tuple[int, int], Transition]:
    """Joins through the cluster's cells split level by level (only where still open), stopping
    at the first level whose joins leave everything that touches the cluster joined."""
    mech, tw, modes, w, v, leg, sign = pair.mech, pair.tw, pair.modes, pair.w, pair.v, pair.leg, pair.sign
    wrap = tuple(bool(p) for p in tw.periodic)
    joins: dict[tuple[int, int], list[int]] = {}
    for kids in refinements(tw, cells, EXTRA, _judge_pair(pair)):
        joins, seen = _cluster_joins(pair, kids, wrap)
        if joins and _all_joined(pair.joined, seen, joins):
            break  # deeper levels could join nothing more of what touches the cluster
    out = {}
    for key, ks in joins.items():
        klo, khi = kids.bounds(np.asarray(ks[:16]))
        points, joints, score = transition_configurations(mech, klo, khi, modes[w], modes[v], leg, sign)
        if (score > 0).any():
            i = int(np.argmax(score))
            out[key] = Transition(key[0], key[1], leg, tuple(points[i].tolist()), tuple(joints[i].tolist()))
    return out


def _cluster_joins(
    pair: _Pair, kids: Subdivision, wrap: tuple[bool, ...]
) -> tuple[dict[tuple[int, int], list[int]], set[int]]:
    """(aspect pair -> transition kids joining them, every aspect whose leaves touch the kids'
    layers): inside(w) kids -> transition kid -> inside(v) kids, as closed boxes that touch."""
    w, v, inside, aspect_of = pair.w, pair.v, pair.inside, pair.aspect_of
    in_w, in_v, tr = (kids.flags & IN_W) > 0, (kids.flags & IN_V) > 0, (kids.flags & TRANSITION) > 0
    if not tr.any():
        return {}, set()
    pairs = touching(kids, wrap)
    bare = tr & ~in_w & ~in_v
    pairs = pairs[~(bare[pairs[:, 0]] & bare[pairs[:, 1]])]  # two bare transition cells: no proven link
    row, pix = outer_pixels(kids, wrap)
    n_k = len(kids.lo)
    comp = {}
    seen: set[int] = set()
    for t, side, member in ((pair.tw, w, in_w), (pair.tv, v, in_v)):
        layer = member | tr
        # the sheet's inside leaves around the kids, as nodes after the kids
        lf = t.containing(t.depth, pix >> (kids.level - t.depth))
        good = layer[row] & (lf >= 0) & (t.label[np.maximum(lf, 0)] == inside)
        leaves, inv = np.unique(lf[good], return_inverse=True)
        inner = pairs[layer[pairs[:, 0]] & layer[pairs[:, 1]]]
        edges = np.concatenate([inner, np.stack([row[good], n_k + inv], axis=1)])
        root = connected_components(n_k + len(leaves), edges)
        aspects: dict[int, set[int]] = {}
        for e, leaf in enumerate(leaves):
            aspects.setdefault(int(root[n_k + e]), set()).add(int(aspect_of[side][leaf]))
            seen.add(int(aspect_of[side][leaf]))
        comp[side] = (root, aspects)
    joins: dict[tuple[int, int], list[int]] = {}
    for k in np.flatnonzero(tr):
        for a in comp[w][1].get(int(comp[w][0][k]), set()):
            for b in comp[v][1].get(int(comp[v][0][k]), set()):
                joins.setdefault((min(a, b), max(a, b)), []).append(int(k))
    return joins, seen


def _all_joined(joined: np.ndarray, seen: set[int], joins: dict[tuple[int, int], list[int]]) -> bool:
    """The aspects `seen` are one component of `joined` with the new joins added."""
    ids, inv = np.unique([joined[a] for a in (*seen, *(x for pair in joins for x in pair))], return_inverse=True)
    edges = inv[len(seen) :].reshape(-1, 2)
    root = connected_components(len(ids), edges)
    return len(np.unique(root[inv[: len(seen)]])) == 1


IN_W, IN_V, TRANSITION = 1, 2, 4  # a child's flags


def _judge_pair(pair: _Pair) -> Judge:
    """A child's flags: inside of the pair's sign in w, in v, a transition cell of that sign. It
    splits further unless decided in both sheets (inside, or proven to hold no such configuration)
    and no transition cell (a transition child may hold inside children)."""
    mech, modes, leg, sign, inside = pair.mech, pair.modes, pair.leg, pair.sign, pair.inside

    def judge(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        enc_w, enc_v = mech.enclose(lo, hi, modes[pair.w]), mech.enclose(lo, hi, modes[pair.v])
        lab_w, lab_v = label_cells(enc_w), label_cells(enc_v)
        in_w, in_v = lab_w == inside, lab_v == inside
        tr = transition_sign(enc_w, enc_v, leg) == sign
        done_w = in_w | (lab_w == OUTSIDE) | (enc_w.det_sign == -sign)
        done_v = in_v | (lab_v == OUTSIDE) | (enc_v.det_sign == -sign)
        decided = done_w & done_v & ~tr
        return (in_w * IN_W + in_v * IN_V + tr * TRANSITION).astype(np.int8), ~decided

    return judge
