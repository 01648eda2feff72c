"""The aspect graph: aspects as nodes, verified transitions as edges.

Two aspects of the same det A sign are joined when one leg can change branch between
them through a serial singularity without meeting a parallel one; the components of
this graph are the regions of reachable configurations R_j (Chablat & Wenger, sec. 4).
"""

from __future__ import annotations

import networkx as nx

from .transitions import Transition

__all__ = ["aspect_graph"]


def aspect_graph(n_aspects: int, transitions: list[Transition] | tuple[Transition, ...]) -> nx.Graph:
    """Aspects as nodes, one edge per transition (labelled with its leg); components = R_j."""
    g = nx.Graph()
    g.add_nodes_from(range(n_aspects))
    g.add_edges_from((t.a, t.b, {"leg": t.leg}) for t in transitions)
    return g
