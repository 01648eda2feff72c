"""Joins a cell too coarse to see: local refinement around aspects not yet joined.

A join needs a transition cell. Where two aspects of one sign meet only across a serial
singularity a few cells small (a leg folded with the platform near its base, say), no
finest cell qualifies. Around such places (clusters of finest boundary cells touching
both aspects), the cells are split EXTRA more levels and classified in both sheets; a
path inside(w) children -> transition child -> inside(v) children between the two
aspects' inside cells is a join, as certain as any other (children touch as closed boxes).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..mechanisms.mechanism import NONE, PARTIAL, Mechanism, WorkingMode
from ..paving.labels import BOUNDARY, INSIDE_NEG, INSIDE_POS, label_cells, transition_sign
from ..paving.tree import CellTree, connected_components
from .transitions import Transition, transition_configurations

EXTRA = 5  # levels below the deepest cells
MAX_CLUSTER = 400  # finest cells refined together at most
GROW = {2: 3, 3: 1}  # by dimension: boundary cells this many cells around a seed join its cluster


def _touch(lo_a: np.ndarray, hi_a: np.ndarray, lo_b: np.ndarray, hi_b: np.ndarray) -> np.ndarray:
    """Closed integer boxes a[i] and b[i] share at least a point."""
    return np.all((np.maximum(lo_a, lo_b) <= np.minimum(hi_a, hi_b)), axis=-1)


def _children(tree: CellTree, cells: np.ndarray) -> np.ndarray:
    """Integer index at depth + EXTRA of every child of the given deepest cells."""
    n = tree.dim
    off = np.asarray(list(itertools.product(range(2**EXTRA), repeat=n)))
    base = tree.index[cells] * 2**EXTRA
    return (base[:, None, :] + off[None]).reshape(-1, n)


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
    for w, mode in enumerate(modes):
        for leg in range(mech.n_legs):
            flipped = tuple(-s if i == leg else s for i, s in enumerate(mode))
            v = modes.index(flipped)
            if v <= w:  # v == w: a leg with one branch only (no serial singularity to cross)
                continue
            for sign in (1, -1):
                a_set = np.flatnonzero((aspect_sign > 0) == (sign > 0))
                a_w = [a for a in a_set if np.any(aspect_of[w] == a)]
                a_v = [a for a in a_set if np.any(aspect_of[v] == a)]
                if not any(joined[a] != joined[b] for a in a_w for b in a_v):
                    continue
                pair = _Pair(mech, trees[w], trees[v], modes, aspect_of, joined, w, v, leg, sign)
                found.update(_refine_pair(pair))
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


def _refine_pair(pair: _Pair) -> dict[tuple[int, int], Transition]:
    mech, tw, tv, modes, aspect_of, joined = pair.mech, pair.tw, pair.tv, pair.modes, pair.aspect_of, pair.joined
    w, v, leg, inside = pair.w, pair.v, pair.leg, pair.inside
    depth = tw.depth
    finest = np.flatnonzero((tw.label == BOUNDARY) & (tw.level == depth))
    if len(finest) == 0:
        return {}
    lo, hi = tw.bounds(finest)
    enc_w, enc_v = mech.enclose(lo, hi, modes[w]), mech.enclose(lo, hi, modes[v])
    seeds = finest[(enc_w.reach[:, leg] == PARTIAL) & (transition_sign(enc_w, enc_v, leg) == 0)]
    if enc_w.free is not None:  # no child of a cell with no free configuration in a sheet is a transition
        seeds = np.setdiff1d(seeds, finest[(enc_w.free == NONE) | (enc_v.free == NONE)])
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
        out.update(_refine_cluster(pair, cells[members], near, members))
    return out


def _refine_cluster(
    pair: _Pair, cells: np.ndarray, near: dict[int, np.ndarray], members: np.ndarray
) -> dict[tuple[int, int], Transition]:
    mech, tw, tv, modes, aspect_of = pair.mech, pair.tw, pair.tv, pair.modes, pair.aspect_of
    w, v, leg, sign, inside = pair.w, pair.v, pair.leg, pair.sign, pair.inside
    depth = tw.depth
    kids = _children(tw, cells)
    size = (tw.box_hi - tw.box_lo) / 2 ** (depth + EXTRA)
    klo = tw.box_lo + kids * size
    khi = klo + size
    enc_w, enc_v = mech.enclose(klo, khi, modes[w]), mech.enclose(klo, khi, modes[v])
    in_w = label_cells(enc_w) == inside
    in_v = label_cells(enc_v) == inside
    tr = transition_sign(enc_w, enc_v, leg) == sign
    k_lo, k_hi = kids, kids + 1
    # external inside leaves of each sheet touching the cluster, as integer boxes at depth + EXTRA
    member_set = set(members.tolist())
    ext = {}
    for t, side in ((tw, w), (tv, v)):
        leaves = np.unique([lf for r, lf in near[side] if r in member_set])
        span = 2 ** (depth + EXTRA - t.level[leaves].astype(np.int64))
        ext[side] = (leaves, t.index[leaves] * span[:, None], (t.index[leaves] + 1) * span[:, None])
    n_k = len(kids)
    joins = {}
    comp = {}
    for side, member in ((w, in_w), (v, in_v)):
        layer = member | tr
        idx = np.flatnonzero(layer)
        leaves, e_lo, e_hi = ext[side]
        # nodes: layer children, then external leaves
        node_of = np.full(n_k, -1, dtype=np.int64)
        node_of[idx] = np.arange(len(idx))
        edges = []
        # child-child: integer neighbours, found by sorted keys (children touch as closed boxes)
        bits = depth + EXTRA + 1
        keys = np.zeros(len(idx), dtype=np.int64)
        for d in range(kids.shape[1]):
            keys |= kids[idx, d].astype(np.int64) << (bits * d)
        order = np.argsort(keys)
        sorted_keys = keys[order]
        edges = []
        only_tr = tr[idx] & ~member[idx]
        for off in itertools.product((-1, 0, 1), repeat=kids.shape[1]):
            if not any(off):
                continue
            nb = kids[idx] + np.asarray(off)
            ok = np.all(nb >= 0, axis=1)
            nkey = np.zeros(len(idx), dtype=np.int64)
            for d in range(kids.shape[1]):
                nkey |= np.where(ok, nb[:, d], 0).astype(np.int64) << (bits * d)
            pos = np.minimum(np.searchsorted(sorted_keys, nkey), len(idx) - 1)
            hit = ok & (sorted_keys[pos] == nkey)
            i, j = np.flatnonzero(hit), order[pos[hit]]
            keep = ~(only_tr[i] & only_tr[j])  # two bare transition cells: no proven link
            edges.append(np.stack([i[keep], j[keep]], axis=1))
        for e, (elo, ehi) in enumerate(zip(e_lo, e_hi, strict=True)):
            hit = np.flatnonzero(_touch(k_lo[idx], k_hi[idx], elo[None], ehi[None]))
            edges.append(np.stack([hit, np.full(len(hit), len(idx) + e)], axis=1))
        pairs = np.concatenate(edges).astype(np.int64) if edges else np.zeros((0, 2), dtype=np.int64)
        root = connected_components(len(idx) + len(leaves), pairs)
        comp[side] = (root, node_of, {int(root[len(idx) + e]): set() for e in range(len(leaves))})
        for e, lf in enumerate(leaves):
            comp[side][2][int(root[len(idx) + e])].add(int(aspect_of[side][lf]))
    trs = np.flatnonzero(tr)
    if len(trs) == 0:
        return {}
    for t in trs:
        aw = comp[w][2].get(int(comp[w][0][comp[w][1][t]]), set())
        av = comp[v][2].get(int(comp[v][0][comp[v][1][t]]), set())
        for a in aw:
            for b in av:
                joins.setdefault((min(a, b), max(a, b)), []).append(t)
    out = {}
    for key, ts in joins.items():
        ts = np.asarray(ts[:16])
        points, joints, score = transition_configurations(mech, klo[ts], khi[ts], modes[w], modes[v], leg, sign)
        if (score > 0).any():
            i = int(np.argmax(score))
            out[key] = Transition(key[0], key[1], leg, tuple(points[i].tolist()), tuple(joints[i].tolist()))
    return out
