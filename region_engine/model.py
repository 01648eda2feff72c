"""The region model: built once from a mechanism and a resolution, then read-only.

Data flow: mechanism -> one cell tree per working mode (sheet) -> aspects (components
of inside cells) -> transitions across serial singularities -> aspect graph -> its
components, the R_j, whose projections are the N-connected regions.
"""

from __future__ import annotations

import itertools
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np

from .aspects import Aspect, order_key, sheet_components
from .geometry import RegionGeometry, compute_geometry
from .labels import label_cells
from .mechanism import Mechanism, WorkingMode
from .refine import refined_transitions
from .transitions import Transition, find_transitions
from .tree import CellTree, build_tree

DEFAULT_DEPTH = 11  # smallest cell = 1/2048 of the workspace box's sides


def aspect_graph(n_aspects: int, transitions: list[Transition] | tuple[Transition, ...]) -> nx.Graph:
    """Aspects as nodes, one edge per transition (labelled with its leg); components = R_j."""
    g = nx.Graph()
    g.add_nodes_from(range(n_aspects))
    g.add_edges_from((t.a, t.b, {"leg": t.leg}) for t in transitions)
    return g


@dataclass(frozen=True)
class NRegion:
    """An N-connected region: the projection of one R_j (a component of the aspect graph)."""

    id: str
    sign: int
    aspects: tuple[int, ...]
    area_inner: float


@dataclass(frozen=True, eq=False)
class RegionModel:
    mechanism: Mechanism
    depth: int
    modes: tuple[WorkingMode, ...]
    trees: tuple[CellTree, ...]
    aspect_of: tuple[np.ndarray, ...]  # per sheet: leaf -> aspect index, -1 if none
    aspects: tuple[Aspect, ...]
    transitions: tuple[Transition, ...]
    regions: tuple[NRegion, ...]
    stats: dict[str, Any] = field(default_factory=dict)
    precomputed_geometry: RegionGeometry | None = field(default=None, repr=False)
    graph: nx.Graph = field(init=False, repr=False)
    distance: np.ndarray = field(init=False, repr=False)
    region_of: np.ndarray = field(init=False, repr=False)
    _paths: dict[int, dict[int, list[int]]] = field(init=False, repr=False)
    _edges: dict[tuple[int, int], Transition] = field(init=False, repr=False)
    _geometry: list[RegionGeometry] = field(init=False, repr=False)
    _lock: threading.Lock = field(init=False, repr=False)

    def __post_init__(self) -> None:
        g = aspect_graph(len(self.aspects), self.transitions)
        k = len(self.aspects)
        dist = np.full((k, k), np.inf)
        paths = dict(nx.all_pairs_shortest_path(g))
        for a, row in paths.items():
            for b, p in row.items():
                dist[a, b] = len(p) - 1
        dist.setflags(write=False)
        region_of = np.full(k, -1, dtype=np.int64)
        for r, reg in enumerate(self.regions):
            region_of[list(reg.aspects)] = r
        region_of.setflags(write=False)
        object.__setattr__(self, "graph", nx.freeze(g))
        object.__setattr__(self, "distance", dist)
        object.__setattr__(self, "region_of", region_of)
        object.__setattr__(self, "_paths", paths)
        object.__setattr__(self, "_edges", {(t.a, t.b): t for t in self.transitions})
        object.__setattr__(self, "_geometry", [self.precomputed_geometry] if self.precomputed_geometry else [])
        object.__setattr__(self, "_lock", threading.Lock())

    @property
    def geometry(self) -> RegionGeometry:
        """Shapes of the workspace, aspects and N-regions; computed once, on first use."""
        with self._lock:
            if not self._geometry:
                t0 = time.perf_counter()
                self._geometry.append(compute_geometry(self))
                self.stats["geometry_seconds"] = time.perf_counter() - t0
            return self._geometry[0]

    @property
    def has_geometry(self) -> bool:
        return bool(self._geometry)

    @property
    def box(self) -> tuple[np.ndarray, np.ndarray]:
        return self.trees[0].box_lo, self.trees[0].box_hi

    def aspect_index(self, aspect_id: str) -> int:
        return next(i for i, a in enumerate(self.aspects) if a.id == aspect_id)

    def crossings(self, a: int, b: int) -> list[Transition]:
        """The transitions along one shortest aspect-graph path from aspect a to aspect b,
        each oriented so that its `a` is the aspect left."""
        path = self._paths[a][b]
        out = []
        for u, v in itertools.pairwise(path):
            t = self._edges[(min(u, v), max(u, v))]
            out.append(t if t.a == u else Transition(u, v, t.leg, t.point, t.joints))
        return out


def assemble(mech: Mechanism, depth: int, trees: list[CellTree], stats: dict[str, Any] | None = None) -> RegionModel:
    """Aspects, transitions and regions from the sheets' trees."""
    modes = mech.modes
    found = []  # (key, sheet, sign, leaf ids)
    for s, tree in enumerate(trees):
        for sign, ids in sheet_components(mech, modes[s], tree):
            area = float(tree.volume(ids).sum())
            first = int(min(ids))
            found.append((order_key(sign, s, area, first), s, sign, ids, area))
    found.sort(key=lambda f: f[0])
    aspect_of = [np.full(len(t.label), -1, dtype=np.int64) for t in trees]
    for i, (_, s, _, ids, _) in enumerate(found):
        aspect_of[s][ids] = i
    transitions = find_transitions(mech, trees, modes, aspect_of)
    g = aspect_graph(len(found), transitions)
    sign = np.asarray([f[2] for f in found])
    joined = np.empty(len(found), dtype=np.int64)
    for c, comp in enumerate(nx.connected_components(g)):
        joined[list(comp)] = c
    if any(len(set(joined[sign == s])) > 1 for s in (1, -1)):  # some same-sign aspects not joined yet
        have = {(t.a, t.b) for t in transitions}
        extra = [t for t in refined_transitions(mech, trees, modes, aspect_of, sign, joined) if (t.a, t.b) not in have]
        transitions = sorted([*transitions, *extra], key=lambda t: (t.a, t.b))
        g = aspect_graph(len(found), transitions)
    comps = []
    for comp in nx.connected_components(g):
        members = tuple(sorted(comp))
        sign = found[members[0]][2]
        area = sum(found[i][4] for i in members)
        comps.append(((0 if sign > 0 else 1, -round(area, 9), members[0]), members, sign, area))
    comps.sort(key=lambda c: c[0])
    region_name = {}
    regions = []
    for r, (_, members, sign, area) in enumerate(comps):
        regions.append(NRegion(id=f"N{r + 1}", sign=sign, aspects=members, area_inner=area))
        for i in members:
            region_name[i] = f"N{r + 1}"
    aspects = tuple(
        Aspect(id=f"T{i + 1}", mode=modes[s], sign=sign, sheet=s, area_inner=area, region=region_name[i])
        for i, (_, s, sign, _, area) in enumerate(found)
    )
    for a in aspect_of:
        a.setflags(write=False)
    return RegionModel(
        mechanism=mech,
        depth=depth,
        modes=modes,
        trees=tuple(trees),
        aspect_of=tuple(aspect_of),
        aspects=aspects,
        transitions=tuple(transitions),
        regions=tuple(regions),
        stats=stats or {},
    )


def build_sheets(mech: Mechanism, depth: int) -> list[CellTree]:
    lo, hi = mech.workspace_box()

    def classifier(mode: WorkingMode):
        return lambda a, b: label_cells(mech.enclose(a, b, mode))

    return [build_tree(classifier(mode), lo, hi, depth) for mode in mech.modes]


def build_model(mech: Mechanism, depth: int = DEFAULT_DEPTH) -> RegionModel:
    """Build the whole region model; stats record build time and cell counts."""
    t0 = time.perf_counter()
    trees = build_sheets(mech, depth)
    t1 = time.perf_counter()
    stats = {
        "depth": depth,
        "cells_evaluated": int(sum(t.evaluations for t in trees)),
        "leaves": int(sum(len(t.label) for t in trees)),
        "tree_seconds": t1 - t0,
    }
    model = assemble(mech, depth, trees, stats)
    stats["build_seconds"] = time.perf_counter() - t0
    return model
