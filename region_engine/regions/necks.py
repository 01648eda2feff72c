"""Joins through necks thinner than a cell: corridors of boundary cells refined as an octree.

Two components of one sheet and sign may be one aspect joined by a neck thinner than the
deepest cells: every cell along it is boundary. Refining whole clusters below the deepest
level costs 2^(n EXTRA) children per cell (4096 in 3-D at 4 levels), so only a corridor is
refined. The corridor is FOUND by sampling (a heuristic, never a proof): the finest boundary
cells whose centre has a configuration of this sheet with det A of the sign ("hot" cells) link
the components where a neck may be, and the hot cells on the shortest hot paths between two
components are the corridor. A corridor is first sampled below its cells (`_sampled`) and refined
only if the samples chain across; one refined in vain, or not refined, is avoided by the next
route between the same two components (up to ROUTES: the shortest hot route may run beside a wall
while the neck lies a few cells off it). The join is PROVEN by refinement (corridors.prove): the corridor
cells are split level by level, only their boundary children split again (a budget bounds the
count), each child labelled by the sheet's enclosures; inside(sign) children that touch each
other and the two components' inside leaves as closed boxes join them, as certain as any cell
label (a shared point of two certified closed boxes is a valid configuration, and the union is
connected). Adjacency wraps across periodic axes (the tree's own `touching`).
"""

from __future__ import annotations

import numpy as np

from ..mechanisms.mechanism import Mechanism, WorkingMode, exact_sign, link_points
from ..paving.labels import BOUNDARY, INSIDE_NEG, INSIDE_POS
from ..paving.tree import CellTree, connected_components
from .corridors import Proof, Proofs, Side, adjacency, distances

BUDGET = 250_000  # children labelled per corridor at most ...
SHEET_BUDGET = 600_000  # ... and per sheet
MAX_CORRIDOR = 256  # corridor cells at most (a longer one is left alone: conservative)
MAX_PAIRS = 24  # corridors tried per sheet and sign
ROUTES = 3  # routes tried per pair: a route refined in vain is avoided by the next
SAMPLED = 2  # levels below the deepest cells at which a route is sampled before it is refined


def _has_walls(mech: Mechanism) -> bool:
    """Whether the design has link pairs, hence walls of touching links (`_across_walls`)."""
    free = getattr(mech, "free_constraints", None)
    return bool(free is not None and free.pairs)


def _across_walls(
    mech: Mechanism, mode: WorkingMode, tree: CellTree, cells: np.ndarray, pairs: np.ndarray, proofs: Proofs
) -> np.ndarray:
    """(k,) node pairs (indices into `cells` where both are below len(cells)) whose cells' centre
    configurations lie either side of a wall of touching links (constraints.Constraints.crosses_wall):
    left out of the corridor search, which then looks around the wall (a corridor through it is
    refined in vain)."""
    out = np.zeros(len(pairs), dtype=bool)
    rows = np.flatnonzero((pairs < len(cells)).all(axis=1))
    if not _has_walls(mech) or len(rows) == 0:
        return out
    out[rows] = mech.free_constraints.crosses_wall(proofs.walls(mode, tree, cells), pairs[rows])  # type: ignore[attr-defined]
    return out


def _hops(
    hops: dict[int, np.ndarray], adj: tuple[np.ndarray, np.ndarray], touches: list[np.ndarray], c: int
) -> np.ndarray:
    """Hop counts from the hot cells component c touches, found once per component."""
    if c not in hops:
        hops[c] = distances(adj, touches[c])
    return hops[c]


def _thin(adj: tuple[np.ndarray, np.ndarray], d_a: np.ndarray, on: np.ndarray) -> np.ndarray:
    """Of the hot cells `on` shortest paths, one path (walked from the first side by hop count)
    and its neighbours among them: a corridor along a long thin neck, where the shortest paths
    fill a tube too wide to refine (where to look only; the refinement is the proof)."""
    first, dst = adj
    at = int(np.flatnonzero(on & (d_a == 0))[0])
    path = [at]
    for k in range(1, int(d_a[on].max()) + 1):
        nb = dst[first[at] : first[at + 1]]
        nb = nb[on[nb] & (d_a[nb] == k)]
        if len(nb) == 0:
            break
        at = int(nb[0])
        path.append(at)
    path = np.asarray(path)
    near = np.concatenate([path, *(dst[first[i] : first[i + 1]] for i in path)])
    out = np.zeros_like(on)
    out[near[on[near]]] = True
    return out


def _sampled(mech: Mechanism, mode: WorkingMode, sign: int, tree: CellTree, corridor: np.ndarray,
             leaves: np.ndarray, group: np.ndarray) -> bool:
    """Whether the corridor's cells, sampled at the centres of their descendants SAMPLED levels
    down, hold a chain of configurations of the sign (touching as boxes, no wall of touching links
    between neighbours) from terminals of one group to another's. Where to look only, like the hot
    cells: a route that fails it is not refined (a neck thinner than the samples is left unjoined,
    the conservative answer), one that passes is still proven by refinement."""
    n, m = tree.dim, 2**SAMPLED
    level = tree.depth + SAMPLED
    offsets = np.indices((m,) * n).reshape(n, -1).T
    index = (tree.index[corridor].astype(np.int64)[:, None, :] * m + offsets[None]).reshape(-1, n)
    poses = tree.box_lo + (index + 0.5) * ((tree.box_hi - tree.box_lo) / 2**level)
    ok = exact_sign(mech, poses, mode) == sign
    index, poses = index[ok], poses[ok]
    t = len(leaves)
    lv = np.concatenate([tree.level[leaves].astype(np.int64), np.full(len(index), level)])
    ix = np.concatenate([tree.index[leaves].astype(np.int64), index])
    pt = CellTree(tree.box_lo, tree.box_hi, level, lv, ix, np.zeros(len(lv), np.int8), 0, tree.periodic)
    pairs = pt.touching(np.arange(t, len(lv)), diagonal=True, raster=False)
    if _has_walls(mech) and len(pairs):
        free = mech.free_constraints  # type: ignore[attr-defined]
        o, lam = free.wall_features(link_points(mech, poses, mode))
        both = (pairs >= t).all(axis=1)
        cut = np.zeros(len(pairs), dtype=bool)
        cut[both] = free.crosses_wall((o, lam), pairs[both] - t)
        pairs = pairs[~cut]
    root = connected_components(len(lv), pairs)[:t]
    held = np.unique(np.stack([root, np.asarray(group, dtype=np.int64)], axis=1), axis=0)
    return bool((np.unique(held[:, 0], return_counts=True)[1] >= 2).any())


def _root(parent: np.ndarray, c: int) -> int:
    while parent[c] != c:
        c = parent[c]
    return int(c)


def neck_joins(
    mech: Mechanism,
    mode: WorkingMode,
    tree: CellTree,
    inside: np.ndarray,
    comp: np.ndarray,
    children: list[tuple[np.ndarray, np.ndarray]] | None = None,
    proofs: Proofs | None = None,
) -> np.ndarray:
    """Pairs of local indices (into `inside`) whose components a refined corridor joins;
    `children`, if given, gets the (level, index) of each join's inside children (corridors.Proof:
    a plan routes through them); `proofs`: what the build's corridor searches keep (corridors.Proofs;
    a new one if None)."""
    proofs = Proofs(mech) if proofs is None else proofs
    bd = np.flatnonzero((tree.label == BOUNDARY) & (tree.level == tree.depth))
    out = []
    left = SHEET_BUDGET
    for want, sign in ((INSIDE_POS, 1), (INSIDE_NEG, -1)):
        mine = np.flatnonzero(tree.label[inside] == want)
        if len(np.unique(comp[mine])) < 2 or len(bd) == 0:
            continue
        hot_ = bd[proofs.centre_signs(mode, tree, bd) == sign]
        # nodes: hot_ cells, then one node per component of this sign
        roots, comp_node = np.unique(comp[mine], return_inverse=True)
        node = np.full(len(tree.label), -1, dtype=np.int64)
        node[hot_] = np.arange(len(hot_))
        node[inside[mine]] = len(hot_) + comp_node
        pairs = node[tree.touching(hot_, diagonal=True)]
        pairs = pairs[(pairs >= 0).all(axis=1)]
        n_nodes = len(hot_) + len(roots)
        if _has_walls(mech):  # the wall test only where hot cells link two components
            if len(np.unique(connected_components(n_nodes, pairs)[len(hot_) :])) == len(roots):
                continue
            pairs = pairs[~_across_walls(mech, mode, tree, hot_, pairs, proofs)]
        group = connected_components(n_nodes, pairs)[len(hot_) :]
        adj = adjacency(len(hot_), pairs[(pairs < len(hot_)).all(axis=1)])
        to_comp = pairs[pairs[:, 1] >= len(hot_)]
        to_comp = to_comp[np.argsort(to_comp[:, 1], kind="stable")]
        cut = np.searchsorted(to_comp[:, 1], len(hot_) + np.arange(len(roots) + 1))
        touches = [to_comp[cut[c] : cut[c + 1], 0] for c in range(len(roots))]
        joined = np.arange(len(roots))  # union-find over this sign's components
        tried = 0

        sizes = np.bincount(comp_node)
        hops: dict[int, np.ndarray] = {}  # per component: hop counts from the hot cells it touches
        for a in np.argsort(-sizes, kind="stable"):
            if tried >= MAX_PAIRS or len(touches[a]) == 0:
                continue
            for b in np.flatnonzero(group == group[a]):
                if b == a or _root(joined, a) == _root(joined, b) or len(touches[b]) == 0 or tried >= MAX_PAIRS:
                    continue
                d_a, d_b = _hops(hops, adj, touches, int(a)), _hops(hops, adj, touches, int(b))
                avoid = np.zeros(len(hot_), dtype=bool)
                for _ in range(ROUTES):
                    both = (d_a >= 0) & (d_b >= 0)
                    if not both.any() or tried >= MAX_PAIRS:
                        break
                    total = d_a + d_b
                    on = both & (total == total[both].min())
                    if on.sum() > MAX_CORRIDOR:  # a wide tube of shortest paths: one of them and its neighbours
                        on = _thin(adj, d_a, on)
                    corridor = hot_[on]
                    if len(corridor) > MAX_CORRIDOR:
                        break
                    tried += 1
                    near = tree.around(tree.depth, tree.index[corridor], diagonal=True)[:, 1]
                    leaves = np.unique(near[tree.label[near] == want])
                    leaves = leaves[node[leaves] >= len(hot_)]  # of the components asked about only
                    side = Side(mode, tree, corridor, leaves, node[leaves] - len(hot_))
                    if _sampled(mech, mode, sign, tree, corridor, leaves, side.group):
                        proof = proofs(mech, [side], sign, min(BUDGET, left))
                    else:
                        proof = Proof([], [], 0)
                    left -= proof.spent
                    if proof.links and children is not None:
                        children.append(proof.inside[0])
                    for _, ta, _, tb in proof.links:
                        u, v = leaves[ta], leaves[tb]
                        joined[_root(joined, node[u] - len(hot_))] = _root(joined, node[v] - len(hot_))
                        out.append((u, v))
                    if proof.links:
                        break
                    # refined in vain: the next route avoids this one's inner cells
                    inner = on & (d_a > 0) & (d_b > 0)
                    if not inner.any():
                        break
                    avoid |= inner
                    d_a, d_b = distances(adj, touches[a], ~avoid), distances(adj, touches[b], ~avoid)
    if not out:
        return np.zeros((0, 2), dtype=np.int64)
    local = np.full(len(tree.label), -1, dtype=np.int64)
    local[inside] = np.arange(len(inside))
    return local[np.asarray(out, dtype=np.int64)]
