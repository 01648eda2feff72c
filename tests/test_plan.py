"""Motion plans (issue 25): every plan passes the six rules, checked with the tests' own
kinematics (tests/plan_checker.py); infeasible tasks get none; without the request field the
answers are unchanged."""

from __future__ import annotations

import copy
import itertools

import numpy as np
import pytest
from plan_checker import check_plan
from reference3 import INNOCENTI_3RPR, RRR_SYMMETRIC

from region_engine import build_model, design_from_dict
from region_engine.errors import QueryError
from region_engine.mechanisms.five_bar import PAPER_DESIGN
from region_engine.tasks import continuous, locate, make_curve, point_to_point, region_of

OBSTACLE_DESIGN = {
    **PAPER_DESIGN,
    "obstacles": [{"type": "circle", "center": [3.5, 4.0], "radius": 1.0}],
    "link_collisions": True,
}


def _tasks(model, n_tasks: int, size: int, seed: int) -> list[list[list[float]]]:
    """Random tasks of `size` points, each task's points in one N-region (mostly feasible)."""
    rng = np.random.default_rng(seed)
    lo, hi = model.box
    cand = lo + (hi - lo) * rng.random((6000, len(lo)))
    reg = region_of(model, locate(model, cand))
    pools = [cand[(reg == r).any(axis=1)] for r in range(len(model.regions))]
    pools = [p for p in pools if len(p) >= size]
    return [pools[i % len(pools)][rng.choice(len(pools[i % len(pools)]), size, replace=False)].tolist()
            for i in range(n_tasks)]


def _check_tasks(model, design: dict, tasks: list, limits: dict | None = None) -> list[dict]:
    out = []
    for task in tasks:
        ans = point_to_point(model, task, plan=limits or {})
        if not ans["feasible"]:
            assert ans["plan"] is None
            continue
        out.append({**check_plan(design, ans, limits), "branch_changes": ans["total_branch_changes"]})
    return out


@pytest.fixture(scope="module")
def innocenti():
    return build_model(design_from_dict(INNOCENTI_3RPR), 6)


@pytest.fixture(scope="module")
def rrr():
    return build_model(design_from_dict(RRR_SYMMETRIC), 5)


def test_five_bar_plans_pass_the_rules(paper_model) -> None:
    figures = _check_tasks(paper_model, PAPER_DESIGN, [[[3.5, 8.0], [8.0, 3.0]], *_tasks(paper_model, 10, 5, 1)])
    assert len(figures) >= 8
    assert sum(f["mode_changes"] for f in figures) >= 5  # branch changes were planned through
    assert all(f["mode_changes"] == f["branch_changes"] for f in figures)


def test_limits_are_the_request_s(paper_model) -> None:
    limits = {"joint_velocity": [0.3, 2.0], "joint_acceleration": [5.0, 0.5]}
    slow = _check_tasks(paper_model, PAPER_DESIGN, [[[3.5, 8.0], [8.0, 3.0]]], limits)[0]
    fast = _check_tasks(paper_model, PAPER_DESIGN, [[[3.5, 8.0], [8.0, 3.0]]])[0]
    assert slow["duration"] > fast["duration"] and slow["points"] == fast["points"]  # same geometry


def test_straight_segments_are_the_plan(paper_model) -> None:
    """Where the straight segments between the points are valid, the plan is exactly them."""
    task = [[3.0, 9.0], [4.0, 10.0], [5.0, 9.5]]
    ans = point_to_point(paper_model, task, plan={})
    check_plan(PAPER_DESIGN, ans)
    poses = np.array([p["pose"] for p in ans["plan"]["points"]])
    tagged = [i for i, p in enumerate(ans["plan"]["points"]) if p["task_point"] is not None]
    for (i, j), a, b in zip(itertools.pairwise(tagged), task, task[1:], strict=False):
        a, b = np.asarray(a), np.asarray(b)
        rel = (poses[i : j + 1] - a) @ (b - a) / ((b - a) @ (b - a))
        assert np.allclose(poses[i : j + 1], a + rel[:, None] * (b - a), atol=1e-12)
        assert np.all(np.diff(rel) > 0)


def test_infeasible_and_unasked(paper_model) -> None:
    task = [[3.5, 8.0], [12.0, 8.0]]  # one point only in N1, one only in N2
    ans = point_to_point(paper_model, task, plan={})
    assert ans["feasible"] is False and ans["plan"] is None
    plain = point_to_point(paper_model, [[3.5, 8.0], [8.0, 3.0]])
    planned = point_to_point(paper_model, [[3.5, 8.0], [8.0, 3.0]], plan={})
    assert "plan" not in plain
    rest = {k: v for k, v in planned.items() if k != "plan"}
    assert rest == plain


def test_bad_limits_name_the_field(paper_model) -> None:
    for plan, field in (
        ({"joint_velocity": [1.0]}, "plan.joint_velocity"),
        ({"joint_acceleration": [1.0, -2.0]}, "plan.joint_acceleration"),
        ({"joint_velocity": [1.0, "fast"]}, "plan.joint_velocity"),
        ({"speed": 1}, "plan.speed"),
        ([1.0, 2.0], "plan"),
    ):
        with pytest.raises(QueryError) as err:
            point_to_point(paper_model, [[3.5, 8.0], [8.0, 3.0]], plan=plan)
        assert err.value.field == field


def test_checker_catches_broken_plans(paper_model) -> None:
    """The checker is not vacuous: every rule, broken by hand (one broken plan per way to break it),
    fails it with that rule's message."""
    ans = point_to_point(paper_model, [[3.5, 8.0], [8.0, 3.0]], plan={})
    check_plan(PAPER_DESIGN, ans)
    pts = ans["plan"]["points"]
    change = next(i for i in range(1, len(pts)) if pts[i]["working_mode"] != pts[i - 1]["working_mode"])
    t = np.array([p["time_from_start"] for p in pts])
    fast = int(np.argmin(np.where(np.diff(t) > 0, np.diff(t), np.inf)))  # the shortest step in time
    mid = len(pts) // 2

    def broken(edit) -> dict:
        bad = copy.deepcopy(ans)
        edit(bad["plan"], bad["plan"]["points"])
        return bad

    def flip(p: dict) -> None:
        p.update(det_a_sign="+" if p["det_a_sign"] == "-" else "-")

    def squeeze(plan: dict, p: list) -> None:  # all times halved: the mean velocity doubles
        for x in p:
            x["time_from_start"] *= 0.5
        plan["duration"] *= 0.5

    cases = [
        ("rule 1: times", lambda plan, p: plan.update(duration=plan["duration"] + 1.0)),
        ("rule 1: times", lambda plan, p: p[mid].update(time_from_start=p[mid + 1]["time_from_start"] + 1.0)),
        ("loop closure", lambda plan, p: p[5].update(positions=[x + 1e-3 for x in p[5]["positions"]])),
        ("det A sign", lambda plan, p: flip(p[mid])),
        ("branch signs", lambda plan, p: p[mid].update(working_mode="--" if p[mid]["working_mode"] != "--" else "++")),
        ("mode change", lambda plan, p: p.pop(change)),  # the mode changes between two poses
        ("joint step", lambda plan, p: p.pop(len(p) // 3)),
        ("task points", lambda plan, p: p[-1].update(task_point=None)),
        ("task point 0", lambda plan, p: (p[0].update(task_point=None), p[1].update(task_point=0))),  # not its witness
        (r"^velocity", lambda plan, p: p[mid].update(velocities=[5.0, 0.0])),
        (r"^acceleration", lambda plan, p: p[mid].update(accelerations=[0.0, 5.0])),
        ("mean velocity", squeeze),
        ("mean acceleration", lambda plan, p: p[fast + 1].update(velocities=[-v for v in p[fast]["velocities"]])),
    ]
    for message, edit in cases:
        with pytest.raises(AssertionError, match=message):
            check_plan(PAPER_DESIGN, broken(edit))


def test_continuous_plan_follows_the_curve(paper_model, innocenti) -> None:
    for model, design, curve in (
        (paper_model, PAPER_DESIGN, {"type": "segment", "start": [3.0, 9.0], "end": [5.0, 10.0]}),
        # across the phi seam (pi): the plan's phi runs on past pi, as the curve's does
        (innocenti, INNOCENTI_3RPR, {"type": "polyline", "points": [[6.825, 14.688, 2.9], [7.325, 14.988, 3.2],
                                                                    [7.625, 14.888, 3.5]]}),
    ):
        dim = len(curve.get("start", curve.get("points", [[0, 0]])[0]))
        ans = continuous(model, make_curve(curve, dim), plan={})
        assert ans["feasible"], ans["diagnostics"]
        vertices = np.asarray([curve["start"], curve["end"]] if "start" in curve else curve["points"], float)
        figures = check_plan(design, ans, curve=vertices)
        assert figures["mode_changes"] == 0
    ans = continuous(paper_model, make_curve({"type": "segment", "start": [3.5, 8], "end": [8, 3]}), plan={})
    assert not ans["feasible"] and ans["plan"] is None


def test_obstacle_five_bar_plans(paper_model) -> None:
    model = build_model(design_from_dict(OBSTACLE_DESIGN), 9)
    figures = _check_tasks(model, OBSTACLE_DESIGN, _tasks(model, 6, 4, 3))
    assert len(figures) >= 4


def test_three_rpr_plans_cross_connected_cells(innocenti) -> None:
    figures = _check_tasks(innocenti, INNOCENTI_3RPR, _tasks(innocenti, 4, 3, 2))
    assert len(figures) >= 3
    seam = [[6.825, 14.688, 3.0], [7.325, 15.188, -3.0]]  # phi across +-pi: the short way
    ans = point_to_point(innocenti, seam, plan={})
    check_plan(INNOCENTI_3RPR, ans)
    phi = np.array([p["pose"][2] for p in ans["plan"]["points"]])
    assert phi[0] == 3.0 and np.isclose(phi[-1], -3.0 + 2 * np.pi) and np.abs(np.diff(phi)).max() < 0.01


def test_three_rrr_plans_wrap_the_turn(rrr) -> None:
    """The symmetric 3-RRR: full-turn joints, unwrapped along the plans (a joint crossing its seam
    at +-pi runs on past it, by steps of at most 0.01, not back round)."""
    tasks = _tasks(rrr, 5, 4, 5)
    figures = _check_tasks(rrr, RRR_SYMMETRIC, tasks)
    assert len(figures) >= 4
    beyond = 0
    for task in tasks:
        ans = point_to_point(rrr, task, plan={})
        if ans["plan"] is not None:
            q = np.array([p["positions"] for p in ans["plan"]["points"]])
            beyond += int(((q < -np.pi) | (q >= np.pi)).any())
    assert beyond >= 1


def test_part_face_poses_are_valid_and_shared(innocenti) -> None:
    """The valid pose on the face two connected parts share (a part's corner K where it lies on
    the face, else one evaluated): valid with the aspect's sign by the reference, in both boxes."""
    from plan_checker import Design, configuration_report, solve

    from region_engine.tasks.plan_cells import aspect_cells, nearest_copy, periods

    d = Design(INNOCENTI_3RPR)
    for a in range(len(innocenti.aspects)):
        cells = aspect_cells(innocenti, a)
        g = cells.graph
        if len(g.face_key) == 0:
            continue
        u, v, pose = g.face_key // g.n, g.face_key % g.n, g.face_pose
        assert cells.part[u].all() and cells.part[v].all()
        shift = nearest_copy(cells.centre[u], cells.centre[v], periods(innocenti)) - cells.centre[v]
        for lo, hi in ((cells.lo[u], cells.hi[u]), (cells.lo[v] + shift, cells.hi[v] + shift)):  # v in u's frame
            slop = 1e-12 * (1 + np.abs(pose))  # a shared face's bounds, as two leaves round them
            assert np.all((lo - slop <= pose) & (pose <= hi + slop))
        name = "".join("+" if s > 0 else "-" for s in innocenti.modes[cells.sheet])
        joints, valid = solve(d, pose, name)
        assert valid.all() and (configuration_report(d, pose, joints)["det"] == cells.sign).all()
        return
    raise AssertionError("no aspect with joined parts")
