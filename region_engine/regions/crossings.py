"""Transitions thinner than a cell in 3-D: corridors across two sheets refined below the deepest level.

Two aspects of one sign in sheets w and v (w with one leg's branch flipped) may meet across that
leg's serial singularity only where no finest cell is a transition cell: the part of a sheet that
carries the transition is thinner than a cell (near a joint limit, say), or det A is undecided at
the cell size next to the singularity, where the leg's direction varies fast. The corridor is FOUND
by sampling, as for necks (corridors.py): hot cells of each sheet (centre valid with the sign), and
crossing cells, finest boundary cells of both sheets where the leg's reach is undecided, holding a
verified transition configuration (valid in both sheets, every other constraint beyond the IK's
tolerances) and touching hot cells or nodes of both sheets. The shortest path from an aspect of w
through a crossing to an unjoined aspect of v is refined in each sheet (the crossing cells in both);
the join is PROVEN by the refined pieces (corridors.prove): inside children of each sheet and
transition children of both. Budgets bound the children labelled; a join beyond them is missed.
"""

from __future__ import annotations

import numpy as np

from ..mechanisms.mechanism import PARTIAL, Mechanism, WorkingMode
from ..paving.labels import BOUNDARY, INSIDE_NEG, INSIDE_POS, connected_signs, is_connected
from ..paving.tree import CellTree, connected_components
from .corridors import Proofs, Side, adjacency, distances
from .part_transitions import margins_hold
from .transitions import Transition, transition_configurations

BUDGET = 200_000  # children labelled per corridor at most ...
TOTAL_BUDGET = 1_500_000  # ... and per build
MAX_CORRIDOR = 256  # corridor cells at most (a longer one is left alone: conservative)
MAX_PAIRS = 16  # aspect pairs tried per pair of sheets and sign


def _nodes(tree: CellTree, sign: int, aspect_of: np.ndarray, part_of: np.ndarray) -> np.ndarray:
    """Aspect of each leaf's node of the sign (inside leaf or connected part), else -1."""
    out = np.where(tree.label == (INSIDE_POS if sign > 0 else INSIDE_NEG), aspect_of, -1)
    conn = np.flatnonzero(is_connected(tree.label))
    col = 0 if sign > 0 else 1
    if len(conn) and len(part_of):
        has = connected_signs(tree.label[conn])[:, col]
        out[conn[has]] = part_of[conn[has], col]
    return out


class _Sheet:
    """One sheet's finest boundary leaves, their reach enclosure and, per sign, what every leg pair the
    sheet takes part in (up to one per leg) reads the same: hot cells, nodes, which finest cells
    touch hot cells or nodes, the components of hot cells and aspects (both signs from one touching()
    of the finest boundary cells, when a pair first asks)."""

    def __init__(
        self, mech: Mechanism, mode: WorkingMode, tree: CellTree, proofs: Proofs, aspect_of: np.ndarray,
        part_of: np.ndarray, kept: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:  # fmt: skip
        self.mech, self.mode, self.tree, self.proofs = mech, mode, tree, proofs
        self.aspect_of, self.part_of = aspect_of, part_of
        self.bd = np.flatnonzero((tree.label == BOUNDARY) & (tree.level == tree.depth))
        self._hot: dict[int, np.ndarray] = {}
        self._nodes: dict[int, np.ndarray] = {}
        self._is_hot: dict[int, np.ndarray] = {}
        self._near: dict[int, np.ndarray] = {}
        self._groups: dict[int, tuple[np.ndarray, int]] = {}
        self._reach = kept[1] if kept is not None and np.array_equal(kept[0], self.bd) else None

    def hot(self, sign: int) -> np.ndarray:
        if sign not in self._hot:
            self._hot[sign] = self.bd[self.proofs.centre_signs(self.mode, self.tree, self.bd) == sign]
        return self._hot[sign]

    def nodes(self, sign: int) -> np.ndarray:
        if sign not in self._nodes:
            self._nodes[sign] = _nodes(self.tree, sign, self.aspect_of, self.part_of)
        return self._nodes[sign]

    def is_hot(self, sign: int) -> np.ndarray:
        """Per leaf: hot for the sign."""
        if sign not in self._is_hot:
            self._is_hot[sign] = np.zeros(len(self.tree.label), dtype=bool)
            self._is_hot[sign][self.hot(sign)] = True
        return self._is_hot[sign]

    def links(self, sign: int) -> np.ndarray:
        """Touching pairs (hot cell, leaf), diagonals included, whose leaf may be a corridor's node:
        a finest boundary cell (hot or crossing) or a node of the sign; a pair of hot cells once."""
        pairs = self.tree.touching(self.hot(sign), diagonal=True)
        i, j = pairs[:, 0], pairs[:, 1]
        finest = np.zeros(len(self.tree.label), dtype=bool)
        finest[self.bd] = True
        return pairs[(finest[j] | (self.nodes(sign)[j] >= 0)) & ~(self.is_hot(sign)[j] & (j < i))]

    def near(self, sign: int, cells: np.ndarray) -> np.ndarray:
        """Per finest cell: hot, or touching a hot cell or a node of the sign (diagonals included)."""
        self._prepare()
        return self._near[sign][cells]

    def groups(self, sign: int) -> tuple[np.ndarray, int]:
        """Per leaf, its component in the sheet's graph of hot cells and aspect nodes of the sign
        (joined where they touch, diagonals included; an aspect's leaves are one node), else -1; and
        that graph's node count."""
        self._prepare()
        return self._groups[sign]

    def _prepare(self) -> None:
        if self._near:
            return
        pairs = self.tree.touching(self.bd, diagonal=True)  # (finest cells: every leaf touching them)
        i, j = pairs[:, 0], pairs[:, 1]
        for sign in (1, -1):
            hot, nodes = self.is_hot(sign), self.nodes(sign)
            good = hot[j] | (nodes[j] >= 0)
            near = hot.copy()
            near[i[good]] = True
            self._near[sign] = near
            has = nodes >= 0
            aspects, of = np.unique(nodes[has], return_inverse=True)
            vertex = np.full(len(self.tree.label), -1, dtype=np.int64)
            vertex[self.hot(sign)] = np.arange(len(self.hot(sign)))
            vertex[has] = len(self.hot(sign)) + of
            n = len(self.hot(sign)) + len(aspects)
            mine = good & hot[i] & ~(hot[j] & (j < i))  # a pair of hot cells once
            comp = connected_components(n, vertex[pairs[mine]])
            label = np.full(len(vertex), -1, dtype=np.int64)
            label[vertex >= 0] = comp[vertex[vertex >= 0]]
            self._groups[sign] = (label, n)

    @property
    def reach(self) -> np.ndarray:
        """The finest boundary leaves' reach enclosure (as find_transitions kept it, else enclosed)."""
        if self._reach is None:
            self._reach = self.mech.enclose(*self.tree.bounds(self.bd), self.mode).reach
        return self._reach


def crossing_transitions(
    mech: Mechanism,
    trees: list[CellTree],
    modes: tuple[WorkingMode, ...],
    aspect_of: list[np.ndarray],
    part_of: list[np.ndarray],
    aspect_sign: np.ndarray,
    joined: np.ndarray,
    proofs: Proofs | None = None,
    reach: dict[int, tuple[np.ndarray, np.ndarray]] | None = None,
) -> list[Transition]:
    """Transitions proven by refined corridors between aspects whose components (`joined`, a
    component label per aspect) differ; `proofs`: what the build's corridor searches keep; `reach`:
    find_transitions' (finest boundary leaves, their reach enclosure) per sheet."""
    proofs = Proofs(mech) if proofs is None else proofs
    reach = {} if reach is None else reach
    sheets = [
        _Sheet(mech, modes[s], trees[s], proofs, aspect_of[s], part_of[s], reach.get(s)) for s in range(len(trees))
    ]
    first = {}
    joined = np.asarray([first.setdefault(int(c), a) for a, c in enumerate(joined)], dtype=np.int64)  # union-find
    out: list[Transition] = []
    left = TOTAL_BUDGET
    for w, mode in enumerate(modes):
        for leg in range(mech.n_legs):
            flipped = tuple(-s if i == leg else s for i, s in enumerate(mode))
            v = modes.index(flipped)
            if v <= w:
                continue
            for sign in (1, -1):
                if left <= 0:
                    return out
                nodes = [sheets[s].nodes(sign) for s in (w, v)]
                a_set = np.unique(nodes[0][nodes[0] >= 0])
                b_set = np.unique(nodes[1][nodes[1] >= 0])
                if not any(_root(joined, a) != _root(joined, b) for a in a_set for b in b_set):
                    continue
                found, spent = _pair(mech, sheets[w], sheets[v], leg, sign, nodes, joined, min(BUDGET, left))
                left -= spent
                out.extend(found)
    return out


def _root(joined: np.ndarray, a: int) -> int:
    while joined[a] != a:
        a = int(joined[a])
    return a


def _pair(
    mech: Mechanism, sw: _Sheet, sv: _Sheet, leg: int, sign: int, nodes: list[np.ndarray], joined: np.ndarray,
    budget: int,
) -> tuple[list[Transition], int]:  # fmt: skip
    tw, tv = sw.tree, sv.tree
    depth = tw.depth
    if len(sw.bd) == 0 or len(sv.bd) == 0:
        return [], 0
    # crossing cells: finest boundary in both sheets, the leg's reach undecided
    cand = sw.bd[sw.reach[:, leg] == PARTIAL]
    in_v = tv.find(depth, tw.index[cand])
    ok = in_v >= 0
    ok[ok] = tv.label[in_v[ok]] == BOUNDARY
    cand, in_v = cand[ok], in_v[ok]
    hw, hv = sw.hot(sign), sv.hot(sign)
    keep = sw.near(sign, cand) & sv.near(sign, in_v)
    cand, in_v = cand[keep], in_v[keep]
    if len(cand) == 0:
        return [], 0
    lo, hi = tw.bounds(cand)
    points, _, score = transition_configurations(mech, lo, hi, sw.mode, sv.mode, leg, sign)
    good = score > 0
    for m in (sw.mode, sv.mode):
        good[good] = margins_hold(mech, points[good], m, leg, sign)
    cand, in_v = cand[good], in_v[good]
    if len(cand) == 0:
        return [], 0
    n_w, n_v = len(hw), len(hv)
    aspects = np.unique(np.concatenate([nodes[0][nodes[0] >= 0], nodes[1][nodes[1] >= 0]]))
    base = n_w + n_v + len(cand)
    group = _aspect_groups(sw, sv, sign, cand, in_v, nodes, aspects)
    adj = None  # the pair's graph, built for the first pair of aspects that needs hop counts
    out, spent, tried = [], 0, 0
    hops: dict[int, np.ndarray] = {}  # per aspect node of v: hop counts from it
    for a in np.unique(nodes[0][nodes[0] >= 0]):
        na = base + int(np.searchsorted(aspects, a))
        d_a = None
        for b in np.unique(nodes[1][nodes[1] >= 0]):
            if tried >= MAX_PAIRS or spent >= budget:
                return out, spent
            nb = base + int(np.searchsorted(aspects, b))
            if _root(joined, a) == _root(joined, b) or group[na - base] != group[nb - base]:
                continue
            if adj is None:
                adj = adjacency(base + len(aspects), _edges(sw, sv, sign, cand, in_v, nodes, aspects))
            d_a = distances(adj, np.array([na])) if d_a is None else d_a
            if nb not in hops:
                hops[nb] = distances(adj, np.array([nb]))
            d_b = hops[nb]
            both = (d_a[:base] >= 0) & (d_b[:base] >= 0)
            if not both.any():
                continue
            total = d_a[:base] + d_b[:base]
            path = np.flatnonzero(both & (total == total[both].min()))
            if len(path) > MAX_CORRIDOR:
                continue
            tried += 1
            cross = path[path >= n_w + n_v] - n_w - n_v
            w_cells = np.concatenate([hw[path[path < n_w]], cand[cross]])
            v_cells = np.concatenate([hv[path[(path >= n_w) & (path < n_w + n_v)] - n_w], in_v[cross]])
            sides = [_side(sw, w_cells, nodes[0], joined, sign), _side(sv, v_cells, nodes[1], joined, sign)]
            proof = sw.proofs(mech, sides, sign, budget - spent, leg)
            spent += proof.spent
            for (ja, ta, jb, tb), (b_lo, b_hi) in zip(proof.links, proof.witness, strict=True):
                if ja == jb or not np.isfinite(b_lo).all():  # within one sheet: a neck, not a transition
                    continue
                x, y = nodes[0][sides[0].terminals[ta]], nodes[1][sides[1].terminals[tb]]
                pts, jts, sc = transition_configurations(mech, b_lo[None], b_hi[None], sw.mode, sv.mode, leg, sign)
                if sc[0] <= 0:
                    continue
                key = (int(min(x, y)), int(max(x, y)))
                out.append(Transition(key[0], key[1], leg, tuple(pts[0].tolist()), tuple(jts[0].tolist())))
                joined[_root(joined, int(x))] = _root(joined, int(y))
    return out, spent


def _edges(
    sw: _Sheet, sv: _Sheet, sign: int, cand: np.ndarray, in_v: np.ndarray, nodes: list[np.ndarray], aspects: np.ndarray
) -> np.ndarray:
    """The pair's graph: hot cells of w, hot cells of v, crossings (cand in w, in_v in v), then one
    node per aspect, joined where their leaves touch (diagonals included)."""
    n_w, n_v, n_x = len(sw.hot(sign)), len(sv.hot(sign)), len(cand)
    base = n_w + n_v + n_x
    edges = []
    for sh, cross, nd, off in ((sw, cand, nodes[0], 0), (sv, in_v, nodes[1], n_w)):
        t = sh.tree
        local = np.full(len(t.label), -1, dtype=np.int64)
        local[sh.hot(sign)] = off + np.arange(len(sh.hot(sign)))
        local[cross] = n_w + n_v + np.arange(n_x)
        has = nd >= 0
        local[has] = base + np.searchsorted(aspects, nd[has])
        alone = cross[~sh.is_hot(sign)[cross]]  # (a hot crossing's pairs are among the hot cells')
        pairs = local[np.concatenate([sh.links(sign), t.touching(alone, diagonal=True)])]
        edges.append(pairs[(pairs >= 0).all(axis=1)])
    edges = np.concatenate(edges)
    return edges[~((edges >= base).all(axis=1))]  # aspect to aspect: not a corridor


def _aspect_groups(
    sw: _Sheet, sv: _Sheet, sign: int, cand: np.ndarray, in_v: np.ndarray, nodes: list[np.ndarray], aspects: np.ndarray
) -> np.ndarray:
    """A component label per aspect node of the pair's graph (`_edges`), two aspects in one
    component iff they are there: each sheet's kept components (`_Sheet.groups`) joined through
    the crossing cells, a crossing being one node of both sheets."""
    (lab_w, n_w), (lab_v, n_v) = sw.groups(sign), sv.groups(sign)
    x0, n_x = n_w + n_v, len(cand)
    edges = []
    for sh, lab, cross, off in ((sw, lab_w, cand, 0), (sv, lab_v, in_v, n_w)):
        hot = sh.is_hot(sign)[cross]
        edges.append(np.stack([x0 + np.flatnonzero(hot), off + lab[cross[hot]]], axis=1))  # a hot crossing
        xid = np.full(len(sh.tree.label), -1, dtype=np.int64)
        xid[cross] = x0 + np.arange(n_x)
        pairs = sh.tree.touching(cross[~hot], diagonal=True)
        j = lab[pairs[:, 1]]
        to = np.where(j >= 0, off + j, xid[pairs[:, 1]])
        edges.append(np.stack([xid[pairs[:, 0]], to], axis=1)[to >= 0])
    group = connected_components(x0 + n_x, np.concatenate(edges))
    out = np.full(len(aspects), -1, dtype=np.int64)
    for lab, nd, off in ((lab_w, nodes[0], 0), (lab_v, nodes[1], n_w)):
        has = nd >= 0
        out[np.searchsorted(aspects, nd[has])] = group[off + lab[has]]
    return out


def _side(sheet: _Sheet, cells: np.ndarray, nodes: np.ndarray, joined: np.ndarray, sign: int) -> Side:
    """The corridor's side in one sheet: its cells and the aspect nodes touching them, grouped by
    their component in `joined`."""
    tree = sheet.tree
    cells = np.unique(cells)
    near = np.unique(tree.around(tree.depth, tree.index[cells], diagonal=True)[:, 1])
    term = near[nodes[near] >= 0]
    group = np.asarray([_root(joined, int(a)) for a in nodes[term]], dtype=np.int64)
    return Side(sheet.mode, tree, cells, term, group, is_connected(tree.label[term]))
