"""Point-to-point tasks (paper, section 3): feasible iff one R_j holds a configuration
of every point; witnesses chosen so the total number of branch changes is minimal.

The cost between consecutive configurations is the aspect-graph distance (number of
serial singularities crossed), so the choice is a shortest path through the layered
graph of candidate configurations: dynamic programming along the sequence, each step a
vectorised min-plus product over the working modes (compiled for small tasks).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from ..errors import QueryError
from ..mechanisms.mechanism import mode_name, sign_name
from ..regions.model import RegionModel
from .curves import as_points
from .locate import Location, locate, match_start, regions_of_aspects
from .lookup import Table, locate_lists, table
from .plan import SECONDS as PLAN_SECONDS
from .plan import plan_limits, plan_point_to_point, with_plan
from .warm import warmed

MAX_POINTS = 10_000
SMALL_DP = 4096  # layers x points x modes^2 up to which the compiled DP is used
SMALL_TASK = 16  # points up to which a warm model answers by the compiled kernels (numpy's per-call cost dominates)


def check_points(points: Any, dim: int, field: str = "points", max_points: int = MAX_POINTS) -> np.ndarray:
    if isinstance(points, list | tuple) and points and not isinstance(points[0], list | tuple | np.ndarray):
        raise QueryError(field, f"must be a list of points with {dim} coordinates each")
    return as_points(points, field, dim, at_most=max_points)


def _layered_shortest_path(dist: np.ndarray, asp: np.ndarray, compiled: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """asp: (R, p, W) aspect per candidate, one layer stack per R_j (-1: none).

    Returns (cost per R_j, chosen column per R_j and point): dynamic programming along the
    sequence, each step a min-plus product over the working modes, for all R_j at once.
    `compiled`: small cases by the compiled kernel (false until the model is warm, so that
    a request never waits for numba).
    """
    n_r, p, w = asp.shape
    if compiled and n_r * p * w * w <= SMALL_DP:
        return _layered_shortest_path_small(dist, asp)
    valid = asp >= 0
    safe = np.maximum(asp, 0)
    d = np.where(valid[:, 0], 0.0, np.inf)  # (R, W)
    step = dist[safe[:, :-1, :, None], safe[:, 1:, None, :]]  # (R, p-1, W, W)
    step = np.where(valid[:, :-1, :, None] & valid[:, 1:, None, :], step, np.inf)
    back = np.zeros((n_r, max(p - 1, 0), w), dtype=np.int64)
    rows = np.arange(n_r)[:, None]
    cols = np.arange(w)[None, :]
    for i in range(p - 1):
        total = d[:, :, None] + step[:, i]
        back[:, i] = np.argmin(total, axis=1)
        d = total[rows, back[:, i], cols]
    end = np.argmin(d, axis=1)
    cost = d[np.arange(n_r), end]
    choice = np.empty((n_r, p), dtype=np.int64)
    choice[:, -1] = end
    for i in range(p - 2, -1, -1):
        choice[:, i] = back[np.arange(n_r), i, choice[:, i + 1]]
    return cost, choice


def _layered_shortest_path_small(dist: np.ndarray, asp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same dynamic programming compiled, for the small tasks where numpy's per-call
    overhead dominates: the same float sums, ties broken the same way (first index wins)."""
    n_r, p, _ = asp.shape
    costs, choices = np.empty(n_r), np.empty((n_r, p), dtype=np.int64)
    dist, asp = np.ascontiguousarray(dist, dtype=float), np.ascontiguousarray(asp, dtype=np.int64)
    from .few_kernels import shortest_path  # numba, loaded on first use

    for r in range(n_r):
        costs[r], choices[r] = shortest_path(dist, asp[r])
    return costs, choices


def _witnesses(model: RegionModel, loc: Location, pts: np.ndarray, choice: np.ndarray) -> list[dict[str, Any]]:
    """One witness per point, configuration `choice[i]` (arrays read as lists once: per-element
    numpy indexing costs more than the answer for small tasks)."""
    rows = np.arange(len(pts))
    cols = np.asarray(choice, dtype=np.int64)
    points, joints = pts.tolist(), loc.joints[rows, cols].tolist()
    aspects, signs = loc.aspect[rows, cols].tolist(), loc.det_sign[rows, cols].tolist()
    certified = loc.certified[rows, cols].tolist()
    modes = [mode_name(m) for m in model.modes]
    return [
        {
            "point": points[i],
            "joints": joints[i],
            "working_mode": modes[s],
            "det_a_sign": sign_name(signs[i]),
            "aspect": model.aspects[aspects[i]].id,
            "certified": certified[i],
        }
        for i, s in enumerate(cols.tolist())
    ]


def branch_changes(model: RegionModel, a: int, b: int) -> list[dict[str, Any]]:
    """The serial singularities crossed, in order, from aspect a to aspect b."""
    out = []
    for t in model.crossings(a, b):
        before, after = model.aspects[t.a].mode, model.aspects[t.b].mode
        out.append(
            {
                "leg": t.leg + 1,
                "from": sign_name(before[t.leg]),
                "to": sign_name(after[t.leg]),
                "via": {"point": list(t.point), "joints": list(t.joints)},
            }
        )
    return out


def point_to_point(
    model: RegionModel, points: Any, start: Any = None, max_points: int = MAX_POINTS, plan: Any = None,
    plan_seconds: float = PLAN_SECONDS,
) -> dict[str, Any]:
    """The answer; with `plan` (a request's plan object, {} for the default limits) also its motion
    plan (plan.py) within `plan_seconds`: `plan` null when the task is infeasible or no proven plan
    was found in time (then `diagnostics.plan_unavailable` says why). Without it the answer is
    unchanged."""
    limits = None if plan is None else plan_limits(plan, model.mechanism.n_legs)
    pts = check_points(points, model.mechanism.dim, max_points=max_points)
    tab = table(model) if len(pts) <= SMALL_TASK and warmed(model) else None
    answer = _point_to_point_few(model, tab, pts, start) if tab is not None else _point_to_point(model, pts, start)
    if limits is not None:
        with_plan(answer, lambda: plan_point_to_point(model, answer, limits, plan_seconds))
    return answer


def _point_to_point(model: RegionModel, pts: np.ndarray, start: Any) -> dict[str, Any]:
    """The vectorised task (any number of points)."""
    loc = locate(model, pts)
    asp = loc.aspect.copy()
    start_mode = None
    if start is not None:
        start_mode = match_start(model, loc, start)
        keep = np.zeros(asp.shape[1], dtype=bool)
        keep[start_mode] = True
        asp[0, ~keep] = -1
        if asp[0, start_mode] < 0:
            raise QueryError(
                "start.joints", "the start configuration is too close to a singularity to place in an aspect"
            )
    reg = regions_of_aspects(model, asp)
    holding = [r for r in range(len(model.regions)) if (reg == r).any(axis=1).all()]
    if not holding:
        return _infeasible(model, pts, loc, reg)
    layers = np.stack([np.where(reg == r, asp, -1) for r in holding])
    costs, choices = _layered_shortest_path(model.distance, layers, compiled=warmed(model))  # never compiles here
    k = int(np.argmin(costs))  # fewest changes; ties: the first R_j
    cost, r, choice = float(costs[k]), holding[k], choices[k]
    witnesses = _witnesses(model, loc, pts, choice)
    chosen = asp[np.arange(len(pts)), choice].tolist()
    return _feasible(model, r, witnesses, chosen, cost, _diagnostics(model, pts, loc, reg))


def _feasible(
    model: RegionModel, r: int, witnesses: list, chosen: list[int], cost: float, diag: dict[str, Any]
) -> dict[str, Any]:
    """The answer of a feasible task in R_j `r`: the branch changes between the chosen aspects."""
    changes = []
    for i, (a, b) in enumerate(itertools.pairwise(chosen)):
        steps = branch_changes(model, a, b) if a != b else []
        changes.append({"from_index": i, "to_index": i + 1, "count": len(steps), "changes": steps})
    return {
        "feasible": True,
        "region": model.regions[r].id,
        "witnesses": witnesses,
        "branch_changes": changes,
        "total_branch_changes": int(cost),
        "diagnostics": diag,
    }


def _diagnostics(model: RegionModel, pts: np.ndarray, loc: Location, reg: np.ndarray) -> dict[str, Any]:
    unresolved = np.flatnonzero((loc.valid & (loc.aspect < 0)).any(axis=1))
    names = [r.id for r in model.regions]
    return {
        "outside_workspace": np.flatnonzero(~loc.valid.any(axis=1)).tolist(),
        "regions_per_point": [sorted({names[r] for r in row if r >= 0}) for row in reg.tolist()],
        "unresolved_configurations": unresolved.tolist(),
        "longest_feasible_prefix": None,
        "reason": None,
    }


def _infeasible(model: RegionModel, pts: np.ndarray, loc: Location, reg: np.ndarray) -> dict[str, Any]:
    diag = _diagnostics(model, pts, loc, reg)
    prefix = 0
    for r in range(len(model.regions)):
        has = (reg == r).any(axis=1)
        prefix = max(prefix, int(np.argmin(has)) if not has.all() else len(pts))
    return _not_feasible(model, diag, prefix)


NO_ASPECT = (
    "the model has no aspect (no cell is certified inside at its resolution): no task can be "
    "proven feasible on it; build it at a higher resolution"
)


def _not_feasible(model: RegionModel, diag: dict[str, Any], prefix: int) -> dict[str, Any]:
    """The answer when no R_j holds every point: the longest feasible prefix and the reason."""
    diag["longest_feasible_prefix"] = prefix
    if diag["outside_workspace"]:
        diag["reason"] = f"{len(diag['outside_workspace'])} point(s) outside the workspace"
    elif not model.aspects:
        diag["reason"] = NO_ASPECT
    else:
        diag["reason"] = "no single N-connected region holds a configuration of every point"
    return {
        "feasible": False,
        "region": None,
        "witnesses": [],
        "branch_changes": [],
        "total_branch_changes": None,
        "diagnostics": diag,
    }


# ---------------------------------------------------------------------------------- few points
def _point_to_point_few(model: RegionModel, tab: Table, pts: np.ndarray, start: Any) -> dict[str, Any]:
    """`_point_to_point` for a few points: the same steps, the same answer (tests/test_fast_paths.py
    compares the two), location and R_j by the compiled kernels, the answer built from lists."""
    loc = locate_lists(model, pts, tab)
    aspect = loc.aspect
    asp = loc.aspect_array
    if start is not None:
        start_mode = match_start(model, loc.location(), start)
        asp = asp.copy()
        asp[0, np.arange(asp.shape[1]) != start_mode] = -1
        if asp[0, start_mode] < 0:
            raise QueryError(
                "start.joints", "the start configuration is too close to a singularity to place in an aspect"
            )
    from .few_kernels import MASK_REGIONS, few_task  # numba, loaded on first use

    reg_a, r, cost, choice_a, prefix, bits = few_task(asp, tab.region_of, len(tab.regions), tab.distance)
    if len(tab.regions) <= MASK_REGIONS:
        per_point = [tab.region_names(b) for b in bits.tolist()]
    else:
        per_point = [sorted({tab.regions[g] for g in row if g >= 0}) for row in reg_a.tolist()]
    diag = {
        "outside_workspace": [i for i, row in enumerate(loc.valid) if True not in row],
        "regions_per_point": per_point,
        "unresolved_configurations": loc.unresolved,
        "longest_feasible_prefix": None,
        "reason": None,
    }
    if r < 0:
        return _not_feasible(model, diag, prefix)
    choice = choice_a.tolist()
    modes = tab.modes
    joints, signs, certified = loc.joints, loc.det_sign, loc.certified
    witnesses = [
        {
            "point": point,
            "joints": joints[i][c],
            "working_mode": modes[c],
            "det_a_sign": sign_name(signs[i][c]),
            "aspect": model.aspects[aspect[i][c]].id,
            "certified": certified[i][c],
        }
        for i, (point, c) in enumerate(zip(pts.tolist(), choice, strict=True))
    ]
    chosen = [row[c] for row, c in zip(asp.tolist(), choice, strict=True)]
    return _feasible(model, r, witnesses, chosen, cost, diag)
