"""A design's global indices from its region model (the paper's use of the regions).

    workspace_area   area (volume for a 3-DOF mechanism) of the workspace
    n_connectivity   area of the largest N-region / workspace area (1: N-connected)
    t_connectivity   area of the largest T-region (aspect) / workspace area (1: T-connected)

Two measures, chosen by `area`:
- "estimate" (planar mechanisms, the default there): the geometry's best estimate
  (`regions.geometry`: inside cells plus the sub-cells of boundary cells whose centre is
  exactly valid), the honest figure; it costs about as much as the build again.
- "inner" (any dimension, the default for 3-DOF): the certified inner measure, the union
  of inside cells, with unions across working modes taken exactly on the dyadic cells (a
  leaf whose ancestor is in the union adds nothing). A lower bound of every area, so both
  ratios carry the bias of the boundary band; it shrinks with the depth.
An N-region is a projection: its aspects in different working modes overlap in the
workspace, so its area is the area of their union, not their sum.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..regions.model import RegionModel

__all__ = ["AREAS", "design_indices", "union_volume"]

AREAS = ("estimate", "inner")


def union_volume(model: RegionModel, members: list[tuple[int, np.ndarray]]) -> float:
    """Volume of the union of leaves (sheet, leaf ids) over all sheets (they share one box)."""
    tree0 = model.trees[0]
    bits = tree0.depth + 1
    by_level: dict[int, list[np.ndarray]] = {}
    for s, ids in members:
        tree = model.trees[s]
        for lev in np.unique(tree.level[ids]):
            sel = ids[tree.level[ids] == lev]
            by_level.setdefault(int(lev), []).append(tree.index[sel].astype(np.int64))
    keys = {lev: np.unique(_keys(np.concatenate(v), bits)) for lev, v in by_level.items()}
    cells = {lev: np.unique(np.concatenate(v), axis=0) for lev, v in by_level.items()}
    total = 0.0
    for lev, idx in cells.items():
        covered = np.zeros(len(idx), dtype=bool)
        for up in (u for u in keys if u < lev):  # an ancestor in the union covers the cell
            covered |= np.isin(_keys(idx >> (lev - up), bits), keys[up])
        total += float((~covered).sum() * np.prod(tree0.cell_size(lev)))
    return total


def _keys(index: np.ndarray, bits: int) -> np.ndarray:
    key = np.zeros(len(index), dtype=np.int64)
    for d in range(index.shape[1]):
        key = (key << bits) | index[:, d]
    return key


def _inner(model: RegionModel) -> tuple[float, list[float], list[float]]:
    def leaves(aspects: list[int]) -> list[tuple[int, np.ndarray]]:
        out = []
        for s, asp in enumerate(model.aspect_of):
            ids = np.flatnonzero(np.isin(asp, aspects))
            if len(ids):
                out.append((s, ids))
        return out

    workspace = union_volume(model, leaves(list(range(len(model.aspects)))))
    regions = [union_volume(model, leaves(list(r.aspects))) for r in model.regions]
    return workspace, regions, [a.area_inner for a in model.aspects]


def _estimate(model: RegionModel) -> tuple[float, list[float], list[float]]:
    if model.mechanism.dim != 2:
        raise ValueError(f"area 'estimate' needs a planar workspace (this one has dimension {model.mechanism.dim})")
    g = model.geometry
    return g.workspace.estimate.area, [r.estimate.area for r in g.regions], [a.estimate.area for a in g.aspects]


def design_indices(model: RegionModel, area: str | None = None) -> dict[str, Any]:
    """The row fields of one built design (plain numbers)."""
    area = area or ("estimate" if model.mechanism.dim == 2 else "inner")
    workspace, regions, aspects = (_estimate if area == "estimate" else _inner)(model)
    ratio = (lambda xs: max(xs) / workspace if xs else 0.0) if workspace > 0 else (lambda xs: None)
    return {
        "aspects": len(model.aspects),
        "n_regions": len(model.regions),
        "workspace_area": float(workspace),
        "n_connectivity": ratio(regions),
        "t_connectivity": ratio(aspects),
    }
