"""Joins through necks thinner than a cell: corridors of boundary cells refined as an octree.

Two components of one sheet and sign may be one aspect joined by a neck thinner than the
deepest cells: every cell along it is boundary. Refining whole clusters below the deepest
level costs 2^(n EXTRA) children per cell (4096 in 3-D at 4 levels), so only a corridor is
refined. The corridor is FOUND by sampling (a heuristic, never a proof): the finest boundary
cells whose centre has a configuration of this sheet with det A of the sign ("hot" cells) link
the components where a neck may be, and the hot cells on the shortest hot paths between two
components are the corridor. The join is PROVEN by refinement: the corridor cells are split
level by level, only their boundary children split again (a budget bounds the count), each child
labelled by the sheet's enclosures; inside(sign) children that touch each other and the two
components' inside leaves as closed boxes join them, as certain as any cell label (a shared
point of two certified closed boxes is a valid configuration, and the union is connected).
Adjacency wraps across periodic axes (the tree's own `touching`).
"""

from __future__ import annotations

import numpy as np

from ..mechanisms.mechanism import Mechanism, WorkingMode
from ..paving.labels import BOUNDARY, INSIDE_NEG, INSIDE_POS, label_cells
from ..paving.tree import CellTree, connected_components

LEVELS = 6  # levels below the deepest cells a corridor is refined at most
BUDGET = 250_000  # children labelled per corridor at most ...
SHEET_BUDGET = 600_000  # ... and per sheet
MAX_CORRIDOR = 256  # corridor cells at most (a longer one is left alone: conservative)
MAX_PAIRS = 24  # component pairs tried per sheet and sign


def _hot(mech: Mechanism, mode: WorkingMode, tree: CellTree, cells: np.ndarray, sign: int) -> np.ndarray:
    """Cells whose centre has a configuration of sheet `mode` with det A strictly of `sign`."""
    lo, hi = tree.bounds(cells)
    c = 0.5 * (lo + hi)
    ik = mech.inverse_kinematics(c, mode)
    det = mech.det_a(c, np.nan_to_num(ik.joints))
    return ik.valid & (np.sign(det) == sign) & (np.abs(det) > mech.det_tolerance)


def _adjacency(n: int, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, dst): the neighbours of node i are dst[first[i]:first[i + 1]] (edges both ways)."""
    both = np.concatenate([edges, edges[:, ::-1]])
    order = np.argsort(both[:, 0], kind="stable")
    return np.searchsorted(both[order, 0], np.arange(n + 1)), both[order, 1]


def _distances(adjacency: tuple[np.ndarray, np.ndarray], start: np.ndarray) -> np.ndarray:
    """Breadth-first hop counts from the `start` nodes (-1: unreached)."""
    first, dst = adjacency
    dist = np.full(len(first) - 1, -1, dtype=np.int64)
    dist[start] = 0
    front = np.unique(start)
    step = 0
    while len(front):
        step += 1
        counts = first[front + 1] - first[front]
        at = np.repeat(first[front], counts) + np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        nxt = np.unique(dst[at])
        nxt = nxt[dist[nxt] < 0]
        dist[nxt] = step
        front = nxt
    return dist


def _prove(
    mech: Mechanism,
    mode: WorkingMode,
    tree: CellTree,
    corridor: np.ndarray,
    want: int,
    leaves: np.ndarray,
    leaf_comp: np.ndarray,
    budget: int,
    children: list[tuple[np.ndarray, np.ndarray]] | None = None,
) -> tuple[np.ndarray, int]:
    """Pairs of `leaves` (inside(want) leaves touching the corridor, of components `leaf_comp`)
    of different components linked through inside(want) children of the corridor cells, refined
    level by level (boundary children only); empty if none within LEVELS and `budget` children.
    Also returns the children labelled; `children`, if given, gets (level, index) of the inside
    children when they link (a plan routes through them)."""
    depth, n = tree.depth, tree.dim
    kids_of = np.asarray(np.meshgrid(*[[0, 1]] * n, indexing="ij")).reshape(n, -1).T
    lev_idx = [tree.index[leaves].astype(np.int64)]
    lev_lev = [tree.level[leaves].astype(np.int64)]
    edges = [np.zeros((0, 2), dtype=np.int64)]
    cur = tree.index[corridor].astype(np.int64)
    spent = 0
    for k in range(1, LEVELS + 1):
        cur = (2 * cur[:, None, :] + kids_of[None]).reshape(-1, n)
        if len(cur) == 0 or spent + len(cur) > budget:
            break
        spent += len(cur)
        size = (tree.box_hi - tree.box_lo) / 2 ** (depth + k)
        lo = tree.box_lo + cur * size
        lab = label_cells(mech.enclose(lo, lo + size, mode))
        new = cur[lab == want]
        cur = cur[lab == BOUNDARY]
        if len(new) == 0:
            continue
        # every piece so far (leaves, inside children) as leaves of one sparse tree: its
        # `touching` finds closed-box contacts across levels and periodic seams, each pair from its
        # finer side, so the new (finest) pieces' contacts are all the new edges
        start = sum(map(len, lev_idx))
        lev_idx.append(new)
        lev_lev.append(np.full(len(new), depth + k))
        level = np.concatenate(lev_lev)
        label = np.zeros(len(level), dtype=np.int8)
        pieces = CellTree(tree.box_lo, tree.box_hi, depth + k, level, np.concatenate(lev_idx), label, 0, tree.periodic)
        edges.append(pieces.touching(np.arange(start, len(level)), diagonal=True))
        root = connected_components(len(level), np.concatenate(edges))[: len(leaves)]
        _, first, inv = np.unique(root, return_index=True, return_inverse=True)
        linked = np.flatnonzero(leaf_comp[first[inv]] != leaf_comp)
        if len(linked):
            if children is not None:
                children.append((np.concatenate(lev_lev)[len(leaves) :], np.concatenate(lev_idx)[len(leaves) :]))
            return np.stack([leaves[first[inv[linked]]], leaves[linked]], axis=1), spent
    return np.zeros((0, 2), dtype=np.int64), spent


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
) -> np.ndarray:
    """Pairs of local indices (into `inside`) whose components a refined corridor joins;
    `children`, if given, gets the (level, index) of each join's inside children (see _prove)."""
    bd = np.flatnonzero((tree.label == BOUNDARY) & (tree.level == tree.depth))
    out = []
    left = SHEET_BUDGET
    for want, sign in ((INSIDE_POS, 1), (INSIDE_NEG, -1)):
        mine = np.flatnonzero(tree.label[inside] == want)
        if len(np.unique(comp[mine])) < 2 or len(bd) == 0:
            continue
        hot = bd[_hot(mech, mode, tree, bd, sign)]
        # nodes: hot cells, then one node per component of this sign
        roots, comp_node = np.unique(comp[mine], return_inverse=True)
        node = np.full(len(tree.label), -1, dtype=np.int64)
        node[hot] = np.arange(len(hot))
        node[inside[mine]] = len(hot) + comp_node
        pairs = node[tree.touching(hot, diagonal=True)]
        pairs = pairs[(pairs >= 0).all(axis=1)]
        n_nodes = len(hot) + len(roots)
        group = connected_components(n_nodes, pairs)[len(hot) :]
        adjacency = _adjacency(len(hot), pairs[(pairs < len(hot)).all(axis=1)])
        to_comp = pairs[pairs[:, 1] >= len(hot)]
        to_comp = to_comp[np.argsort(to_comp[:, 1], kind="stable")]
        cut = np.searchsorted(to_comp[:, 1], len(hot) + np.arange(len(roots) + 1))
        touches = [to_comp[cut[c] : cut[c + 1], 0] for c in range(len(roots))]
        joined = np.arange(len(roots))  # union-find over this sign's components
        tried = 0

        sizes = np.bincount(comp_node)
        for a in np.argsort(-sizes, kind="stable"):
            if tried >= MAX_PAIRS or len(touches[a]) == 0:
                continue
            d_a = _distances(adjacency, touches[a])
            for b in np.flatnonzero(group == group[a]):
                if b == a or _root(joined, a) == _root(joined, b) or len(touches[b]) == 0 or tried >= MAX_PAIRS:
                    continue
                d_b = _distances(adjacency, touches[b])
                both = (d_a >= 0) & (d_b >= 0)
                if not both.any():
                    continue
                total = d_a + d_b
                corridor = hot[both & (total == total[both].min())]
                if len(corridor) > MAX_CORRIDOR:
                    continue
                tried += 1
                near = tree.around(tree.depth, tree.index[corridor], diagonal=True)[:, 1]
                leaves = np.unique(near[tree.label[near] == want])
                links, spent = _prove(
                    mech, mode, tree, corridor, want, leaves, node[leaves] - len(hot), min(BUDGET, left), children
                )
                left -= spent
                for u, v in links:
                    joined[_root(joined, node[u] - len(hot))] = _root(joined, node[v] - len(hot))
                    out.append((u, v))
    if not out:
        return np.zeros((0, 2), dtype=np.int64)
    local = np.full(len(tree.label), -1, dtype=np.int64)
    local[inside] = np.arange(len(inside))
    return local[np.asarray(out, dtype=np.int64)]
