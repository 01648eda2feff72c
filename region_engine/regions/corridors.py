"""Corridors of finest boundary cells refined below the deepest level: joins a cell is too coarse
to see, within one sheet (a neck, necks.py) or across two sheets that differ in one leg's branch
(a transition thinner than a cell, crossings.py).

The corridor is FOUND by sampling (never a proof): "hot" cells, finest boundary cells whose centre
has a configuration of the sheet with det A of the sign, link the nodes where a join may be. The
join is PROVEN by refinement (`prove`): the corridor cells are split level by level in their sheet,
only boundary children split again, within a budget of children. Inside(sign) children are pieces
of their sheet; across two sheets, children that are transition cells of both (labels.transition_sign:
only the leg's reach undecided, everything else proven in both sheets) are pieces of both, where the
configurations of the two sheets meet on the leg's serial singularity. Pieces that touch as closed
boxes, and the terminals (the nodes of aspects around the corridor: inside leaves, connected leaves'
parts of the sign), are linked, as certain as any cell label (a shared point of two certified closed
boxes is a valid configuration), except two transition pieces, or a transition piece and a part,
whose shared face may lie wholly beyond the singularity. Adjacency wraps across periodic axes (the
tree's own `touching`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..mechanisms.mechanism import Mechanism, WorkingMode, link_points
from ..paving.labels import BOUNDARY, INSIDE_NEG, INSIDE_POS, label_cells, transition_sign
from ..paving.tree import CellTree, connected_components
from .parts import exact_sign

LEVELS = 6  # levels below the deepest cells a corridor is refined at most


def adjacency(n: int, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, dst): the neighbours of node i are dst[first[i]:first[i + 1]] (edges both ways)."""
    both = np.concatenate([edges, edges[:, ::-1]]).astype(np.int64)
    m = len(both)
    if n * m < 2**62:  # the stable order by source, as one sort of distinct keys (numpy's is vectorised)
        order = np.sort(both[:, 0] * m + np.arange(m)) % m
    else:
        order = np.argsort(both[:, 0], kind="stable")
    return np.searchsorted(both[order, 0], np.arange(n + 1)), both[order, 1]


def distances(adj: tuple[np.ndarray, np.ndarray], start: np.ndarray, allowed: np.ndarray | None = None) -> np.ndarray:
    """Breadth-first hop counts from the `start` nodes (-1: unreached), through `allowed` nodes only
    (default: all)."""
    first, dst = adj
    dist = np.full(len(first) - 1, -1, dtype=np.int64)
    if allowed is not None:
        dist[~allowed] = -2  # never entered
    dist[start] = 0
    front = np.unique(start)
    step = 0
    while len(front):
        step += 1
        counts = first[front + 1] - first[front]
        at = np.repeat(first[front], counts) + np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        nxt = dst[at]
        nxt = np.unique(nxt[dist[nxt] == -1])
        dist[nxt] = step
        front = nxt
    dist[dist < 0] = -1
    return dist


@dataclass
class Side:
    """One sheet of a corridor: its finest boundary leaves to refine (`cells`), and the terminals
    around them (`terminals`: leaf ids; `group` per terminal, what it belongs to; `part`: the
    terminal is a connected leaf's part, not an inside leaf)."""

    mode: WorkingMode
    tree: CellTree
    cells: np.ndarray
    terminals: np.ndarray
    group: np.ndarray
    part: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    def __post_init__(self) -> None:
        if len(self.part) != len(self.terminals):
            self.part = np.zeros(len(self.terminals), dtype=bool)


@dataclass(frozen=True)
class Proof:
    """What a corridor proof linked: pairs (side, terminal) x 2 of different groups now in one
    component, a transition piece on the way for each cross-sheet pair (its box; NaN when none),
    the children labelled, and per side the (level, index) of its inside children (the pieces
    a plan may route through)."""

    links: list[tuple[int, int, int, int]]
    witness: list[tuple[np.ndarray, np.ndarray]]
    spent: int
    inside: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    # how the refinement went, for a replay (Proofs): children labelled per level, and why it
    # stopped without links: "dead" (LEVELS reached, or nothing left to refine: no budget would
    # link more), else the children of the level the budget refused (`cut`)
    totals: tuple[int, ...] = ()
    dead: bool = True
    cut: int = 0


def prove(mech: Mechanism, sides: list[Side], sign: int, budget: int, leg: int | None = None) -> Proof:
    """Refine the sides' corridor cells (module docstring) until some terminals of different
    groups are linked, within LEVELS levels and `budget` children. With two sides, `leg` is the
    leg their modes differ in: children of cells both sides refine are also tried as transition
    pieces."""
    tree0 = sides[0].tree
    depth, n = tree0.depth, tree0.dim
    want = INSIDE_POS if sign > 0 else INSIDE_NEG
    kids_of = np.asarray(np.meshgrid(*[[0, 1]] * n, indexing="ij")).reshape(n, -1).T
    # pieces per side: terminals first; a global node per piece (transition pieces: one node, both sides)
    idx = [[s.tree.index[s.terminals].astype(np.int64)] for s in sides]
    lev = [[s.tree.level[s.terminals].astype(np.int64)] for s in sides]
    node = []
    kind = []  # per global node: 0 inside / terminal leaf, 1 part terminal, 2 transition piece
    group = []
    for s in sides:
        node.append([np.arange(len(kind), len(kind) + len(s.terminals))])
        kind.extend(np.where(s.part, 1, 0).tolist())
        group.extend(s.group.tolist())
    edges = [np.zeros((0, 2), dtype=np.int64)]
    cur = [s.tree.index[s.cells].astype(np.int64) for s in sides]
    spent = 0
    totals: list[int] = []
    for k in range(1, LEVELS + 1):
        kids = [(2 * c[:, None, :] + kids_of[None]).reshape(-1, n) for c in cur]
        total = sum(map(len, kids))
        if total == 0:
            break
        if spent + total > budget:
            return Proof([], [], spent, totals=tuple(totals), dead=False, cut=total)
        spent += total
        totals.append(total)
        size = (tree0.box_hi - tree0.box_lo) / 2 ** (depth + k)
        encs = []
        for kd, s in zip(kids, sides, strict=True):
            lo = tree0.box_lo + kd * size
            encs.append(mech.enclose(lo, lo + size, s.mode))
        labs = [label_cells(e) for e in encs]
        trans = [np.zeros(len(kd), dtype=bool) for kd in kids]
        new_t = np.zeros((0, n), dtype=np.int64)
        if len(sides) == 2 and leg is not None and len(kids[0]) and len(kids[1]):
            bits = depth + k + 1
            keys = [_keys(kd, bits) for kd in kids]
            common, ia, ib = np.intersect1d(keys[0], keys[1], return_indices=True)
            if len(common):
                ts = transition_sign(encs[0].take(ia), encs[1].take(ib), leg) == sign
                trans[0][ia[ts]] = trans[1][ib[ts]] = True
                new_t = kids[0][ia[ts]]
        t_nodes = np.arange(len(kind), len(kind) + len(new_t))
        kind.extend([2] * len(new_t))
        group.extend([-1] * len(new_t))
        grew = False
        for j in range(len(sides)):
            new_in = kids[j][labs[j] == want]
            in_nodes = np.arange(len(kind), len(kind) + len(new_in))
            kind.extend([0] * len(new_in))
            group.extend([-1] * len(new_in))
            pieces = np.concatenate([new_in, new_t]) if len(new_t) else new_in
            cur[j] = kids[j][(labs[j] == BOUNDARY) & ~trans[j]]
            if len(pieces) == 0:
                continue
            grew = True
            start = sum(map(len, idx[j]))
            idx[j].append(pieces)
            lev[j].append(np.full(len(pieces), depth + k))
            node[j].append(np.concatenate([in_nodes, t_nodes]) if len(new_t) else in_nodes)
            level = np.concatenate(lev[j])
            label = np.zeros(len(level), dtype=np.int8)
            pt = CellTree(tree0.box_lo, tree0.box_hi, depth + k, level, np.concatenate(idx[j]), label, 0,
                          tree0.periodic)  # fmt: skip
            glob = np.concatenate(node[j])
            edges.append(glob[pt.touching(np.arange(start, len(level)), diagonal=True)])
        if not grew:
            continue
        e = np.concatenate(edges)
        kd = np.asarray(kind)
        bad = ((kd[e[:, 0]] == 2) & (kd[e[:, 1]] >= 1)) | ((kd[e[:, 1]] == 2) & (kd[e[:, 0]] >= 1))
        root = connected_components(len(kind), e[~bad])
        links = _links(sides, root, np.asarray(group))
        if links:
            inside = []
            for j in range(len(sides)):
                glob = np.concatenate(node[j])
                keep = kd[glob] == 0
                keep[: len(sides[j].terminals)] = False
                inside.append((np.concatenate(lev[j])[keep], np.concatenate(idx[j])[keep]))
            witness = _witnesses(sides, links, root, kd, idx, lev, node, tree0)
            return Proof(links, witness, spent, inside, tuple(totals), dead=False)
    return Proof([], [], spent, totals=tuple(totals))


def _keys(index: np.ndarray, bits: int) -> np.ndarray:
    key = np.zeros(len(index), dtype=np.int64)
    for d in range(index.shape[1]):
        key |= index[:, d] << (bits * d)
    return key


def _links(sides: list[Side], root: np.ndarray, group: np.ndarray) -> list[tuple[int, int, int, int]]:
    """(side a, terminal a, side b, terminal b): per component, its first terminal paired with the
    first terminal of every other group in it (groups are shared by the sides)."""
    first: dict[int, dict[int, tuple[int, int]]] = {}
    at = 0
    for j, s in enumerate(sides):
        for t in range(len(s.terminals)):
            first.setdefault(int(root[at + t]), {}).setdefault(int(group[at + t]), (j, t))
        at += len(s.terminals)
    out = []
    for by_group in first.values():
        items = sorted(by_group.values())
        out.extend((*items[0], *other) for other in items[1:])
    return out


def _witnesses(sides, links, root, kind, idx, lev, node, tree0) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per link, the box of a transition piece in the linked component (cross-sheet links; NaN
    boxes for links within one side)."""
    out = []
    n = tree0.dim
    offsets = np.cumsum([0] + [len(s.terminals) for s in sides])
    t_nodes = np.flatnonzero(kind == 2)
    for ja, ta, jb, _ in links:
        box = (np.full(n, np.nan), np.full(n, np.nan))
        if ja != jb and len(t_nodes):
            r = root[offsets[ja] + ta]
            mine = t_nodes[root[t_nodes] == r]
            if len(mine):
                glob = np.concatenate(node[0])
                pos = np.flatnonzero(glob == mine[0])[0]
                index, level = np.concatenate(idx[0])[pos], np.concatenate(lev[0])[pos]
                size = (tree0.box_hi - tree0.box_lo) / 2.0**level
                lo = tree0.box_lo + index * size
                box = (lo, lo + size)
        out.append(box)
    return out


class Proofs:
    """What the corridor searches of one build work out once: proofs, and the centre signs and wall
    features of the sheets' finest boundary cells (the neck joins and the crossings both read them,
    each sign, and a sheet's components found again after its orphan parts are split keep nearly
    all of its cells). A proof depends only on the mechanism, the sides' modes, cells and terminals
    (their cells, group partition, part flags), the sign, the leg and the budget: the same corridor
    is asked for again (a pair of components in both orders, a sheet's components found again) and
    is replayed for its budget, the same levels while their children fit in it, so the same links
    and the same children counted as spent as `prove` would give; a budget that would let a
    budget-cut proof go further proves it again. A cell's values depend on its mode and centre."""

    def __init__(self, mech: Mechanism) -> None:
        self.mech = mech
        self._kept: dict[tuple, Proof] = {}
        self._cells: dict[tuple, tuple[np.ndarray, tuple[np.ndarray, ...]]] = {}
        self.faces: dict = {}  # parts.part_edges' face joins, kept the same way

    def __call__(self, mech: Mechanism, sides: list[Side], sign: int, budget: int, leg: int | None = None) -> Proof:
        if mech is not self.mech:
            return prove(mech, sides, sign, budget, leg)
        key = (sign, leg, *(_side_key(s) for s in sides))
        kept = self._kept.get(key)
        if kept is not None:
            replayed = _replay(kept, budget)
            if replayed is not None:
                return replayed
        proof = prove(mech, sides, sign, budget, leg)
        self._kept[key] = proof
        return proof

    def centre_signs(self, mode: WorkingMode, tree: CellTree, cells: np.ndarray) -> np.ndarray:
        """exact_sign at the centres of deepest cells of a sheet ("hot" cells: those of the sign)."""
        if len(cells) == 0:
            return np.zeros(0, dtype=np.int8)
        return self._per_cell("sign", mode, tree, cells, lambda c: (exact_sign(self.mech, c, mode),))[0]

    def walls(self, mode: WorkingMode, tree: CellTree, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """constraints.Constraints.wall_features of the centre configurations of deepest cells."""
        free = self.mech.free_constraints  # type: ignore[attr-defined]
        def features(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return free.wall_features(link_points(self.mech, c, mode))

        o, lam = self._per_cell("walls", mode, tree, cells, features)
        return o, lam

    def _per_cell(self, what: str, mode: WorkingMode, tree: CellTree, cells: np.ndarray, compute) -> tuple:
        key = (what, mode, tree.depth, tree.box_lo.tobytes(), tree.box_hi.tobytes())
        keys = _keys(tree.index[cells].astype(np.int64), tree.depth + 1)
        have, values = self._cells.get(key, (np.zeros(0, dtype=np.int64), ()))
        pos = np.minimum(np.searchsorted(have, keys), max(len(have) - 1, 0))
        hit = have[pos] == keys if len(have) else np.zeros(len(keys), dtype=bool)
        if values and hit.all():
            return tuple(v[pos] for v in values)
        miss = np.flatnonzero(~hit)
        lo, hi = tree.bounds(cells[miss])
        new = compute(0.5 * (lo + hi))
        if not values:
            values = tuple(col[:0] for col in new)
        out = []
        for col, kept in zip(new, values, strict=True):
            full = np.empty((len(cells), *col.shape[1:]), dtype=col.dtype)
            full[hit] = kept[pos[hit]]
            full[miss] = col
            out.append(full)
        merged = np.concatenate([have, keys[miss]])
        order = np.argsort(merged, kind="stable")
        cols = tuple(np.concatenate([v, c])[order] for v, c in zip(values, new, strict=True))
        self._cells[key] = (merged[order], cols)
        return tuple(out)


def _side_key(s: Side) -> tuple:
    t = s.tree
    _, groups = np.unique(s.group, return_inverse=True)
    first = {}
    canon = np.asarray([first.setdefault(int(g), len(first)) for g in groups.ravel()], dtype=np.int64)
    return (
        s.mode, t.depth, t.box_lo.tobytes(), t.box_hi.tobytes(), tuple(t.periodic),
        t.level[s.cells].tobytes(), np.ascontiguousarray(t.index[s.cells]).tobytes(),
        t.level[s.terminals].tobytes(), np.ascontiguousarray(t.index[s.terminals]).tobytes(),
        canon.tobytes(), np.asarray(s.part, dtype=bool).tobytes(),
    )  # fmt: skip


def _replay(kept: Proof, budget: int) -> Proof | None:
    """The proof `prove` would give with `budget` (see Proofs), or None where it cannot be told."""
    spent = 0
    for i, total in enumerate(kept.totals):
        if spent + total > budget:
            return Proof([], [], spent, totals=kept.totals[:i], dead=False, cut=total)
        spent += total
    if kept.links or kept.dead:
        return kept
    if spent + kept.cut > budget:
        return Proof([], [], spent, totals=kept.totals, dead=False, cut=kept.cut)
    return None
