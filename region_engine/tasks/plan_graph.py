"""An aspect's cell graph as compressed sparse rows (scipy), for motion plans.

networkx held ~500 bytes per edge (dicts of dicts of dicts): a 3-RRR aspect at depth 7, about a
million edges, took ~0.5 GB and most of a first plan's 37 s. Here an edge costs two int32 indices
and two float64 weights (both directions), ~24 bytes; the few edges with more than a weight (a
certified segment `via` between pieces) keep it in a dict, and the `face` two parts share in
sorted arrays. The
searches are scipy's (components, Dijkstra) and one A* over the rows (compiled, plan_kernels.py; in
Python where edges are blocked, a retry's rare case).
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np


@dataclass(frozen=True, eq=False)
class CellGraph:
    """Undirected, nodes 0..n-1; row u of (indptr, indices, weight) holds u's edges."""

    n: int
    indptr: np.ndarray
    indices: np.ndarray
    weight: np.ndarray
    extra: dict[tuple[int, int], dict[str, Any]] = field(default_factory=dict)  # (min, max) -> attributes
    face_key: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # ascending u * n + v, u < v
    face_pose: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # the face of edge face_key[i]

    @classmethod
    def build(cls, n: int, u: np.ndarray, v: np.ndarray, w: np.ndarray, extra: dict | None = None) -> CellGraph:
        """From edges (u[i], v[i]) of weight w[i], each pair once (no self-loops)."""
        u, v = np.asarray(u, dtype=np.int64), np.asarray(v, dtype=np.int64)
        rows, cols = np.concatenate([u, v]), np.concatenate([v, u])
        wts = np.concatenate([np.asarray(w, float)] * 2)
        order = np.lexsort((cols, rows))
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
        return cls(n, indptr, cols[order].astype(np.int32), wts[order], dict(extra or {}))

    def edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(u, v, w) of each edge once, u < v."""
        rows = np.repeat(np.arange(self.n), np.diff(self.indptr))
        keep = rows < self.indices
        return rows[keep], self.indices[keep].astype(np.int64), self.weight[keep]

    def with_edges(self, n: int, u: Any, v: Any, w: Any, extra: dict | None = None) -> CellGraph:
        """This graph grown to n nodes with the edges (u, v, w) added (pairs not yet in it)."""
        a, b, c = self.edges()
        more = {**self.extra, **(extra or {})}
        grown = CellGraph.build(n, np.concatenate([a, np.asarray(u, np.int64)]), np.concatenate(
            [b, np.asarray(v, np.int64)]), np.concatenate([c, np.asarray(w, float)]), more)  # fmt: skip
        key = (self.face_key // self.n) * n + self.face_key % self.n  # the same edges, n nodes now
        return replace(grown, face_key=key, face_pose=self.face_pose)

    def csr(self) -> Any:
        from scipy.sparse import csr_matrix

        return csr_matrix((self.weight, self.indices, self.indptr), shape=(self.n, self.n))

    def components(self) -> tuple[int, np.ndarray]:
        """(count, label per node) of the connected components."""
        from scipy.sparse.csgraph import connected_components

        return connected_components(self.csr(), directed=False)

    def edge(self, u: int, v: int) -> dict[str, Any]:
        """The attributes beyond the weight of edge (u, v) ({} for most): `via`, `face`."""
        a, b = min(u, v), max(u, v)
        out = self.extra.get((a, b), {})
        if len(self.face_key):
            key = a * self.n + b
            i = int(np.searchsorted(self.face_key, key))
            if i < len(self.face_key) and self.face_key[i] == key:
                out = {**out, "face": self.face_pose[i]}
        return out

    def number_of_nodes(self) -> int:
        return self.n

    def number_of_edges(self) -> int:
        return len(self.indices) // 2

    def astar(self, src: int, dst: int, h: np.ndarray, blocked: set[tuple[int, int]]) -> list[int] | None:
        """Nodes of a path src -> dst found by A* with heuristic h (per node), None if there is
        none; `blocked`: edges (u, v), u < v, and nodes (n, n) left out. Returns at the first pop
        of dst, as networkx's astar_path does."""
        if (src, src) in blocked or (dst, dst) in blocked:
            return None
        if not blocked:
            from .plan_kernels import astar_rows

            got = astar_rows(self.indptr, self.indices, self.weight, int(src), int(dst), np.asarray(h, dtype=float))
            return got.tolist() if len(got) else None
        return self.astar_python(src, dst, h, blocked)

    def astar_python(self, src: int, dst: int, h: Any, blocked: set[tuple[int, int]]) -> list[int] | None:
        """`astar` in Python: any `blocked`, and the compiled one's reference (tests/test_plan_edges.py)."""
        h = h.tolist() if isinstance(h, np.ndarray) else h
        indptr, indices, weight = self.indptr, self.indices, self.weight
        best = {src: 0.0}
        parent: dict[int, int] = {}
        done = set()
        heap = [(float(h[src]), 0.0, src)]
        while heap:
            _, g, u = heapq.heappop(heap)
            if u == dst:
                path = [u]
                while path[-1] != src:
                    path.append(parent[path[-1]])
                return path[::-1]
            if u in done:
                continue
            done.add(u)
            lo, hi = indptr[u], indptr[u + 1]
            for v, w in zip(indices[lo:hi].tolist(), weight[lo:hi].tolist(), strict=True):
                if v in done or (blocked and ((min(u, v), max(u, v)) in blocked or (v, v) in blocked)):
                    continue
                cost = g + w
                if cost < best.get(v, np.inf):
                    best[v] = cost
                    parent[v] = u
                    heapq.heappush(heap, (cost + float(h[v]), cost, v))
        return None
