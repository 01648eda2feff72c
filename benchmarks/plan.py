"""Motion plans (issue 25): planning time and path length, in process.

    python benchmarks/plan.py [--repeat 10] [--cache DIR] [--only NAME] [--depth D] [--local-only] [--necks]

Per design: a 5-point task drawn at random (seeded) among points of one N-region, the first with
the wanted number of branch changes (five-bar: exactly one; 3-DOF: at least one where the model
has any, else none). Printed: the task; the plan's first request on a fresh model (cold: the
aspects' cell graphs and the branch change's proof are built then, and kept with the model) and
then min / median wall and CPU time over --repeat requests (warm), beside the same request
without a plan; every plan checked by tests/plan_checker.py's six rules. Path length: each stretch
of the plan inside one aspect against the shortest path through the aspect's certified cells on
an independent grid (the aspect's inside cells rasterised, scipy's Dijkstra over 8 / 26
neighbours: a grid path is up to ~8% longer than the straight line it follows), and against the
A* path through cell centres the plan starts from.
"""

from __future__ import annotations

import argparse
import inspect
import itertools
import json
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from plan_checker import check_plan  # noqa: E402
from reference3 import DESIGNS3  # noqa: E402

from region_engine import build_model, design_from_dict, load_or_build  # noqa: E402
from region_engine.mechanisms.five_bar import PAPER_DESIGN  # noqa: E402
from region_engine.tasks import continuous, locate, make_curve, point_to_point, region_of  # noqa: E402
from region_engine.tasks.plan_cells import aspect_cells, metric  # noqa: E402
from region_engine.tasks.warm import warm  # noqa: E402

CASES = (
    ("five-bar (paper)", PAPER_DESIGN, 11, 1),
    ("3-RPR (Innocenti)", DESIGNS3["innocenti"], 7, 0),
    ("3-RRR (examples/3rrr.json)", json.loads((ROOT / "examples" / "3rrr.json").read_text()), 6, 1),
)


def pick_task(model, changes: int, seed: int = 0, local: float | None = None) -> list[list[float]]:
    """The first seeded 5-point task in one N-region with `changes` branch changes (at least that
    many for a 3-DOF design: `changes` then is a minimum). `local`: the points within that fraction
    of the box's width of the first one on every axis (a workcell-sized task), else anywhere."""
    rng = np.random.default_rng(seed)
    lo, hi = model.box
    cand = lo + (hi - lo) * rng.random((20000, len(lo)))
    reg = region_of(model, locate(model, cand))
    for _ in range(400):
        r = int(rng.integers(len(model.regions)))
        pool = cand[(reg == r).any(axis=1)]
        if local is not None:
            near = np.all(np.abs(pool - pool[rng.integers(len(pool))]) <= local * (hi - lo), axis=1)
            pool = pool[near]
            if len(pool) < 5:
                continue
        task = pool[rng.choice(len(pool), 5, replace=False)].tolist()
        ans = point_to_point(model, task)
        got = ans["total_branch_changes"]
        if ans["feasible"] and (got == changes if model.mechanism.dim == 2 else got >= changes):
            return task
    raise SystemExit("no task found")


def timed(fn, repeat: int) -> tuple[list[float], list[float]]:
    wall, cpu = [], []
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    return wall, cpu


def grid_length(model, aspect: int, a: np.ndarray, b: np.ndarray, level: int) -> float:
    """Shortest path a -> b through the aspect's inside cells rasterised at `level` (a raster cell
    is free when the inside leaves of the aspect cover it), Dijkstra over 8 / 26 neighbours, in the
    plan metric (each axis over the box width); nan where a or b has no free cell near it."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    cells = aspect_cells(model, aspect)
    tree = model.trees[cells.sheet]
    dim, n = tree.dim, 2**level
    free = np.zeros((n,) * dim, dtype=bool)
    leaves = cells.leaf[~cells.part[: len(cells.leaf)]]
    for lev in np.unique(tree.level[leaves]):
        mine = leaves[tree.level[leaves] == lev]
        if lev > level:
            continue  # finer than the raster: the raster cell is not covered by one leaf
        span = 2 ** (level - int(lev))
        off = np.asarray(list(itertools.product(range(span), repeat=dim)))
        idx = (tree.index[mine].astype(np.int64)[:, None, :] * span + off[None]).reshape(-1, dim)
        free[tuple(idx.T)] = True
    ids = np.full(free.shape, -1, dtype=np.int64)
    ids[free] = np.arange(int(free.sum()))
    w = metric(model) * (model.box[1] - model.box[0]) / n  # one raster step per axis, in the metric
    rows, cols, vals = [], [], []
    coords = np.argwhere(free)
    for off in itertools.product((-1, 0, 1), repeat=dim):
        if not any(off):
            continue
        nb = coords + np.asarray(off)
        for d in np.flatnonzero(tree.periodic):
            nb[:, d] %= n
        ok = np.all((nb >= 0) & (nb < n), axis=1)
        ok[ok] = free[tuple(nb[ok].T)]
        rows.append(ids[tuple(coords[ok].T)])
        cols.append(ids[tuple(nb[ok].T)])
        vals.append(np.full(int(ok.sum()), float(np.linalg.norm(np.asarray(off) * w))))
    g = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(len(coords),) * 2)

    def cell(p: np.ndarray) -> int:
        c = np.clip(np.floor((tree.wrap(p[None])[0] - tree.box_lo) / (tree.box_hi - tree.box_lo) * n), 0, n - 1)
        near = np.linalg.norm((coords - c) * w, axis=1)
        return int(np.argmin(near)) if near.min() <= 3 * np.linalg.norm(w) else -1

    i, j = cell(a), cell(b)
    if i < 0 or j < 0:
        return float("nan")
    return float(dijkstra(g.tocsr(), indices=i)[j])


def stretches(model, ans: dict) -> list[tuple[int, np.ndarray]]:
    """(aspect, poses) of the plan between consecutive stops (task points, mode changes)."""
    ids = {a.id: i for i, a in enumerate(model.aspects)}
    pts = ans["plan"]["points"]
    poses = np.array([p["pose"] for p in pts])
    stops = [i for i, p in enumerate(pts) if p["task_point"] is not None or (
        i + 1 < len(pts) and pts[i + 1]["working_mode"] != p["working_mode"])]
    stops = sorted(set(stops + [i + 1 for i in stops if i + 1 < len(pts) and pts[i + 1]["working_mode"] != pts[i][
        "working_mode"]]))
    out = []
    for i0, i1 in itertools.pairwise(stops):
        if i1 == i0 + 1 and np.array_equal(poses[i0], poses[i1]):
            continue  # the mode change itself
        locs = locate(model, poses[(i0 + i1) // 2][None])
        mode = model.modes.index(tuple(1 if c == "+" else -1 for c in pts[i0]["working_mode"]))
        aspect = int(locs.aspect[0, mode])
        out.append((aspect if aspect >= 0 else ids[ans["witnesses"][0]["aspect"]], poses[i0 : i1 + 1]))
    return out


def run_case(
    name: str, design: dict, depth: int, changes: int, repeat: int, cache: str | None, local_only: bool = False
) -> None:
    mech = design_from_dict(design)
    t0 = time.perf_counter()
    if cache:
        model, source, _ = load_or_build(mech, depth, Path(cache))
    else:
        model, source = build_model(mech, depth), "built"
    print(f"{name}, depth {depth}: model {source} in {time.perf_counter() - t0:.1f} s, {len(model.aspects)} aspects")
    warm(model)
    for local in ((0.15,) if local_only else (None, 0.15)) if mech.dim == 3 else (None,):
        print(f"  {'task anywhere in the workspace' if local is None else f'local task (within {local} of the box)'}")
        run_task(model, design, pick_task(model, changes, local=local), repeat)
    if mech.dim == 2:
        run_curves(model, design, repeat)


def run_curves(model, design: dict, repeat: int) -> None:
    """Continuous tasks: the plan along the curve beside the same request without it."""
    th = np.linspace(0, np.pi, 400)
    arc = np.stack([6 + 1.5 * np.cos(th), 10 + 0.75 * np.sin(th)], 1)
    for name, vertices in (("segment", np.array([[3.0, 9.0], [5.0, 10.0]])), ("400-vertex polyline", arc)):
        curve = make_curve({"type": "polyline", "points": vertices.tolist()})
        ans = continuous(model, curve, plan={})
        figures = check_plan(design, ans, curve=vertices)
        _wall, cpu = timed(lambda c=curve: continuous(model, c, plan={}), repeat)
        _wall0, cpu0 = timed(lambda c=curve: continuous(model, c), repeat)
        print(f"  continuous, {name}: {figures['points']} points, six rules checked; with plan cpu median"
              f" {1e3 * np.median(cpu):.1f} ms, without {1e3 * np.median(cpu0):.1f} ms:"
              f" x{np.median(cpu) / np.median(cpu0):.1f}")  # fmt: skip


# a first plan's builds within its budget whatever they take (main before the plan fixes has no
# plan_seconds: its builds were outside the budget; so this script also measures that version)
CACHE: str | None = None
NECKS = False  # --necks: the first request with the necks' boxes kept against proving them again
CHECK = True  # every plan checked by the six rules (--no-check: to time a version whose plans break one)
WHOLE = {"plan_seconds": 600.0} if "plan_seconds" in inspect.signature(point_to_point).parameters else {}


def run_task(model, design: dict, task: list, repeat: int) -> None:
    plain = point_to_point(model, task)
    print(f"  task {np.round(task, 4).tolist()}: {plain['total_branch_changes']} branch change(s)")
    ms = lambda x: 1e3 * x  # noqa: E731
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    w, c = time.perf_counter(), time.process_time()
    ans = point_to_point(model, task, plan={}, **WHOLE)  # the builds of a first plan, whole
    cold = (time.perf_counter() - w, time.process_time() - c)
    grown = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss) / 1024  # peak RSS, MB (Linux: KiB)
    if ans["plan"] is None:  # printed, not hidden: the benchmark goes on with the next case
        print(f"  NO PLAN ({ms(cold[0]):.0f} ms wall, peak RSS +{grown:.0f} MB):"
              f" {ans['diagnostics'].get('plan_unavailable')}")  # fmt: skip
        return
    figures = check_plan(design, ans) if CHECK else {"points": len(ans["plan"]["points"]), "mode_changes": sum(
        a["working_mode"] != b["working_mode"] for a, b in itertools.pairwise(ans["plan"]["points"])),
        "duration": ans["plan"]["duration"]}  # fmt: skip
    wall, cpu = timed(lambda: point_to_point(model, task, plan={}), repeat)
    wall0, _ = timed(lambda: point_to_point(model, task), repeat)
    print(f"  plan: {figures['points']} points, {figures['mode_changes']} mode change(s),"
          f" duration {figures['duration']:.2f} s; {'six rules checked' if CHECK else 'not checked'}")  # fmt: skip
    print(f"  first request (cold: cell graphs, branch-change proof): wall {ms(cold[0]):.0f} ms,"
          f" cpu {ms(cold[1]):.0f} ms, peak RSS +{grown:.0f} MB")  # fmt: skip
    if cold[0] > 1.0 and WHOLE:  # under a 1 s budget the same first request answers at once, the builds go on
        fresh = load_or_build(model.mechanism, model.depth, Path(CACHE))[0] if CACHE else build_model(
            model.mechanism, model.depth)  # a model object of its own: nothing of the plans cached
        w = time.perf_counter()
        early = point_to_point(fresh, task, plan={}, plan_seconds=1.0)
        print(f"  first request under a 1 s budget: {time.perf_counter() - w:.2f} s, plan"
              f" {'null: ' + early['diagnostics'].get('plan_unavailable', '') if early['plan'] is None else 'found'}")
    if NECKS and model.mechanism.dim == 3:
        compare_necks(model, design, task, ans)
    print(f"  with plan ({repeat} runs): wall min {ms(min(wall)):.1f} ms, median {ms(np.median(wall)):.1f} ms;"
          f" cpu min {ms(min(cpu)):.1f} ms, median {ms(np.median(cpu)):.1f} ms")  # fmt: skip
    print(f"  without plan: wall min {ms(min(wall0)):.2f} ms, median {ms(np.median(wall0)):.2f} ms;"
          f" ratio of medians x{np.median(wall) / np.median(wall0):.0f}")  # fmt: skip
    level = min(model.depth, 10 if model.mechanism.dim == 2 else 6)
    w_metric = metric(model)
    for aspect, poses in stretches(model, ans):
        plan_len = float(np.linalg.norm(np.diff(poses, axis=0) * w_metric, axis=1).sum())
        straight = float(np.linalg.norm((poses[-1] - poses[0]) * w_metric))
        grid = grid_length(model, aspect, poses[0], poses[-1], level)
        print(f"  stretch in {model.aspects[aspect].id}: plan {plan_len:.4f}, straight {straight:.4f}, grid path"
              f" (level {level}) {grid:.4f}: plan / grid {plan_len / grid:.3f}")  # fmt: skip


def compare_necks(model, design: dict, task: list, ans: dict, rounds: int = 3) -> None:
    """The first request on fresh copies of the model (nothing of the plans cached), alternately one
    that reads the necks' refined boxes the build kept (RegionModel.neck_boxes) and one that proves
    them again between its graph's pieces (neck_boxes=(), the version before): wall and CPU of each,
    the CPU of the graph with the necks' boxes alone (on another fresh copy, after the aspect's own
    graph), and whether their plans are the same JSON (both checked by the six rules)."""
    from dataclasses import replace

    from region_engine.tasks.plan_cells import aspect_cells

    kept = sum(len(k.level) for k in model.neck_boxes)
    links = sum(len(k.to) for k in model.neck_boxes)
    size = sum(k.level.nbytes + k.index.nbytes + k.start.nbytes + k.to.nbytes for k in model.neck_boxes)
    print(f"  necks: {kept} refined boxes kept with the model, {links} links ({size / 1e6:.1f} MB)")
    same = json.dumps(ans, sort_keys=True)
    for r in range(rounds):
        for name, boxes in (("kept", model.neck_boxes), ("proved again", ())):
            fresh = replace(model, neck_boxes=boxes)
            warm(fresh)
            w, c = time.perf_counter(), time.process_time()
            got = point_to_point(fresh, task, plan={}, **WHOLE)
            wall, cpu = time.perf_counter() - w, time.process_time() - c
            if got["plan"] is not None and CHECK:
                check_plan(design, got)
            necked = [k[1] for k in _plan_keys(fresh) if k[0] == "cells+necks"]
            nodes = [len(aspect_cells(fresh, a, necks=True).leaf) for a in necked]
            grown = [aspect_cells(fresh, a, necks=True).graph.n - n for a, n in zip(necked, nodes, strict=True)]
            alone = replace(model, neck_boxes=boxes)  # the necks' graph alone, its aspect's graph built first
            for a in necked:
                aspect_cells(alone, a)
            c = time.process_time()
            for a in necked:
                aspect_cells(alone, a, necks=True)
            graph_cpu = time.process_time() - c
            print(f"  round {r}, necks {name}: first request wall {1e3 * wall:.0f} ms, cpu {1e3 * cpu:.0f} ms;"
                  f" through necks of {[fresh.aspects[a].id for a in necked]} (+{grown} boxes), that graph alone"
                  f" cpu {1e3 * graph_cpu:.0f} ms;"
                  f" plan {'the same JSON' if json.dumps(got, sort_keys=True) == same else 'DIFFERENT'}")  # fmt: skip


def _plan_keys(model) -> list:
    from region_engine.tasks import plan_cells

    return list(plan_cells._CACHE.get(model, {}))


def run_long(model, design: dict, n: int) -> None:
    """A task of n points drawn (seeded) in N-region 0: one plan, timed once, checked."""
    rng = np.random.default_rng(0)
    lo, hi = model.box
    cand = lo + (hi - lo) * rng.random((20000, len(lo)))
    pool = cand[(region_of(model, locate(model, cand)) == 0).any(axis=1)]
    task = pool[rng.choice(len(pool), n, replace=False)].tolist()
    plain = point_to_point(model, task)
    w = time.perf_counter()
    ans = point_to_point(model, task, plan={}, **WHOLE)
    wall = time.perf_counter() - w
    if ans["plan"] is None:
        print(f"  {n}-point task: NO PLAN after {wall:.1f} s: {ans['diagnostics'].get('plan_unavailable')}")
        return
    figures = check_plan(design, ans) if CHECK else {"points": len(ans["plan"]["points"])}
    print(f"  {n}-point task, {plain['total_branch_changes']} branch changes: {figures['points']} points,"
          f" duration {ans['plan']['duration']:.0f} s, planned in {wall:.1f} s")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument("--cache", help="model cache directory (load or build and save)")
    ap.add_argument("--only", help="run the cases whose name contains this")
    ap.add_argument("--depth", type=int, help="every case at this depth (default: each case's own)")
    ap.add_argument("--local-only", action="store_true", help="3-DOF: only the local task")
    ap.add_argument("--long", type=int, help="five-bar: also a task of this many points (e.g. 1000)")
    ap.add_argument("--no-check", action="store_true", help="plans not checked (a version before the fixes)")
    ap.add_argument("--necks", action="store_true", help="3-DOF: the first request with the necks' boxes kept"
                    " against proving them again (fresh model copies, alternately)")  # fmt: skip
    args = ap.parse_args()
    global CACHE, CHECK, NECKS
    CACHE, CHECK, NECKS = args.cache, not args.no_check, args.necks
    load = os.getloadavg()
    print(f"# plans; machine: {os.cpu_count()} cores, load average {load[0]:.1f}, {load[1]:.1f}, {load[2]:.1f}")
    for case in CASES:
        if args.only and args.only not in case[0]:
            continue
        name, design, depth, changes = case
        run_case(name, design, args.depth or depth, changes, args.repeat, args.cache, args.local_only)
        if args.long and "five-bar" in name:
            model = load_or_build(design_from_dict(design), args.depth or depth, Path(args.cache))[0] if args.cache \
                else build_model(design_from_dict(design), args.depth or depth)
            run_long(model, design, args.long)


if __name__ == "__main__":
    main()
