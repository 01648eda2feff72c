"""A pose path inside one aspect between two of its configurations, every segment proven.

The straight segment when it is proven (paving/certify.py, else paving/walk.py by the inside
leaves it crosses). Otherwise a shortest path through the aspect's cells (plan_cells.py's graph:
A* over plan_graph.py's rows, centre distances, a landmark heuristic; or, toward a branch
change's end, the cached shortest-path tree rooted there) gives a channel of boxes, and waypoints in it: leaf
centres and the centres of the boxes two touching leaves share, so each step lies in one closed
inside leaf (proven by its label: a box is convex). Connected leaves' parts are not convex: a run
of them is crossed by their retractions (a valid pose slides to the part's corner K along the
proof's axes, valid all the way) through the valid poses on the faces that joined them; a step
still unproven is certified, or its parts blocked and A* asked again. The path is then pulled
taut in its channel: from each waypoint, the farthest later one whose segment the channel's
inside boxes cover with no gap (exact slab arithmetic: the same proof, many steps at once).
Boxes and waypoints are unwrapped along periodic axes (each the copy nearest the previous
one), so a path crosses a seam the short way.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from ..paving.certify import certify_segments
from ..paving.walk import GAP, walk_segments
from ..regions.model import RegionModel
from .locate import leaf_finder
from .plan_cells import AspectCells, PlanError, landmarks, metric, nearest_copy, paths_to, periods

SPAN = 256  # waypoints ahead a taut step may reach
WINDOW = 8  # ... tried at first
GREED = 1.2  # A* heuristic weight (see _astar)
RETRIES = 8  # A* runs after blocking the parts of a step that failed


@dataclass(frozen=True)
class End:
    """A configuration of the aspect's sheet and sign, and how it reaches the aspect's cells:
    `link`, the end of a certified segment pose -> link in node's leaf, None when the pose is in
    that leaf itself."""

    pose: np.ndarray
    node: int
    link: np.ndarray | None


def _astar(model: RegionModel, cells: AspectCells, src: int, dst: int, blocked: set[tuple[int, int]]) -> list[int]:
    """A* over the aspect's graph; `blocked`: edges (u, v), u < v, and nodes (n, n) left out. The
    heuristic: the larger of the straight-line distance and the landmarks' bound (plan_cells.
    landmarks), times GREED (weighted A*: a path within GREED of the shortest through the cells,
    found exploring fewer of them; it is pulled taut after)."""
    w, period = metric(model), periods(model)
    goal = cells.centre[dst]
    line = np.linalg.norm((nearest_copy(goal, cells.centre, period) - goal) * w, axis=1)
    marks = landmarks(model, cells.aspect, cells.necks)
    with np.errstate(invalid="ignore"):
        bound = np.nan_to_num(np.abs(marks[:, [dst]] - marks), nan=0.0).max(axis=0)
    h = GREED * np.maximum(line, bound)
    path = cells.graph.astar(src, dst, h, blocked)
    if path is None:
        raise PlanError("no path through the aspect's cells joins the two configurations")
    return path


@dataclass
class _Channel:
    """The boxes of a node path (unwrapped; a part's box empty: it proves nothing) and its
    waypoints: waypoint i lies in the boxes first[i]..last[i] it was made in (none when first >
    last); `proven[i]`: the step i -> i + 1 is a certified segment already (a link, a join);
    `blocks[i]`: what to leave out of the graph if the step from waypoint i fails (the edges or
    parts of the run it crosses: (u, v) an edge, (n, n) a node)."""

    lo: np.ndarray
    hi: np.ndarray
    points: np.ndarray
    first: np.ndarray
    last: np.ndarray
    proven: np.ndarray
    blocks: list[list[tuple[int, int]]]


def _channel(model: RegionModel, cells: AspectCells, nodes: list[int], a: End, b: End) -> _Channel:
    """The channel of a node path from a to b (see _Channel), unwrapped from a.pose. A run of parts
    is crossed by their retractions (`_through_parts`: the graph keeps only parts the mechanism
    proves them for, joined through valid face poses)."""
    period = periods(model)
    centre = [nearest_copy(a.pose, cells.centre[nodes[0]], period)]
    for n in nodes[1:]:
        centre.append(nearest_copy(centre[-1], cells.centre[n], period))
    shift = np.asarray(centre) - cells.centre[nodes]
    inside = ~cells.part[nodes]
    box_lo, box_hi = cells.lo[nodes] + shift, cells.hi[nodes] + shift
    lo = np.where(inside[:, None], box_lo, np.inf)
    hi = np.where(inside[:, None], box_hi, -np.inf)
    pts: list[np.ndarray] = []
    spans: list[tuple[int, int]] = []
    proven: list[bool] = []
    run: list[int] = []  # positions of the parts crossed since the last inside leaf
    run_from = 0  # the waypoint the run was entered at

    def add(p: np.ndarray, first: int, last: int, from_last_proven: bool = False) -> None:
        if pts:
            proven.append(from_last_proven)
        pts.append(p)
        spans.append((first, last))

    def leave_run(p: np.ndarray, first: int, last: int) -> None:
        """Add waypoint p, the exit of the current run of parts: through their retractions."""
        nonlocal run
        chain = _through_parts(cells, [nodes[k] for k in run], box_lo[run], box_hi[run], pts[run_from], p, period)
        for x in chain[1:-1]:
            add(x, run[-1], run[-1] - 1, from_last_proven=True)
        add(p, first, last, from_last_proven=True)
        run = []

    def held(k: int) -> tuple[int, int]:
        return (k, k) if inside[k] else (k, k - 1)

    k_last = len(nodes) - 1
    add(a.pose, *(held(0) if a.link is None else (0, -1)))
    if a.link is not None:
        add(nearest_copy(centre[0], a.link, period), *held(0), from_last_proven=True)
    if not inside[0]:
        run, run_from = [0], len(pts) - 1
    for k, (u, v) in enumerate(itertools.pairwise(nodes)):
        if inside[k]:
            add(centre[k], k, k)
        via = cells.graph.edge(u, v).get("via")
        f = 0.5 * (np.maximum(box_lo[k], box_lo[k + 1]) + np.minimum(box_hi[k], box_hi[k + 1]))  # shared box
        if via is not None:  # two pieces joined by a certified segment (from a centre or a part's K)
            origin, p, q = via
            p, q = (p, q) if origin == u else (q, p)
            p, q = nearest_copy(centre[k], p, period), nearest_copy(centre[k + 1], q, period)
            if inside[k]:
                add(p, k, k)
            else:  # p is the part's corner K: its run of parts ends there
                leave_run(p, k, k - 1)
            add(q, *held(k + 1), from_last_proven=True)
            if not inside[k + 1]:
                run, run_from = [k + 1], len(pts) - 1
        elif inside[k] and inside[k + 1]:
            add(f, k, k + 1)
        elif inside[k]:  # into a run of parts
            add(f, k, k)
            run, run_from = [k + 1], len(pts) - 1
        elif inside[k + 1]:  # out of it
            leave_run(f, k + 1, k + 1)
        else:
            run.append(k + 1)
    if inside[k_last]:
        add(centre[k_last], k_last, k_last)
    end = nearest_copy(centre[k_last], b.pose if b.link is None else b.link, period)
    if run:
        leave_run(end, *held(k_last))
    else:
        add(end, *held(k_last))
    if b.link is not None:
        add(nearest_copy(end, b.pose, period), k_last, k_last - 1, from_last_proven=True)
    first = np.asarray([f for f, _ in spans])
    last = np.asarray([g for _, g in spans])
    pos = np.maximum(first, np.minimum(last, first))  # each waypoint's place in the node path
    blocks = [[(nodes[k], nodes[k]) for k in range(int(pos[i]), int(pos[i + 1]) + 1) if not inside[k]]
              for i in range(len(pts) - 1)]
    return _Channel(lo, hi, np.asarray(pts), first, last, np.asarray(proven, dtype=bool), blocks)


def _through_parts(
    cells: AspectCells, nodes: list[int], lo: np.ndarray, hi: np.ndarray, enter: np.ndarray, leave: np.ndarray,
    period: np.ndarray,
) -> list[np.ndarray]:
    """Waypoints from `enter` (a valid pose in the first part's closed box) to `leave` (one in the
    last's) through a run of parts (graph nodes `nodes`, boxes lo, hi unwrapped, in path order),
    every step proven by the parts' retractions (paving.retraction.retractions, kept on the
    graph): a valid pose of a part slides to its corner K along the proof's axes, valid all the
    way; so enter -> K_1 -> Y_12 -> K_2 -> ... -> leave, Y_k the valid pose on the face the two
    parts share that joined them in the graph."""
    corner = [nearest_copy(0.5 * (lo[k] + hi[k]), cells.point[n], period) for k, n in enumerate(nodes)]
    faces = []
    for k, (m, n) in enumerate(itertools.pairwise(nodes)):
        faces.append(nearest_copy(corner[k], cells.graph.edge(m, n)["face"], period))
    starts, ends = [enter, *faces], [*faces, leave]
    out = [enter]
    for k, n in enumerate(nodes):
        out += _slides(starts[k], corner[k], cells.order[n])[1:]
        out += _slides(ends[k], corner[k], cells.order[n])[::-1][1:]
    return out


def _slides(x: np.ndarray, corner: np.ndarray, order: np.ndarray) -> list[np.ndarray]:
    """x, then x slid to the corner's coordinate along order[0], order[1], order[2] (ends at K)."""
    out = [np.asarray(x, dtype=float)]
    for axis in order:
        nxt = out[-1].copy()
        nxt[axis] = corner[axis]
        out.append(nxt)
    return out


def _covered(ch: _Channel, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Segments from waypoint i[m] to j[m] (i < j) lie in the union of the channel's inside boxes
    between them (first[i] .. last[j]): their parameter intervals cover [0, 1], no gap (exact slab
    arithmetic, compiled: plan_kernels.covered_pairs)."""
    from .plan_kernels import covered_pairs

    if len(i) == 0:
        return np.zeros(0, dtype=bool)
    return covered_pairs(ch.lo, ch.hi, ch.first.astype(np.int64), ch.last.astype(np.int64), ch.points,
                         np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64), GAP)  # fmt: skip


def proven(model: RegionModel, cells: AspectCells, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Segments p0[i] -> p1[i] proven in the aspect's sheet and sign: by bisection with the cell
    enclosures (paving.certify), else by the inside leaves they cross (paving.walk: a segment along
    the boundary band that bisection gives up on may still run through inside leaves only)."""
    ok = certify_segments(model.mechanism, model.modes[cells.sheet], cells.sign, p0, p1)
    rest = np.flatnonzero(~ok)
    if len(rest):
        tree = model.trees[cells.sheet]
        ok[rest] = walk_segments(tree, cells.accept, p0[rest], p1[rest], leaf_finder(model, cells.sheet))
    return ok


def _route(
    model: RegionModel, cells: AspectCells, src: int, dst: int, blocked: set[tuple[int, int]], root: int | None
) -> list[int]:
    """Nodes of a shortest path src -> dst: read from the cached shortest-path tree of `root` (src
    or dst: a branch change's end, the goal of many plans) when given and nothing is blocked,
    else by A*."""
    if root is None or blocked:
        return _astar(model, cells, src, dst, blocked)
    nxt = paths_to(model, cells.aspect, root, cells.necks)
    path = [dst if root == src else src]
    while path[-1] != root:
        if nxt[path[-1]] < 0:
            raise PlanError("no path through the aspect's cells joins the two configurations")
        path.append(int(nxt[path[-1]]))
    return path[::-1] if root == src else path


def path_in_aspect(
    model: RegionModel, cells: AspectCells, a: End, b: End, deadline: float, root: str | None = None,
    straight: bool = True,
) -> np.ndarray:
    """Waypoints (k, dim) from a.pose to b.pose (unwrapped from a.pose), each step proven in
    the aspect's sheet with its det A sign. `root` ("a" or "b"): that end's node is the root of a
    cached shortest-path tree (a branch change's end); `straight`: try the straight segment first
    (False: the caller did). Raises PlanError when no proven path is found."""
    end = nearest_copy(a.pose, b.pose, periods(model))
    if np.array_equal(a.pose, end):
        return a.pose[None].copy()
    if straight and proven(model, cells, a.pose[None], end[None])[0]:
        return np.stack([a.pose, end])
    blocked: set[tuple[int, int]] = set()
    for _ in range(RETRIES):
        if time.monotonic() > deadline:
            raise PlanError("the planning time budget ran out")
        tree = None if root is None else (a.node if root == "a" else b.node)
        ch = _channel(model, cells, _route(model, cells, a.node, b.node, blocked, tree), a, b)
        steps = np.arange(len(ch.points) - 1)
        ok = ch.proven | _covered(ch, steps, steps + 1)
        rest = np.flatnonzero(~ok)
        if len(rest):
            ok[rest] = certify_segments(model.mechanism, model.modes[cells.sheet], cells.sign,
                                        ch.points[rest], ch.points[rest + 1])
        if ok.all():
            return _taut(ch, ok)
        new = {n for i in np.flatnonzero(~ok) for n in ch.blocks[i]}
        if not new - blocked:
            raise PlanError("a step between two of the aspect's cells could not be proven")
        blocked |= new
    raise PlanError("no proven crossing of the aspect's connected cells was found")


def _taut(ch: _Channel, step_ok: np.ndarray) -> np.ndarray:
    """The waypoints pulled taut: from each kept one, the farthest (within a window that doubles
    while its last candidate is reached, up to SPAN) whose segment the channel covers, else the
    next (its step is proven: `step_ok`)."""
    if not step_ok.all():
        raise PlanError("internal: a step of the channel is not proven")
    last = len(ch.points) - 1
    keep, i, width = [0], 0, WINDOW
    while i < last:
        top = min(last, i + width)
        cand = np.arange(i + 2, top + 1)
        ok = _covered(ch, np.full(len(cand), i), cand)
        best = int(cand[ok].max()) if ok.any() else i + 1
        if best == top < last and width < SPAN:
            width *= 2
            continue
        keep.append(best)
        i, width = best, max(WINDOW, width // 2)
    return _distinct(ch.points[keep])


def _distinct(pts: np.ndarray) -> np.ndarray:
    """The waypoints without those within rounding (GAP) of the previous one kept (a zero-length
    slide of a retraction, a link that ends where it starts); the last one is always kept."""
    keep = [0]
    for i in range(1, len(pts)):
        if not np.all(np.abs(pts[i] - pts[keep[-1]]) <= GAP * (1.0 + np.abs(pts[i]))):
            keep.append(i)
        elif i == len(pts) - 1 and len(keep) > 1:
            keep[-1] = i
    if len(pts) > 1 and keep[-1] != len(pts) - 1:
        keep.append(len(pts) - 1)
    return pts[keep]
