"""Motion plans at their edges (issue 25 review): repeated and near-duplicate task points, a
one-point task, limits across their whole range (the timing itself: tests/test_plan_timing.py). Every
plan passes the six rules (tests/plan_checker.py, rule 6 with the mean velocity and the mean
acceleration between consecutive points)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from plan_checker import check_plan

from region_engine.errors import QueryError
from region_engine.mechanisms.five_bar import PAPER_DESIGN
from region_engine.paving.walk import GAP
from region_engine.tasks import point_to_point
from region_engine.tasks.plan import MAX_LIMIT, MIN_LIMIT

TASK = [[3.5, 8.0], [8.0, 3.0]]  # one branch change


def _tags(ans: dict) -> list[int]:
    return [p["task_point"] for p in ans["plan"]["points"] if p["task_point"] is not None]


def test_a_repeated_task_point_keeps_both_tags(paper_model) -> None:
    ans = point_to_point(paper_model, [TASK[0], TASK[0], TASK[1]], plan={})
    check_plan(PAPER_DESIGN, ans)
    assert _tags(ans) == [0, 1, 2]


def test_a_one_point_task_is_its_configuration(paper_model) -> None:
    ans = point_to_point(paper_model, [TASK[0]], plan={})
    check_plan(PAPER_DESIGN, ans)
    assert ans["plan"]["duration"] == 0.0 and len(ans["plan"]["points"]) == 1
    assert ans["plan"]["points"][0]["positions"] == ans["witnesses"][0]["joints"]


def test_near_duplicate_points_are_timed(paper_model) -> None:
    ans = point_to_point(paper_model, [TASK[0], [TASK[0][0] + 1e-12, TASK[0][1]], TASK[1]], plan={})
    figures = check_plan(PAPER_DESIGN, ans)
    assert np.isfinite(figures["duration"]) and _tags(ans) == [0, 1, 2]


def test_limits_scale_the_time_exactly(paper_model) -> None:
    """Limits (c v, c^2 a) are the same motion c times faster (a time scaling), so the duration is
    divided by c: an absurd duration at small limits would break it. Every corner of the limits'
    range gives a plan that passes the rules."""
    base = point_to_point(paper_model, TASK, plan={"joint_velocity": [1.0, 1.0], "joint_acceleration": [2.0, 2.0]})
    for c in (0.1, 10.0):
        limits = {"joint_velocity": [c, c], "joint_acceleration": [2 * c * c, 2 * c * c]}
        ans = point_to_point(paper_model, TASK, plan=limits)
        check_plan(PAPER_DESIGN, ans, limits)
        assert ans["plan"]["duration"] == pytest.approx(base["plan"]["duration"] / c, rel=1e-3)
    for v in (MIN_LIMIT, MAX_LIMIT):
        for a in (MIN_LIMIT, MAX_LIMIT):
            limits = {"joint_velocity": [v, v], "joint_acceleration": [a, a]}
            check_plan(PAPER_DESIGN, point_to_point(paper_model, TASK, plan=limits), limits)


@pytest.mark.parametrize("value", [1e-12, MIN_LIMIT / 2, MAX_LIMIT * 2, float("inf"), True])
def test_limits_out_of_range_name_the_field(paper_model, value) -> None:
    with pytest.raises(QueryError) as err:
        point_to_point(paper_model, TASK, plan={"joint_velocity": [1.0, value]})
    assert err.value.field == "plan.joint_velocity"


def test_the_plan_cache_builds_once_and_is_bounded(monkeypatch) -> None:
    """Threads asking for one entry at once: one build, every thread its value; past KEEP entries
    of a kind the least recently used go; within a plan's budget a build slower than the budget
    answers PlanBudget and goes on (a later call finds it)."""
    import threading
    import time

    from region_engine import build_model, paper_design
    from region_engine.tasks import plan_cells

    model = build_model(paper_design(), 5)
    builds = []

    def slow() -> int:
        builds.append(1)
        time.sleep(0.2)
        return 7

    got = []
    threads = [threading.Thread(target=lambda: got.append(plan_cells.cached(model, ("t", 0), slow))) for _ in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert got == [7] * 4 and len(builds) == 1
    monkeypatch.setitem(plan_cells.KEEP, "t", 3)
    for k in range(1, 6):
        plan_cells.cached(model, ("t", k), lambda k=k: k)
    kept = {key for key in plan_cells._CACHE[model] if key[0] == "t"}
    assert kept == {("t", 3), ("t", 4), ("t", 5)}
    with plan_cells.budget(time.monotonic() + 0.01), pytest.raises(plan_cells.PlanBudget):
        plan_cells.cached(model, ("t", 9), slow)
    assert plan_cells.cached(model, ("t", 9), slow) == 7 and len(builds) == 2  # the same build, waited for


def test_a_five_bar_plan_crosses_a_folded_leg() -> None:
    """a = b: the branch change of the task is leg 2 folded onto its base (regions/folds.py, found
    in joint space); the plan passes straight through the fold (it had no plan) and keeps the six
    rules, the mode changing at P = A_2."""
    from region_engine import build_model, design_from_dict

    design = {"kind": "five-bar", "bases": [[0, 0], [7, 0]], "proximal": [6, 6], "distal": [6, 6],
              "joint_limits": [[0, np.pi], [0, np.pi]]}  # fmt: skip
    model = build_model(design_from_dict(design), depth=8)
    ans = point_to_point(model, [[9.674, 3.7463], [0.0951, 1.6084]], plan={})
    assert ans["feasible"] and ans["total_branch_changes"] == 1
    figures = check_plan(design, ans)
    assert figures["mode_changes"] == 1
    pts = ans["plan"]["points"]
    at = next(i for i in range(1, len(pts)) if pts[i]["working_mode"] != pts[i - 1]["working_mode"])
    assert np.allclose(pts[at]["pose"], design["bases"][1], atol=1e-12)


def test_the_cell_graph_agrees_with_networkx() -> None:
    """plan_graph.CellGraph (compressed rows) against networkx on random graphs: components, A*
    with a zero heuristic = Dijkstra's distance, blocked edges and nodes left out, attributes
    kept through grown graphs; the compiled A* finds the Python one's path (random heuristics,
    weights with ties)."""
    from dataclasses import replace

    import networkx as nx

    from region_engine.tasks.plan_graph import CellGraph

    rng = np.random.default_rng(4)
    for _ in range(5):
        n = 60
        pairs = {tuple(sorted(rng.choice(n, 2, replace=False).tolist())) for _ in range(90)}
        u, v = np.array(sorted(pairs)).T
        w = rng.uniform(0.1, 1.0, len(u))
        ref = nx.Graph()
        ref.add_nodes_from(range(n))
        ref.add_weighted_edges_from(zip(u.tolist(), v.tolist(), w.tolist(), strict=True))
        faces = rng.random((5, 2))
        g = replace(CellGraph.build(n, u, v, w), face_key=u[:5] * n + v[:5], face_pose=faces)
        g = g.with_edges(n + 1, [n - 1], [n], [0.5], {(n - 1, n): {"via": "x"}})  # one node and edge more
        ref.add_edge(n - 1, n, weight=0.5)
        assert g.components()[0] == nx.number_connected_components(ref)
        blocked = {(int(u[0]), int(v[0])), (int(v[1]), int(v[1]))}
        cut = ref.copy()
        cut.remove_edge(int(u[0]), int(v[0]))
        cut.remove_edges_from(list(cut.edges(int(v[1]))))
        for src, dst in rng.choice(n + 1, (10, 2)).tolist():
            for graph, block in ((ref, set()), (cut, blocked)):
                path = g.astar(src, dst, [0.0] * (n + 1), block)
                if (src, src) in block or (dst, dst) in block or not nx.has_path(graph, src, dst):
                    assert path is None or src == dst
                    continue
                assert path[0] == src and path[-1] == dst
                length = sum(graph.edges[a, b]["weight"] for a, b in itertools.pairwise(path))
                assert length == pytest.approx(nx.shortest_path_length(graph, src, dst, weight="weight"))
        for src, dst in rng.choice(n + 1, (20, 2)).tolist():  # compiled A* = the Python one, ties included
            h = rng.integers(0, 3, n + 1) / 4.0
            assert g.astar(src, dst, h, set()) == g.astar_python(src, dst, h, set())
        tied = CellGraph.build(n, u, v, rng.integers(1, 4, len(u)) / 4.0)  # many equal f and g
        for src, dst in rng.choice(n, (20, 2)).tolist():
            assert tied.astar(src, dst, np.zeros(n), set()) == tied.astar_python(src, dst, np.zeros(n), set())
        assert g.edge(n, n - 1) == {"via": "x"} and g.edge(int(u[7]), int(v[7])) == {}
        assert all((g.edge(int(v[k]), int(u[k]))["face"] == faces[k]).all() for k in range(5))
        assert g.number_of_edges() == ref.number_of_edges()


def _covered_numpy(ch, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """plan_path._covered as it was in numpy (before plan_kernels.covered_pairs): the reference."""
    if len(i) == 0:
        return np.zeros(0, dtype=bool)
    start = np.minimum(ch.first[i], ch.first[j])
    stop = np.maximum(ch.last[i], ch.last[j])
    width = int(max((stop - start).max() + 1, 1))
    at = np.clip(start[:, None] + np.arange(width)[None], 0, len(ch.lo) - 1)
    real = (start[:, None] + np.arange(width)[None] <= stop[:, None]) & np.isfinite(ch.lo[at]).all(axis=2)
    p, q = ch.points[i], ch.points[j]
    slop = GAP * (1.0 + np.maximum(np.abs(p), np.abs(q)))[:, None]
    lo, hi = ch.lo[at] - slop, ch.hi[at] + slop  # (m, width, dim)
    d = (q - p)[:, None]
    moving = d != 0
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (lo - p[:, None]) / d, (hi - p[:, None]) / d
    still_ok = (lo <= p[:, None]) & (p[:, None] <= hi)
    enter = np.where(moving, np.minimum(ta, tb), np.where(still_ok, -np.inf, np.inf)).max(axis=2)
    leave = np.where(moving, np.maximum(ta, tb), np.where(still_ok, np.inf, -np.inf)).min(axis=2)
    enter, leave = np.maximum(enter, 0.0), np.minimum(leave, 1.0)
    usable = real & (enter <= leave)
    enter, leave = np.where(usable, enter, np.inf), np.where(usable, leave, -np.inf)
    order = np.argsort(enter, axis=1)
    enter, leave = np.take_along_axis(enter, order, 1), np.take_along_axis(leave, order, 1)
    reach = np.maximum.accumulate(leave, axis=1)
    gaps = (enter[:, 1:] > reach[:, :-1]) & np.isfinite(enter[:, 1:])
    return (enter[:, 0] <= 0.0) & (reach[:, -1] >= 1.0) & ~gaps.any(axis=1)


def test_the_compiled_channel_cover_is_the_numpy_one() -> None:
    """plan_path._covered (compiled) against its numpy version on random channels: a chain of
    boxes that touch exactly (the slop decides), some of them parts (infinite bounds), waypoints
    in and near them, every pair i < j, in 2-D and 3-D."""
    from region_engine.tasks.plan_path import _Channel, _covered

    rng = np.random.default_rng(7)
    for dim in (2, 3):
        for _ in range(20):
            n = int(rng.integers(2, 12))
            size = rng.uniform(0.05, 1.0, (n, dim))
            lo = np.zeros((n, dim))
            for k in range(1, n):  # box k touches box k - 1 on one face, overlapping on the others
                axis = int(rng.integers(dim))
                lo[k] = lo[k - 1] + rng.uniform(-0.3, 0.3, dim) * size[k - 1]
                lo[k, axis] = lo[k - 1, axis] + size[k - 1, axis]
            hi = lo + size
            part = rng.random(n) < 0.2
            lo[part], hi[part] = np.inf, -np.inf
            first = np.sort(rng.integers(0, n, 3 * n))
            last = np.minimum(first + rng.integers(-1, 2, 3 * n), n - 1)
            centre = 0.5 * (np.where(part[:, None], 0.0, lo) + np.where(part[:, None], 0.0, hi))
            pts = centre[first] + rng.normal(0, 0.3, (3 * n, dim)) * size[first]
            ch = _Channel(lo, hi, pts, first, last, np.zeros(3 * n - 1, dtype=bool), [])
            i, j = np.triu_indices(3 * n, 1)
            assert (_covered(ch, i, j) == _covered_numpy(ch, i, j)).all()
