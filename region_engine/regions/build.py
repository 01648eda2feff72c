"""Building a region model: mechanism -> one tree per working mode -> aspects ->
transitions -> aspect graph -> R_j and N-regions -> the immutable `RegionModel`."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import networkx as nx
import numpy as np

from ..mechanisms.mechanism import Mechanism, WorkingMode
from ..paving.labels import label_cells
from ..paving.tree import CellTree, build_tree
from .aspects import Aspect, order_key, sheet_components
from .graph import aspect_graph
from .model import NRegion, RegionModel
from .pictures import model_geometry
from .refine import refined_transitions
from .transitions import find_transitions
from .volumes import compute_volumes

__all__ = ["DEFAULT_DEPTH", "assemble", "build_model", "build_sheets"]

DEFAULT_DEPTH = 11  # smallest cell = 1/2048 of the workspace box's sides
REFINE_DIMS = {2: True, 3: False}  # local refinement of joins below the deepest cells, by dimension


def assemble(
    mech: Mechanism,
    depth: int,
    trees: list[CellTree],
    stats: dict[str, Any] | None = None,
    refine: bool | None = None,
) -> RegionModel:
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
    # some same-sign aspects not joined yet: look below the deepest cells (in the plane only; in
    # 3-D a cluster of finest cells costs too much and the tree's transition cells must do)
    refine = REFINE_DIMS.get(mech.dim, False) if refine is None else refine
    if refine and any(len(set(joined[sign == s])) > 1 for s in (1, -1)):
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
        geometry_fn=model_geometry,
        volumes_fn=compute_volumes,
    )


def build_sheets(mech: Mechanism, depth: int, progress: Callable[[float, int], None] | None = None) -> list[CellTree]:
    """One tree per working mode; `progress(fraction, cells evaluated)` over all of them."""
    lo, hi = mech.workspace_box()
    k = len(mech.modes)
    done = [0]

    def classifier(mode: WorkingMode):
        return lambda a, b: label_cells(mech.enclose(a, b, mode))

    periodic = tuple(getattr(mech, "periodic", ()))

    def sheet_progress(s: int) -> Callable[[float, int], None] | None:
        if progress is None:
            return None
        return lambda f, cells: progress((s + f) / k, done[0] + cells)

    trees = []
    for s, mode in enumerate(mech.modes):
        trees.append(build_tree(classifier(mode), lo, hi, depth, periodic, sheet_progress(s)))
        done[0] += trees[-1].evaluations
    return trees


def build_model(
    mech: Mechanism, depth: int = DEFAULT_DEPTH, progress: Callable[[float, int], None] | None = None
) -> RegionModel:
    """Build the whole region model; stats record build time and cell counts.

    `progress(fraction, cells evaluated)` follows the trees, the bulk of the work (may raise to stop)."""
    t0 = time.perf_counter()
    trees = build_sheets(mech, depth, progress)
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
