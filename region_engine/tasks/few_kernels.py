"""The compiled kernels of the few-point path (numba): table reads of point location
(`lookup.locate_lists`), the layered shortest path over aspect-graph distances and the R_j
of a task (`point_to_point`). Each is the plain loop of the step it replaces, on arrays;
tests/test_fast_paths.py compares them with the vectorised code. Imported on first use.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import kernel

MASK_REGIONS = 62  # N-regions up to which few_task gives each point's as the bits of one int64


@kernel
def read_table(
    q: np.ndarray,
    valid: np.ndarray,
    det: np.ndarray,
    joints: np.ndarray,
    tol: float,
    box: np.ndarray,
    n: int,
    cells: np.ndarray,
    blocks: np.ndarray,
    certified: np.ndarray,
    side: int,
    shift: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """(usable, det sign, aspect the table certifies or -1) per point and mode, and how many
    usable configurations it does not certify; joints of the unusable configurations set to
    NaN. `box`: (3, dim) low corner, high corner, width."""
    k, w = valid.shape
    dim = q.shape[1]
    no_leaf, fine, block = certified.shape[0] // 3 - 1, (1 << shift) - 1, 1 << shift
    ok, sign, aspect = np.empty((k, w), dtype=np.bool_), np.zeros((k, w), dtype=np.int8), np.full((k, w), -1)
    for i in range(k):
        for s in range(w):
            ok[i, s] = valid[i, s] and abs(det[i, s]) > tol  # NaN compares False
            if ok[i, s]:
                sign[i, s] = 1 if det[i, s] > 0 else -1
            else:
                joints[i, s, :] = math.nan
        inside = True
        for a in range(dim):
            inside = inside and box[0, a] <= q[i, a] <= box[1, a]
        if not inside:
            continue
        flat_c = flat_f = 0  # the cell of tree.cell_index: raster cell, deepest cell within its block
        for a in range(dim):
            index = min(max(math.floor((q[i, a] - box[0, a]) / box[2, a] * n), 0), n - 1)
            flat_c, flat_f = flat_c * side + (index >> shift), flat_f * block + (index & fine)
        for s in range(w):
            leaf = cells[s * side**dim + flat_c]
            if leaf < 0:  # finer than the raster: the deepest cell in its block
                leaf = blocks[(-2 - leaf) * block**dim + flat_f]
            aspect[i, s] = certified[(leaf if leaf >= 0 else no_leaf) * 3 + sign[i, s] + 1]
    todo = 0
    for i in range(k):
        for s in range(w):
            todo += ok[i, s] and aspect[i, s] < 0
    return ok, sign, aspect, todo


@kernel
def shortest_path(dist: np.ndarray, layer: np.ndarray) -> tuple[float, np.ndarray]:
    """One R_j: `layer` (p, W) the aspect of each candidate (-1: none); the least total
    distance and the column chosen per point.

    Only the finite partial costs are carried: an infinite term never beats the running best
    (strict <, first index wins), so every sum and every tie is that of the full min-plus
    product over all columns; a column without a finite cost keeps back-pointer 0, as there."""
    p, w = layer.shape
    cost, live = np.full(w, np.inf), layer[0] >= 0
    cost[live] = 0.0
    back = np.zeros((max(p - 1, 0), w), dtype=np.int64)
    for i in range(1, p):
        new_cost, new_live = np.full(w, np.inf), np.zeros(w, dtype=np.bool_)
        for col in range(w):
            b = layer[i, col]
            if b < 0:
                continue
            best, arg = np.inf, 0
            for j in range(w):
                if live[j]:
                    total = cost[j] + dist[layer[i - 1, j], b]
                    if total < best:
                        best, arg = total, j
            back[i - 1, col] = arg
            if best < np.inf:
                new_cost[col], new_live[col] = best, True
        cost, live = new_cost, new_live
    end, least = 0, np.inf
    for j in range(w):  # the first minimum
        if live[j] and (least == np.inf or cost[j] < least):
            end, least = j, cost[j]
    choice = np.empty(p, dtype=np.int64)
    choice[p - 1] = end
    for i in range(p - 2, -1, -1):
        end = back[i, end]
        choice[i] = end
    return least, choice


@kernel
def few_task(
    aspect: np.ndarray, region_of: np.ndarray, n_regions: int, dist: np.ndarray
) -> tuple[np.ndarray, int, float, np.ndarray, int, np.ndarray]:
    """A few-point task's regions and path: (R_j per candidate (-1: none), the R_j of the
    fewest branch changes (ties: the first; -1 when none holds every point), their number,
    the column chosen per point, the longest prefix some R_j holds, the R_j of each point as
    bits (bit g: R_j g holds a candidate; only when there are at most MASK_REGIONS, else 0))."""
    k, w = aspect.shape
    reg = np.full((k, w), -1, dtype=np.int64)
    has = np.zeros((n_regions, k), dtype=np.bool_)
    mask = np.zeros(k, dtype=np.int64)
    for i in range(k):
        for s in range(w):
            if aspect[i, s] >= 0 and region_of[aspect[i, s]] >= 0:
                reg[i, s] = region_of[aspect[i, s]]
                has[reg[i, s], i] = True
                if n_regions <= MASK_REGIONS:
                    mask[i] |= np.int64(1) << reg[i, s]
    best, least, choice, prefix = -1, np.inf, np.zeros(k, dtype=np.int64), 0
    for g in range(n_regions):
        missing = k
        for i in range(k):
            if not has[g, i]:
                missing = i
                break
        prefix = max(prefix, missing)
        if missing < k:
            continue
        cost, path = shortest_path(dist, np.where(reg == g, aspect, -1))
        if best < 0 or cost < least:
            best, least, choice = g, cost, path
    return reg, best, least, choice, prefix, mask
