"""Aspects: connected components of inside cells of one sheet and sign.

Cells touching at a corner count as connected: both closed cells are certified, so
the shared corner is a valid configuration with a valid neighbourhood. Components that
the boundary band cuts apart at the resolution limit (thin tails) are joined when a
certified straight segment links them (certify.py): joins are proofs, never guesses.

Sheet = the configurations of one working mode, a graph over the workspace, so each
component of its inside(+) or inside(-) cells is an aspect (paper, section 4).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..mechanisms.mechanism import Mechanism, WorkingMode
from ..paving.certify import certify_segments
from ..paving.labels import BOUNDARY, INSIDE_NEG, INSIDE_POS, is_connected, label_cells, label_sign
from ..paving.tree import CellTree, connected_components, unique_rows
from .corridors import Proofs
from .necks import neck_joins
from .parts import part_edges, part_joins
from .refine import _neighbourhood
from .subdivide import Judge, outer_pixels, subdivide, touching

SMALL = 64  # components of at most this many cells look for a certified join
REACH = 12  # ... to cells of other components within this many cells
TRIES = (0, 1, 4, 16, 64)  # ... by segments between the closest cells: ranks tried per round
GROWTH = (4, 12, 32)  # ... or, failing that, refine the boundary cells this many cells around them
EXTRA = 4  # levels of that refinement


@dataclass(frozen=True)
class Aspect:
    """One aspect: its id (T1...), working mode, det A sign, sheet, certified area."""

    id: str
    mode: WorkingMode
    sign: int
    sheet: int
    area_inner: float
    region: str


def _joins(mech: Mechanism, mode: WorkingMode, tree: CellTree, inside: np.ndarray, comp: np.ndarray) -> np.ndarray:
    """Pairs of local indices whose components a certified segment links."""
    sizes = np.bincount(comp, minlength=len(inside))
    small = np.flatnonzero(sizes[comp] <= SMALL)
    if len(small) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    local = np.full(len(tree.label), -1, dtype=np.int64)
    local[inside] = np.arange(len(inside))
    offs = np.asarray([o for o in itertools.product(range(-REACH, REACH + 1), repeat=tree.dim) if any(o)])
    cand = []
    for lev in np.unique(tree.level[inside[small]]):
        mine = small[tree.level[inside[small]] == lev]
        nb = (tree.index[inside[mine]][:, None, :] + offs[None]).reshape(-1, tree.dim)
        src = np.repeat(mine, len(offs))
        tree.wrap_cells(nb, int(lev))
        keep = np.all((nb >= 0) & (nb < 2 ** int(lev)), axis=1)
        leaf = tree.containing(int(lev), nb[keep])
        other = np.where(leaf >= 0, local[np.maximum(leaf, 0)], -1)
        src = src[keep]
        hit = (other >= 0) & (comp[np.maximum(other, 0)] != comp[src])
        hit &= tree.label[inside[src]] == tree.label[inside[np.maximum(other, 0)]]
        cand.append(np.stack([src[hit], other[hit]], axis=1))
    cand = np.concatenate(cand)
    if len(cand) == 0:
        return cand
    lo, hi = tree.bounds(inside)
    centre = 0.5 * (lo + hi)
    start, end = centre[cand[:, 0]], _nearest_image(tree, centre[cand[:, 0]], centre[cand[:, 1]])
    order = np.argsort(np.linalg.norm(end - start, axis=1), kind="stable")
    cand, start, end = cand[order], start[order], end[order]
    # per pair of components, the closest candidate first, then (pair still unjoined) the next
    # ones in rounds of growing size: the closest segment may graze a singularity the next avoids
    _, group = unique_rows(np.stack([comp[cand[:, 0]], comp[cand[:, 1]]], axis=1), return_inverse=True)
    group = group.ravel()
    by_group = np.argsort(group, kind="stable")  # within a group: by distance
    rank = np.empty(len(group), dtype=np.int64)
    rank[by_group] = np.arange(len(group)) - np.searchsorted(group[by_group], group[by_group])
    joined = np.zeros(group.max() + 1, dtype=bool)
    out = []
    for lo_rank, hi_rank in itertools.pairwise(TRIES):
        now = np.flatnonzero((rank >= lo_rank) & (rank < hi_rank) & ~joined[group])
        if len(now) == 0:
            break
        sign = label_sign(tree.label[inside[cand[now, 0]]])
        now = now[certify_segments(mech, mode, sign, start[now], end[now])]
        joined[group[now]] = True
        out.append(cand[now])
    return np.concatenate(out) if out else np.zeros((0, 2), dtype=np.int64)


def _nearest_image(tree: CellTree, source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Each target shifted by whole periods on the periodic axes to its copy nearest the source:
    the segment source -> copy is the short way across a seam (phi near -pi to phi near +pi),
    not the long way round. Its points may leave the box on those axes; a mechanism's enclosures
    take a periodic coordinate modulo its period (planar3.py), as locate's certified moves do."""
    out = np.array(target, dtype=float)
    for d in np.flatnonzero(tree.periodic):
        width = tree.box_hi[d] - tree.box_lo[d]
        out[:, d] -= width * np.round((out[:, d] - source[:, d]) / width)
    return out


def _refined_joins(
    mech: Mechanism, mode: WorkingMode, tree: CellTree, inside: np.ndarray, comp: np.ndarray
) -> np.ndarray:
    """Pairs of local indices joined through refined boundary cells around small components.

    A thin tail of an aspect (a sliver between a reach circle and det A = 0, about a cell
    wide) leaves a few inside cells cut off by boundary cells. Around each small component the
    finest boundary cells within `grow` cells (GROWTH, widening while still unjoined) are split
    up to EXTRA more levels where still undecided (subdivide.py) and labelled in this sheet;
    inside children of the component's sign that touch each other and the leaves (as closed
    boxes) prove a connection, as certain as the cells' own labels (a shared point of two
    certified closed boxes is a valid configuration)."""
    sizes = np.bincount(comp, minlength=len(inside))
    roots = np.unique(comp[sizes[comp] <= SMALL])
    if len(roots) == 0 or len(np.unique(comp)) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    local = np.full(len(tree.label), -1, dtype=np.int64)
    local[inside] = np.arange(len(inside))
    depth = tree.depth
    wrap = tuple(bool(p) for p in tree.periodic)
    out = []
    for root in roots:
        mine = inside[comp == root]
        if (tree.level[mine] != depth).any():
            continue
        want = int(tree.label[mine[0]])
        for grow in GROWTH:
            near = np.unique(_neighbourhood(tree, tree.index[mine], grow, with_self=False)[:, 1])
            cells = near[(tree.label[near] == BOUNDARY) & (tree.level[near] == depth)]
            if len(cells) == 0:
                break
            kids = subdivide(tree, cells, EXTRA, _judge_inside(mech, mode, want))
            if len(kids.lo) == 0:
                continue
            # kid -> leaf edges: the leaves holding the pixels around the kids (closed boxes touch)
            row, pix = outer_pixels(kids, wrap)
            lf = tree.containing(depth, pix >> EXTRA)
            good = (lf >= 0) & (tree.label[np.maximum(lf, 0)] == want)
            row, lf = row[good], lf[good]
            leaves, inv = np.unique(np.concatenate([mine, lf]), return_inverse=True)
            n_kids = len(kids.lo)
            edges = [touching(kids, wrap), np.stack([row, n_kids + inv[len(mine) :]], axis=1)]
            lab = connected_components(n_kids + len(leaves), np.concatenate(edges))
            of_leaf = lab[n_kids:]
            linked = np.isin(of_leaf, of_leaf[np.isin(leaves, mine)]) & (comp[local[leaves]] != root)
            out.extend((local[mine[0]], local[lf]) for lf in leaves[linked])
            if linked.any():
                break
    return np.asarray(out, dtype=np.int64).reshape(-1, 2)


def _judge_inside(mech: Mechanism, mode: WorkingMode, want: int) -> Judge:
    """Children inside of label `want` kept; split further while undecided and det A not proven
    of the other sign (no descendant of such a child is inside of `want`)."""
    other = -1 if want == INSIDE_POS else 1

    def judge(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        enc = mech.enclose(lo, hi, mode)
        label = label_cells(enc)
        return (label == want).astype(np.int8), (label == BOUNDARY) & (enc.det_sign != other)

    return judge


def sheet_components(
    mech: Mechanism,
    mode: WorkingMode,
    tree: CellTree,
    proofs: Proofs | None = None,
    necks: list[tuple[np.ndarray, np.ndarray]] | None = None,
) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(sign, inside leaf ids, connected leaf ids) of each aspect of one sheet: components of
    its inside leaves and of its connected leaves' parts of that sign (parts.py); `proofs`: what a
    build's corridor searches keep (corridors.Proofs), for the neck joins; `necks`, if given (3-D),
    gets the (level, index) of the inside children of each neck proof that joined (the model keeps
    them: a plan routes through them, tasks/plan_cells.py)."""
    inside = np.flatnonzero((tree.label == INSIDE_POS) | (tree.label == INSIDE_NEG))
    conn = np.flatnonzero(is_connected(tree.label))
    if len(inside) == 0 and len(conn) == 0:
        return []
    pairs = tree.touching(np.concatenate([inside, conn]), diagonal=True)
    same = pairs[(tree.label[pairs[:, 0]] == tree.label[pairs[:, 1]]) & (label_sign(tree.label[pairs[:, 0]]) != 0)]
    local = np.full(len(tree.label), -1, dtype=np.int64)
    local[inside] = np.arange(len(inside))
    edges = local[same]
    part_leaf, part_sign = np.zeros(0, np.int64), np.zeros(0, np.int64)
    if len(conn):
        faces = None if proofs is None else proofs.faces
        part_leaf, part_sign, extra = part_edges(mech, mode, tree, inside, pairs, faces)
        edges = np.concatenate([edges, extra])
    n = len(inside) + len(part_leaf)
    comp = connected_components(n, edges)
    joins = _joins(mech, mode, tree, inside, comp[: len(inside)])
    if len(part_leaf):
        joins = np.concatenate([joins, part_joins(mech, mode, tree, inside, comp, part_leaf, part_sign)])
    if len(joins):
        edges = np.concatenate([edges, joins])
        comp = connected_components(n, edges)
    # refined joins split a cell into 2^(dim EXTRA) children: affordable in the plane only (in
    # 3-D, 4096 per cell); in 3-D only corridors of boundary cells along sampled necks are refined
    if tree.dim == 2:
        joins = _refined_joins(mech, mode, tree, inside, comp[: len(inside)])
    else:
        joins = neck_joins(mech, mode, tree, inside, comp[: len(inside)], necks, proofs)
    if len(joins):
        comp = connected_components(n, np.concatenate([edges, joins]))
    sign = np.concatenate([label_sign(tree.label[inside]), part_sign])
    out = []
    for r in np.unique(comp):
        members = np.flatnonzero(comp == r)
        mine, theirs = members[members < len(inside)], members[members >= len(inside)] - len(inside)
        out.append((int(sign[r]), inside[mine], part_leaf[theirs]))
    return out


def order_key(sign: int, sheet: int, area: float, first_leaf_key: int) -> tuple:
    """det A sign (+ first), working mode order, decreasing area; ties by position."""
    return (0 if sign > 0 else 1, sheet, -round(area, 9), first_leaf_key)
