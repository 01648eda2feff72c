"""An aspect's cells as a graph, for motion plans (read from the model, never changing it).

Nodes: the aspect's target leaves: the inside leaves of its sheet and sign, and the connected
leaves whose part of that sign lies in it (a part need not be convex: a plan crosses one only
along certified segments). Edges: leaves whose closed boxes touch (a face, an edge or a
corner, the aspects' own rule), weighted by the distance of their centres in the plan metric
(each axis divided by the model box's width; a periodic axis the short way). Where touching
leaves leave the aspect in several pieces (the aspects also join cells across gaps at the
resolution limit), pieces are joined by certified straight segments between nearby inside
leaves, kept on the edge (`via`). Built once per model and aspect on first use, held as
compressed sparse rows (plan_graph.py).
"""

from __future__ import annotations

import contextlib
import contextvars
import itertools
import threading
import time
import weakref
from collections import OrderedDict
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..paving.certify import certify_segments
from ..paving.retraction import has_certificate, retractions
from ..paving.tree import DENSE_BITS, connected_components
from ..regions.kept_necks import touching_boxes, unique_boxes
from ..regions.model import RegionModel
from ..regions.necks import neck_joins
from ..regions.parts import exact_sign
from .plan_graph import CellGraph

NECKS_AGAIN = "again"  # aspect_cells' necks: the boxes kept and those proven again (_through_necks)
PART_COST = 2.0  # cost factor of an edge into a connected leaf's part (crossed by its retraction)
CROWDING = 1.0  # extra cost per unit length through a deepest leaf (less for larger ones)
JOIN_REACH = 12  # finest cells (plan metric) within which a node of another piece is tried
JOIN_NEAREST = 8  # nearest nodes of the tree tried from each node of a smaller piece
MAX_PIECES = 64  # pieces of one aspect's graph joined at most (the largest ones)
RASTER_FROM = 2000  # leaves from which touching leaves are looked up in the deepest raster
JOIN_TRIES = (0, 1, 4, 16, 64)  # per pair of pieces: ranks of candidate segments tried per round


def metric(model: RegionModel) -> np.ndarray:
    """Per pose axis, the weight of the plan metric: 1 / the model box's width."""
    lo, hi = model.box
    return 1.0 / (hi - lo)


def periods(model: RegionModel) -> np.ndarray:
    """Per pose axis, its period (the box's width) where periodic, else 0."""
    lo, hi = model.box
    return np.where(np.asarray(model.trees[0].periodic), hi - lo, 0.0)


def nearest_copy(source: np.ndarray, target: np.ndarray, period: np.ndarray) -> np.ndarray:
    """target shifted by whole periods to its copy nearest source (the short way across a seam)."""
    target = np.array(target, dtype=float)
    per = period > 0
    if per.any():
        shift = np.zeros_like(target)
        shift[..., per] = period[per] * np.round((target[..., per] - source[..., per]) / period[per])
        target = target - shift
    return target


@dataclass(frozen=True, eq=False)
class AspectCells:
    """The graph of one aspect's target leaves: node i is sheet-local leaf `leaf[i]`."""

    aspect: int
    sheet: int
    sign: int
    leaf: np.ndarray  # (n,) ascending
    part: np.ndarray  # (n,) bool: a connected leaf's part (not convex)
    lo: np.ndarray
    hi: np.ndarray
    centre: np.ndarray
    point: np.ndarray  # (n, dim) a valid pose of each node: an inside leaf's centre, a part's corner K
    order: np.ndarray  # (n, dim) a part's retraction axes (paving.retraction.retractions); -1 elsewhere
    accept: np.ndarray  # (sheet's leaves,) bool: the aspect's inside leaves (paving.walk's proofs)
    graph: CellGraph  # edge attributes: weight; via (origin node, p, q), a certified segment p -> q;
    # face, a valid pose on the face two parts share (parts are joined through it)
    # the refined boxes of necks added as nodes after the leaves (_through_necks): True, or
    # NECKS_AGAIN (the build's and those proven again between this graph's pieces)
    necks: bool | str = False

    def node(self, leaf: np.ndarray) -> np.ndarray:
        """Node of each sheet-local leaf, -1 for a leaf not in the aspect."""
        leaf = np.asarray(leaf, dtype=np.int64)
        pos = np.minimum(np.searchsorted(self.leaf, leaf), max(len(self.leaf) - 1, 0))
        return np.where((len(self.leaf) > 0) & (self.leaf[pos] == leaf), pos, -1)


def _cells_of(model: RegionModel, aspect: int) -> AspectCells:
    asp = model.aspects[aspect]
    sheet, sign = asp.sheet, asp.sign
    tree, mech, mode = model.trees[sheet], model.mechanism, model.modes[sheet]
    inside = np.flatnonzero(model.aspect_of[sheet] == aspect)
    part_of = model.part_of[sheet]
    parts = np.flatnonzero(part_of[:, 0 if sign > 0 else 1] == aspect) if len(part_of) else np.zeros(0, np.int64)
    leaf = np.unique(np.concatenate([inside, parts]))
    part = np.isin(leaf, parts)
    lo, hi = tree.bounds(leaf)
    centre = 0.5 * (lo + hi)
    point = centre.copy()
    order = np.full(lo.shape, -1, dtype=np.int64)
    if part.any():  # a part's valid pose: the corner K it retracts to, along `order` (else unusable)
        point[part] = np.nan
        if has_certificate(mech):
            ok, corner, axes = retractions(mech, lo[part], hi[part], mode, np.full(int(part.sum()), sign))
            rows = np.flatnonzero(part)[ok]
            point[rows], order[rows] = corner[ok], axes[ok]
    accept = np.zeros(len(tree.label), dtype=bool)
    accept[inside] = True
    empty = CellGraph.build(len(leaf), [], [], [])
    cells = AspectCells(aspect, sheet, sign, leaf, part, lo, hi, centre, point, order, accept, empty)
    raster = len(leaf) > RASTER_FROM and tree.dim * tree.depth <= DENSE_BITS
    pairs = tree.touching(leaf, diagonal=True, raster=raster)
    u, v = cells.node(pairs[:, 0]), cells.node(pairs[:, 1])
    keep = (u >= 0) & (v >= 0) & (u != v)
    u, v = np.minimum(u[keep], v[keep]), np.maximum(u[keep], v[keep])
    if len(u):
        key = np.unique(u.astype(np.int64) * len(leaf) + v)  # one edge per pair (1-D keys: a fast sort)
        u, v = key // len(leaf), key % len(leaf)
    usable = np.isfinite(point).all(axis=1)
    u, v = u[usable[u] & usable[v]], v[usable[u] & usable[v]]
    w, period = metric(model), periods(model)
    pp = np.flatnonzero(part[u] & part[v])  # two parts join only through a valid pose on their face
    faces = _face_poses(model, cells, u[pp], v[pp])
    found = np.isfinite(faces).all(axis=1)
    face_key = u[pp[found]].astype(np.int64) * len(leaf) + v[pp[found]]  # u < v: ascending (u, v came sorted)
    keep = np.ones(len(u), dtype=bool)
    keep[pp[~found]] = False
    u, v = u[keep], v[keep]
    d = (nearest_copy(centre[u], centre[v], period) - centre[u]) * w
    # small leaves (along the aspect's boundary) cost more: paths keep off the boundary where the
    # aspect allows, through fewer, larger cells (a wider channel to pull taut, fewer corners)
    fine = 2.0 ** (tree.level[leaf] - tree.depth)  # 1 for a deepest leaf, 1/2 a level up, ...
    cost = np.linalg.norm(d, axis=1) * (1.0 + CROWDING * 0.5 * (fine[u] + fine[v]))
    cost *= np.where(part[u] | part[v], PART_COST, 1.0)  # a part is crossed by a detour to its corner
    graph = CellGraph.build(len(leaf), u, v, cost)
    cells = replace(cells, graph=replace(graph, face_key=face_key, face_pose=faces[found]))
    return _join_pieces(model, cells)


def _through_necks(model: RegionModel, cells: AspectCells, again: bool = False) -> AspectCells:
    """The aspect's graph with the inside children of refined corridors (regions/necks.py: the
    proofs that joined pieces through necks thinner than a cell) as extra nodes after the leaves,
    each joined to the boxes it touches as a closed box: a plan routes through them as through
    leaves (they are inside(sign) boxes of the sheet). The children are the build's, kept with the
    model (`RegionModel.neck_boxes`: every neck proof of the sheet, whatever pieces it joined);
    those of the aspect are the ones linked to its inside leaves by touching boxes (a box touching
    an inside leaf of the aspect shares a valid pose with it, so it has the aspect's sign and is in
    it). A model that kept none (the plane), or `again`, proves the necks between the graph's pieces
    again (as a plan did before the build kept them: the build's pieces are the sheet's components
    before its necks, which a plan's graph, built otherwise, may split elsewhere); with `again` the
    boxes kept and those proven again are added."""
    tree = model.trees[cells.sheet]
    necks = NECKS_AGAIN if again and model.neck_boxes else True
    count, piece = cells.graph.components()
    if count < 2:
        return replace(cells, necks=necks)
    n = len(cells.leaf)
    if model.neck_boxes and not again:  # the build's boxes and links: nothing to prove or look up
        kept = model.neck_boxes[cells.sheet]
        kid_level, kid_index = np.asarray(kept.level, np.int64), np.asarray(kept.index, np.int64)
        kid, to = kept.links()
        node = np.where(to < 0, cells.node(-1 - np.minimum(to, -1)), n + to)  # a leaf's node, -1: not here
        u, v = n + kid, node
        distinct = True  # each link once, none between two leaves
    else:
        found: list[tuple[np.ndarray, np.ndarray]] = []
        if model.neck_boxes:
            found.append((model.neck_boxes[cells.sheet].level, model.neck_boxes[cells.sheet].index))
        inside = np.flatnonzero(~cells.part)
        neck_joins(model.mechanism, model.modes[cells.sheet], tree, cells.leaf[inside],
                   piece[inside].astype(np.int64), found)  # fmt: skip
        kid_level, kid_index = (np.asarray(a, np.int64) for a in unique_boxes(found, tree.dim))
        kid, other = touching_boxes(tree, cells.leaf, kid_level, kid_index)
        u, v = n + kid, other  # the nodes: the leaves, then the children
        distinct = False
    if len(kid_level) == 0:
        return replace(cells, necks=necks)
    keep = (v >= 0) & (u != v)
    keep[keep] &= ~((v[keep] < n) & cells.part[np.minimum(v[keep], n - 1)])  # parts join no refined box here
    u, v = u[keep], v[keep]
    # the children linked to the aspect's inside leaves (through each other), renumbered after them
    root = connected_components(n + len(kid_level), np.stack([u, v], axis=1))
    held = np.zeros(len(root), dtype=bool)
    held[root[:n][~cells.part]] = True
    mine = held[root[n:]]
    if not mine.any():
        return replace(cells, necks=necks)
    new = np.full(n + len(kid_level), -1, dtype=np.int64)
    new[:n] = np.arange(n)
    new[n:][mine] = n + np.arange(int(mine.sum()))
    u, v = new[u], new[v]
    keep = (u >= 0) & (v >= 0)
    u, v = u[keep], v[keep]
    kid_level, kid_index = kid_level[mine], kid_index[mine]
    total = n + len(kid_level)
    size = (tree.box_hi - tree.box_lo) / 2.0 ** kid_level[:, None]
    lo = tree.box_lo + kid_index * size
    grown = replace(
        cells,
        part=np.concatenate([cells.part, np.zeros(len(lo), bool)]),
        lo=np.concatenate([cells.lo, lo]),
        hi=np.concatenate([cells.hi, lo + size]),
        centre=np.concatenate([cells.centre, lo + 0.5 * size]),
        point=np.concatenate([cells.point, lo + 0.5 * size]),
    )
    grown = replace(grown, necks=necks)
    w, period = metric(model), periods(model)
    u, v = np.minimum(u, v), np.maximum(u, v)
    if not distinct:
        key = np.unique(u.astype(np.int64) * total + v)  # one edge per pair, none already in the graph
        u, v = key // total, key % total
    d = np.linalg.norm((nearest_copy(grown.centre[u], grown.centre[v], period) - grown.centre[u]) * w, axis=1)
    return replace(grown, graph=cells.graph.with_edges(total, u, v, d * (1.0 + CROWDING)))


FACE_GRID = 5  # poses per axis of a shared face tried when its own proof fails (as regions/parts.py)
FACE_CHUNK = 1 << 17  # poses evaluated at once (a 3-D aspect at depth 7 has ~10^5 faces of parts)


def _face_poses(model: RegionModel, cells: AspectCells, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """A valid pose (exactly evaluated) of the aspect's sign on the face parts u[i] and v[i] share
    (NaN where none is found), found as regions/parts.py found their join: either part's corner K
    where it lies on the face (its retraction proved it valid: no evaluation), else a corner of
    the face, else a pose of a FACE_GRID grid. The
    pose is in u's frame (v's box taken as its copy nearest u's across a periodic seam)."""
    mech, mode, sign = model.mechanism, model.modes[cells.sheet], cells.sign
    dim = cells.lo.shape[1]
    out = np.full((len(u), dim), np.nan)
    if len(u) == 0:
        return out
    shift = nearest_copy(cells.centre[u], cells.centre[v], periods(model)) - cells.centre[v]
    a, b = np.maximum(cells.lo[u], cells.lo[v] + shift), np.minimum(cells.hi[u], cells.hi[v] + shift)
    lo, hi = np.minimum(a, b), np.maximum(a, b)  # rounding may swap a face's equal bounds
    for k, at in ((cells.point[u], 0.0), (cells.point[v], shift)):  # a part's corner K on the face:
        k = k + at  # valid (exactly, as its retraction proved it), nothing to evaluate
        on = ~np.isfinite(out).all(axis=1) & np.all((lo <= k) & (k <= hi), axis=1)
        out[on] = k[on]
    for n in (2, FACE_GRID):  # (the face's own certificate adds nothing: its K is a corner of the face)
        todo = np.flatnonzero(~np.isfinite(out).all(axis=1))
        if len(todo) == 0:
            break
        grid = np.asarray(list(itertools.product(np.linspace(0.0, 1.0, n), repeat=dim)))
        for start in range(0, len(todo), FACE_CHUNK // len(grid)):  # in chunks: 125 poses a face in 3-D
            now = todo[start : start + FACE_CHUNK // len(grid)]
            poses = lo[now, None, :] + grid[None] * (hi - lo)[now, None, :]
            good = (exact_sign(mech, poses.reshape(-1, dim), mode) == sign).reshape(len(now), -1)
            has = good.any(axis=1)
            out[now[has]] = poses[has, np.argmax(good[has], axis=1)]
    return out


def _join_pieces(model: RegionModel, cells: AspectCells) -> AspectCells:
    """Edges with a certified segment (`via`) between the graph's pieces: from each node of a
    smaller piece, the JOIN_NEAREST nearest nodes of other pieces (by their valid poses, within
    JOIN_REACH finest cells; scipy's KD-tree, periodic axes wrapped), tried nearest first per pair
    of pieces in rounds (JOIN_TRIES) until one certifies."""
    from scipy.spatial import cKDTree

    count, label = cells.graph.components()
    if count < 2:
        return cells
    tree = model.trees[cells.sheet]
    rank_of = np.empty(count, dtype=np.int64)
    rank_of[np.argsort(-np.bincount(label, minlength=count), kind="stable")] = np.arange(count)
    piece = rank_of[label]  # 0: the largest piece
    pieces = range(count)
    usable = np.isfinite(cells.point).all(axis=1)
    w, period = metric(model), periods(model)
    box_lo, _ = model.box
    size = np.where(period > 0, 1.0, 4.0)  # periodic axes wrap; others never do (points within [0, 1])
    x = np.mod((cells.point - box_lo) * w, size)
    reach = JOIN_REACH / 2**tree.depth
    members = [np.flatnonzero((piece == k) & usable) for k in range(min(len(pieces), MAX_PIECES))]
    kds = [cKDTree(x[m], boxsize=size) if len(m) else None for m in members]
    cand_parts, dist_parts = [], []
    for k in range(1, len(members)):  # each smaller piece against every other one
        for j, kd in enumerate(kds):
            if j == k or kd is None or len(members[k]) == 0:
                continue
            dist, near = kd.query(x[members[k]], k=JOIN_NEAREST, distance_upper_bound=reach)
            hit = np.isfinite(dist)
            src = np.broadcast_to(members[k][:, None], dist.shape)[hit]
            cand_parts.append(np.stack([src, members[j][near[hit]]], axis=1))
            dist_parts.append(dist[hit])
    if not cand_parts or not sum(len(c) for c in cand_parts):
        return cells
    cand, dist = np.concatenate(cand_parts), np.concatenate(dist_parts)
    order = np.argsort(dist, kind="stable")
    cand = cand[order]
    _, group = np.unique(np.sort(piece[cand], axis=1), axis=0, return_inverse=True)
    group = group.ravel()
    by_group = np.argsort(group, kind="stable")
    rank = np.empty(len(group), dtype=np.int64)
    rank[by_group] = np.arange(len(group)) - np.searchsorted(group[by_group], group[by_group])
    joined = np.zeros(group.max() + 1, dtype=bool)
    start = cells.point[cand[:, 0]]
    end = nearest_copy(start, cells.point[cand[:, 1]], period)
    mech, mode = model.mechanism, model.modes[cells.sheet]
    new_u, new_v, new_w, via = [], [], [], {}
    for lo_rank, hi_rank in itertools.pairwise(JOIN_TRIES):
        now = np.flatnonzero((rank >= lo_rank) & (rank < hi_rank) & ~joined[group])
        if len(now) == 0:
            break
        now = now[certify_segments(mech, mode, cells.sign, start[now], end[now])]
        for i in now.tolist():
            if joined[group[i]]:
                continue
            joined[group[i]] = True
            a, b = int(cand[i, 0]), int(cand[i, 1])
            length = float(np.linalg.norm((end[i] - start[i]) * w))
            new_u.append(min(a, b))
            new_v.append(max(a, b))
            new_w.append(length)
            via[(min(a, b), max(a, b))] = {"via": (a, start[i], end[i])}
    return replace(cells, graph=cells.graph.with_edges(cells.graph.n, new_u, new_v, new_w, via)) if new_u else cells


class PlanError(Exception):
    """No proven plan was found (the task itself may be feasible): the reason, in words."""


class PlanBudget(PlanError):
    """The planning time budget ran out (a model-wide build it waited for goes on in its thread)."""


_DEADLINE: contextvars.ContextVar[float | None] = contextvars.ContextVar("plan_deadline", default=None)
# entries kept per model and kind, least recently used evicted past it (an aspect's graph of a
# 3-DOF model at depth 7 holds ~10^5-10^6 nodes; a shortest-path tree a dict per node)
KEEP = {"cells": 24, "cells+necks": 24, "pieces": 24, "pieces+necks": 24, "landmarks": 24, "paths": 32, "crossing": 512}


@contextlib.contextmanager
def budget(deadline: float) -> Iterator[None]:
    """Within it, a model-wide build a plan waits for (`cached`) runs in its own thread and the plan
    waits for it only until `deadline` (time.monotonic()), then PlanBudget; the build goes on and is
    kept for the next request."""
    token = _DEADLINE.set(deadline)
    try:
        yield
    finally:
        _DEADLINE.reset(token)


def check_budget() -> None:
    """PlanBudget past the current plan's deadline."""
    deadline = _DEADLINE.get()
    if deadline is not None and time.monotonic() > deadline:
        raise PlanBudget("the planning time budget ran out")


@dataclass(eq=False)
class _Slot:
    done: threading.Event = field(default_factory=threading.Event)
    value: Any = None
    error: BaseException | None = None


_CACHE: weakref.WeakKeyDictionary[RegionModel, OrderedDict[Any, _Slot]] = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


def _fill(model: RegionModel, key: Any, slot: _Slot, build: Callable[[], Any]) -> None:
    try:
        slot.value = build()
    except BaseException as e:
        slot.error = e
        with _LOCK:
            entries = _CACHE.get(model)
            if entries is not None and entries.get(key) is slot:
                del entries[key]
    finally:
        slot.done.set()


def cached(model: RegionModel, key: Any, build: Callable[[], Any]) -> Any:
    """What the plans derive from a model alone (aspect graphs, proven branch changes, shortest
    path trees), kept beside it, built once: the first caller builds, later ones wait for it (one
    lock for the table; no two threads build one entry). Bounded: KEEP entries per kind, least
    recently used evicted. Within a plan's `budget`, the build runs in its own thread and the plan
    waits for it until its deadline (PlanBudget), the build going on for the next request."""
    with _LOCK:
        entries = _CACHE.setdefault(model, OrderedDict())
        slot = entries.get(key)
        mine = slot is None
        if mine:
            slot = entries[key] = _Slot()
            kind = [k for k in entries if k[0] == key[0] and entries[k].done.is_set()]
            for old in kind[: max(0, len(kind) + 1 - KEEP.get(key[0], 64))]:
                del entries[old]
        else:
            entries.move_to_end(key)
    deadline = _DEADLINE.get()
    if mine:
        if deadline is None:
            _fill(model, key, slot, build)
        else:
            threading.Thread(target=_fill, args=(model, key, slot, build), daemon=True,
                             name=f"plan-{key[0]}").start()  # fmt: skip
    wait = None if deadline is None else max(0.0, deadline - time.monotonic())
    if not slot.done.wait(wait):
        raise PlanBudget(f"the planning time budget ran out while the model's {key[0]} for plans were being built "
                         "(they go on being built: a later request finds them)")  # fmt: skip
    if slot.error is not None:
        raise slot.error
    return slot.value


def aspect_cells(model: RegionModel, aspect: int, necks: bool | str = False) -> AspectCells:
    """The aspect's graph (built on first use); `necks`: with the refined boxes of its necks as
    nodes after the leaves (_through_necks, the same leaf nodes), built only for a plan whose two
    ends the graph without them leaves in different pieces (or that finds no path without them):
    True, the boxes the build kept (RegionModel.neck_boxes; where it kept none, proven again);
    NECKS_AGAIN, those and the necks proven again between the graph's pieces (~4 s of a 3-RRR
    aspect at depth 7: only where the kept boxes do not join the plan's ends, full_necks)."""
    if necks:
        again = necks == NECKS_AGAIN and bool(model.neck_boxes)
        return cached(model, ("cells+necks", aspect, again),
                      lambda: _through_necks(model, aspect_cells(model, aspect), again))  # fmt: skip
    return cached(model, ("cells", aspect), lambda: _cells_of(model, aspect))


def full_necks(model: RegionModel) -> bool | str:
    """The `necks` of aspect_cells with every neck box a plan may find: NECKS_AGAIN where the model
    kept its necks' boxes, else True (proven on first use)."""
    return NECKS_AGAIN if model.neck_boxes else True


def graph_for(model: RegionModel, aspect: int, a: int, b: int) -> AspectCells:
    """The aspect's graph a path between nodes a and b is searched in: without the necks' boxes
    where a and b are in one piece of it, else with the boxes the build kept where they join a and
    b, else with those proven again too (full_necks)."""
    cells = aspect_cells(model, aspect)
    count, piece = cached(model, ("pieces", aspect), cells.graph.components)  # once per aspect
    if count == 1 or piece[a] == piece[b]:
        return cells
    necked = aspect_cells(model, aspect, necks=True)
    if not model.neck_boxes:
        return necked
    _, piece = cached(model, ("pieces+necks", aspect), necked.graph.components)
    return necked if piece[a] == piece[b] else aspect_cells(model, aspect, necks=NECKS_AGAIN)


LANDMARKS = 6  # landmarks of an aspect's A* heuristic


def landmarks(model: RegionModel, aspect: int, necks: bool = False) -> np.ndarray:
    """(LANDMARKS, nodes) shortest distances in the aspect's graph from a few landmark nodes
    (farthest-point picks), for A*'s ALT heuristic: |d(L, goal) - d(L, u)| is a lower bound of the
    distance u -> goal by the triangle inequality (blocking edges only lengthens paths), far
    tighter than the straight line where the aspect winds. Computed once per aspect by scipy's
    Dijkstra on the graph's weights (the search: plan_graph.CellGraph.astar)."""

    def build() -> np.ndarray:
        from scipy.sparse.csgraph import dijkstra

        csr = aspect_cells(model, aspect, necks).graph.csr()
        rows = [dijkstra(csr, directed=False, indices=0)]
        picks = [int(np.argmax(np.where(np.isfinite(rows[0]), rows[0], -1.0)))]
        rows = []
        for _ in range(LANDMARKS):
            rows.append(dijkstra(csr, directed=False, indices=picks[-1]))
            near = np.min(np.where(np.isfinite(rows), rows, np.inf), axis=0)
            picks.append(int(np.argmax(np.where(np.isfinite(near), near, -1.0))))
        out = np.asarray(rows)
        out[~np.isfinite(out)] = np.nan  # another piece: that landmark says nothing
        return out

    return cached(model, ("landmarks", aspect, necks), build)


def prepare(model: RegionModel, aspect: int) -> None:
    """Build what plans through this aspect read (its graph, its landmarks) if not yet: model-wide,
    kept, built on the first plan through the aspect (within its budget, see `cached`)."""
    aspect_cells(model, aspect)
    landmarks(model, aspect)


def paths_to(model: RegionModel, aspect: int, node: int, necks: bool = False) -> np.ndarray:
    """Shortest paths in the aspect's graph to `node`, from every node: the next node of each (< 0:
    none; `node` itself: -9999; scipy's Dijkstra, built on first use): a branch change's end is
    the goal of many plans."""

    def build() -> np.ndarray:
        from scipy.sparse.csgraph import dijkstra

        _, pred = dijkstra(aspect_cells(model, aspect, necks).graph.csr(), directed=False, indices=node,
                           return_predecessors=True)  # fmt: skip
        return pred.astype(np.int32)

    return cached(model, ("paths", aspect, node, necks), build)
