"""The region model: built once from a mechanism and a resolution, then read-only.

It holds one cell tree per working mode (sheet), the aspects (components of inside
cells), the verified transitions, the aspect graph and its components, the R_j, whose
projections are the N-connected regions. Shared read-only by every request; the
region geometry (shapely) is computed lazily by a function the builder passes in, so
this module does not depend on geometry (geometry depends on it).
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np

from ..mechanisms.mechanism import Mechanism, WorkingMode
from ..paving.labels import is_connected
from ..paving.tree import CellTree
from .aspects import Aspect
from .graph import aspect_graph
from .kept_necks import NeckBoxes
from .transitions import Transition

__all__ = ["NRegion", "RegionModel"]


@dataclass(frozen=True)
class NRegion:
    """An N-connected region: the projection of one R_j (a component of the aspect graph)."""

    id: str
    sign: int
    aspects: tuple[int, ...]
    area_inner: float


def connected_aspect_array(tree: CellTree) -> np.ndarray:
    """A sheet's empty `RegionModel.part_of` entry: (leaves, 2) of -1 when its tree has connected
    leaves, else (0, 2) (most trees have none: no memory for them)."""
    rows = len(tree.label) if is_connected(tree.label).any() else 0
    return np.full((rows, 2), -1, dtype=np.int64)


@dataclass(frozen=True, eq=False)
class RegionModel:
    mechanism: Mechanism
    depth: int
    modes: tuple[WorkingMode, ...]
    trees: tuple[CellTree, ...]
    aspect_of: tuple[np.ndarray, ...]  # per sheet: inside leaf -> aspect index, -1 if none
    aspects: tuple[Aspect, ...]
    transitions: tuple[Transition, ...]
    regions: tuple[NRegion, ...]
    stats: dict[str, Any] = field(default_factory=dict)
    # per sheet: connected leaf -> aspect of its + part (column 0) and - part (1), -1 if none;
    # (leaves, 2) when the tree has connected leaves, else (0, 2) (connected_aspect_array)
    part_of: tuple[np.ndarray, ...] = ()
    # per sheet: the inside children of the neck proofs that joined its aspects and their links
    # (kept_necks.py); () when the build kept none (the plane, where plans prove their necks
    # again: tasks/plan_cells.py `_through_necks`)
    neck_boxes: tuple[NeckBoxes, ...] = ()
    precomputed_geometry: Any = field(default=None, repr=False)
    # geometry_fn(model) or geometry_fn(model, progress): see compute_geometry
    geometry_fn: Callable[..., Any] | None = field(default=None, repr=False, compare=False)
    precomputed_volumes: dict[str, Any] | None = field(default=None, repr=False)
    # volumes_fn(model) or volumes_fn(model, progress): see compute_volumes
    volumes_fn: Callable[..., dict[str, Any]] | None = field(default=None, repr=False, compare=False)
    graph: nx.Graph = field(init=False, repr=False)
    distance: np.ndarray = field(init=False, repr=False)
    region_of: np.ndarray = field(init=False, repr=False)
    _paths: dict[int, dict[int, list[int]]] = field(init=False, repr=False)
    _edges: dict[tuple[int, int], Transition] = field(init=False, repr=False)
    _geometry: list[Any] = field(init=False, repr=False)
    _volumes: list[dict[str, Any]] = field(init=False, repr=False)
    _lock: threading.Lock = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.part_of:
            object.__setattr__(self, "part_of", tuple(connected_aspect_array(t) for t in self.trees))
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
        object.__setattr__(self, "_volumes", [self.precomputed_volumes] if self.precomputed_volumes else [])
        object.__setattr__(self, "_lock", threading.Lock())

    @property
    def geometry(self) -> Any:
        """Shapes of the workspace, aspects and N-regions (a `RegionGeometry`); computed
        once, on first use, by the function the builder passed in (`geometry_fn`)."""
        return self.compute_geometry()

    def compute_geometry(self, progress: Callable[[float], None] | None = None) -> Any:
        """`geometry`, computed now if not yet; `progress(fraction 0..1)` is passed to the
        builder's `geometry_fn` (two thirds of a planar build: a build's progress moves within it)."""
        return self._computed(self._geometry, self.geometry_fn, "geometry", progress)

    @property
    def volumes(self) -> dict[str, Any]:
        """Volumes (inner, estimate, outer) of the aspects, N-regions and the workspace, in
        units^dim; computed once, on first use, by the builder's `volumes_fn`."""
        return self.compute_volumes()

    def compute_volumes(self, progress: Callable[[float], None] | None = None) -> dict[str, Any]:
        """`volumes`, computed now if not yet; `progress(fraction 0..1)` is passed to the
        builder's `volumes_fn` (a long part of a 3-D build: a build's progress moves within it)."""
        return self._computed(self._volumes, self.volumes_fn, "volumes", progress)

    def _computed(
        self, store: list[Any], fn: Callable[..., Any] | None, name: str, progress: Callable[[float], None] | None
    ) -> Any:
        """The value kept in `store`, computed once by the builder's `fn(self[, progress])`."""
        with self._lock:
            if not store:
                if fn is None:
                    raise ValueError(f"this model was built without a {name} function")
                t0 = time.perf_counter()
                store.append(fn(self) if progress is None else fn(self, progress))
                self.stats[f"{name}_seconds"] = time.perf_counter() - t0
            return store[0]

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
