"""The 3-RRR (tests/reference3.py's RRR_LIMITED: unequal legs, joint and orientation limits):
kinematics and enclosures in all eight working modes, aspects and volumes against the grid
reference, transitions verified on the serial singularity with the reference's own kinematics,
point-to-point tasks with branch changes, and design validation."""

from __future__ import annotations

import numpy as np
import pytest
import reference3 as ref
from three_dof_checks import (
    assert_transition_holds,
    enclosure_errors,
    engine_classes,
    false_inside,
    kinematics_errors,
    reference_classes,
)

from region_engine import DesignError, build_model, design_from_dict
from region_engine.mechanisms.mechanism import mode_name
from region_engine.tasks.continuous import continuous
from region_engine.tasks.curves import make_curve
from region_engine.tasks.locate import locate
from region_engine.tasks.point_to_point import point_to_point

DESIGN = ref.RRR_LIMITED
DEPTH = 6


@pytest.fixture(scope="module")
def mech():
    return design_from_dict(DESIGN)


@pytest.fixture(scope="module")
def model(mech):
    return build_model(mech, DEPTH)


def test_modes_and_kinematics_agree_with_the_reference(mech):
    assert [mode_name(m) for m in mech.modes] == list(ref.MODES_3RRR)
    assert mech.periodic == (False, False, False)
    rng = np.random.default_rng(0)
    assert kinematics_errors(mech, DESIGN, rng) == 0
    lo, hi = mech.workspace_box()
    pts = lo + rng.random((3000, 3)) * (hi - lo)
    for mode in mech.modes:
        ik = mech.inverse_kinematics(pts, mode)
        ok = ik.reach.all(axis=1)
        assert (mech.branch_signs(pts[ok], ik.joints[ok]) == np.asarray(mode)).all()
        assert (np.sign(mech.b_diag(pts[ok], ik.joints[ok])) == -np.asarray(mode)).all()
        theirs = ref.inverse_kinematics(DESIGN, pts, mode_name(mode))["joints"]
        diff = np.angle(np.exp(1j * (ik.joints[ok] - theirs[ok])))
        assert np.abs(diff).max() < 1e-9


def test_all_modes_at_once_is_each_mode_s_kinematics(mech):
    """all_modes (one pass for the eight modes, distal directions by the angle sum) against the
    per-mode inverse kinematics and det A of the joints it gives, on both 3-RRR designs."""
    rng = np.random.default_rng(3)
    for m in (mech, design_from_dict(ref.RRR_SYMMETRIC)):
        lo, hi = m.workspace_box()
        pts = lo - 1 + rng.random((3000, 3)) * (hi - lo + 2)
        pts[0, :2] = m.bases[0] - m.plat.attachment(pts[:1])[0][0, 0] + pts[0, :2]  # B_1 = A_1: r = 0
        iks, dets = m.all_modes(pts)
        for ik, mode, d in zip(iks, m.modes, dets, strict=True):
            one = m.inverse_kinematics(pts, mode)
            assert np.array_equal(ik.reach, one.reach) and np.array_equal(ik.valid, one.valid)
            assert np.array_equal(ik.joints, one.joints, equal_nan=True)
            ok = ik.reach.all(axis=1)
            assert np.allclose(d[ok], m.det_a(pts[ok], ik.joints[ok]), rtol=1e-9, atol=1e-9 * m.det_tolerance)
            assert np.isnan(d[~ok]).all()


def test_enclosures_are_sound(mech):
    assert enclosure_errors(mech, DESIGN, np.random.default_rng(1), k=800) == 0


@pytest.mark.slow
def test_no_false_inside(model):
    assert false_inside(model, DESIGN, np.random.default_rng(2)) == 0


@pytest.mark.slow
def test_aspects_against_the_grid(model):
    """Every class (mode, det A sign) of the grid has an aspect over 1% of the workspace and vice
    versa; at this CI depth a thin neck may still split a grid component, so counts are at least
    the grid's, the class volumes agree within 3%, and classes with equal counts agree per aspect
    within 2% (the estimate of a thin aspect at depth 6 is that coarse; equal counts and volumes
    within 1% at depth 7: benchmarks/three_dof.py)."""
    mine = engine_classes(model)
    theirs, total = reference_classes(DESIGN, 64)
    assert model.volumes["workspace"]["estimate"] == pytest.approx(total, rel=0.01)
    assert set(mine) == set(theirs)
    for k, vols in mine.items():
        assert len(vols) >= len(theirs[k])
        if len(vols) == len(theirs[k]):
            assert np.allclose(vols, theirs[k], rtol=0.02), (k, vols, theirs[k])
    for k in theirs:
        every = [
            v["estimate"]
            for a, v in zip(model.aspects, model.volumes["aspects"], strict=True)
            if (mode_name(a.mode), "+" if a.sign > 0 else "-") == k
        ]
        big = [v for v in every if v >= 0.002 * total]
        assert sum(big) == pytest.approx(sum(theirs[k]), rel=0.03), k


@pytest.mark.slow
def test_transitions_are_on_the_serial_singularity(model):
    """Each transition configuration, checked with the reference's kinematics (three_dof_checks)."""
    assert model.transitions
    for t in model.transitions:
        assert_transition_holds(model, DESIGN, t)


@pytest.mark.slow
def test_point_to_point_changes_branch_through_verified_transitions(model):
    """Two poses deep in two aspects of one region, in different working modes: feasible, with
    the minimal number of branch changes; every change's configuration is on its leg's singularity."""
    lo, hi = ref.default_box(DESIGN)
    grid = ref.pose_grid(DESIGN, tuple((hi - lo) / 48))
    comps = {(c["mode"], c["sign"]): c for c in ref.components(grid) if c["volume"] > 5}
    poses = [c["pose"] for c in comps.values()]
    locs = [locate(model, np.asarray([p])) for p in poses]

    def pick() -> tuple[int, int, int]:
        """(start pose, its mode, end pose): the end has configurations in the start's region
        but none in the start's aspect, so at least one branch change is needed."""
        for i, li in enumerate(locs):
            for s0 in np.flatnonzero(li.aspect[0] >= 0):
                a0 = li.aspect[0, s0]
                for j, lj in enumerate(locs):
                    mine = [a for a in lj.aspect[0] if a >= 0]
                    if a0 not in mine and any(model.region_of[a] == model.region_of[a0] for a in mine):
                        return i, int(s0), j
        raise AssertionError("no such pair of poses")

    i, s0, j = pick()
    p0, p1, loc0 = poses[i], poses[j], locs[i]
    res = point_to_point(model, [p0, p1], start=loc0.joints[0, s0].tolist())
    assert res["total_branch_changes"] >= 1
    assert res["feasible"]
    ids = [model.aspect_index(w["aspect"]) for w in res["witnesses"]]
    assert res["total_branch_changes"] == sum(c["count"] for c in res["branch_changes"])
    assert [c["count"] for c in res["branch_changes"]] == [model.distance[ids[0], ids[1]]]
    for c in res["branch_changes"]:  # each change flips one leg's sign, from the witness's mode on
        mode = list(res["witnesses"][c["from_index"]]["working_mode"])
        for step in c["changes"]:
            assert mode[step["leg"] - 1] == step["from"]
            mode[step["leg"] - 1] = step["to"]
        assert "".join(mode) == res["witnesses"][c["to_index"]]["working_mode"]
    for change in res["branch_changes"]:
        for step in change["changes"]:
            pose = np.asarray(step["via"]["point"])[None]
            leg = step["leg"] - 1
            b_pt = ref.platform_points(DESIGN, pose)[0, leg]
            rr = np.hypot(*(b_pt - np.asarray(DESIGN["bases"][leg])))
            a, b = DESIGN["proximal"][leg], DESIGN["distal"][leg]
            assert min(abs(rr - a - b), abs(rr - abs(a - b))) < 1e-6
    for w in res["witnesses"]:
        sign = ref.exact_sign(DESIGN, np.asarray(w["point"])[None], w["working_mode"])[0]
        assert sign == (1 if w["det_a_sign"] == "+" else -1)


@pytest.mark.slow
def test_orientation_limit_stops_a_continuous_task(model):
    lo, hi = ref.default_box(DESIGN)
    grid = ref.pose_grid(DESIGN, tuple((hi - lo) / 48))
    c = max(ref.components(grid), key=lambda c: c["volume"])
    x, y, phi = c["pose"]
    curve = make_curve({"type": "parametric", "x": f"{x}", "y": f"{y}", "phi": f"{phi} + 4 * t"}, dim=3)
    res = continuous(model, curve)
    assert not res["feasible"]  # phi leaves [-1.5, 1.5]
    mode = next(m for m in res["modes"] if m["working_mode"] == c["mode"])
    assert mode["fails_at"] is not None and mode["fails_at"] <= (1.5 - phi) / 4 + 1e-6


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"proximal": [6, -1, 5]}, "proximal", "greater than 0"),
        ({"joint_limits": [[0, 7], [0, 3], [0, 3]]}, "joint_limits", "full turn"),
        ({"joint_limits": [[3, 0], [0, 3], [0, 3]]}, "joint_limits", "empty limits"),
        ({"joint_limits": [[1e6, 1e6 + 1], [0, 3], [0, 3]]}, "joint_limits", "within [-1000, 1000]"),
        ({"joint_limits": [[0, 0.001], [0, 0.001], [0, 0.001]]}, "joint_limits", "no pose is reachable"),
        ({"platform": [[0, 0], [1, 0], [2, 0]]}, "platform", "collinear"),
        ({"bases": [[0, 0], [12, 0], [0, 0]]}, "bases", "coincide"),
        ({"distal": [4.5, 5]}, "distal", ""),
    ],
)
def test_bad_designs_name_the_field(change, field, words):
    with pytest.raises(DesignError) as exc:
        design_from_dict({**DESIGN, **change})
    assert exc.value.field.startswith(field)
    assert words in exc.value.reason


def test_full_turn_joints_have_no_limit():
    mech = design_from_dict({**ref.RRR_SYMMETRIC})
    assert mech.periodic == (False, False, True)
    lo, hi = mech.workspace_box()
    pts = lo + np.random.default_rng(3).random((2000, 3)) * (hi - lo)
    for mode in mech.modes:
        ik = mech.inverse_kinematics(pts, mode)
        assert np.array_equal(ik.in_limits, ik.reach)


def test_enclose_modes_is_enclose_of_each_box_in_its_mode():
    """One call over boxes of all eight modes equals `enclose` per mode, array for array."""
    mech = design_from_dict(DESIGN)
    rng = np.random.default_rng(3)
    lo0, hi0 = mech.workspace_box()
    centre = rng.uniform(lo0, hi0, (4000, 3))
    half = rng.uniform(0, 0.05, (4000, 3)) * (hi0 - lo0)
    lo, hi = centre - half, centre + half
    which = rng.integers(0, len(mech.modes), len(lo))
    modes = np.asarray(mech.modes)[which]
    together = mech.enclose_modes(lo, hi, modes)
    for m, mode in enumerate(mech.modes):
        mine = which == m
        alone = mech.enclose(lo[mine], hi[mine], mode)
        for field in ("reach", "limits", "det_sign"):
            assert np.array_equal(getattr(together, field)[mine], getattr(alone, field)), (mode, field)


@pytest.mark.slow
def test_plan_through_a_leg_folded_onto_its_base(model):
    """A task whose one branch change is leg 3 folded onto its base (a = b, B_3 = A_3: a join found in
    joint space): its motion plan passes straight through the fold and keeps the six rules (checked
    with the tests' own kinematics, tests/plan_checker.py)."""
    from plan_checker import check_plan

    task = [[5.1395, 6.4517, -1.2994], [8.8726, 3.8632, 1.4233]]
    ans = point_to_point(model, task, plan={})
    (change,) = [c for bc in ans["branch_changes"] for c in bc["changes"]]
    via = np.asarray(change["via"]["point"])
    b3 = model.mechanism.plat.attachment_of(via[None], 2)[0]
    assert change["leg"] == 3 and np.linalg.norm(b3 - model.mechanism.bases[2]) < 1e-9
    figures = check_plan(DESIGN, ans)
    assert figures["mode_changes"] == 1
    at = next(p for p in ans["plan"]["points"] if p["working_mode"] != ans["plan"]["points"][0]["working_mode"])
    assert np.allclose(at["pose"], via) and np.allclose(at["positions"], change["via"]["joints"])


def test_plan_graph_takes_the_necks_only_between_pieces(model):
    """An aspect whose cells are in pieces that only its necks' refined boxes join: a path within
    one piece is searched without those boxes, one between pieces with them (the same leaf nodes),
    and that path's steps are valid with the aspect's sign by the tests' own kinematics."""
    from region_engine.tasks.plan_cells import aspect_cells, graph_for

    for a in range(len(model.aspects)):
        cells = aspect_cells(model, a)
        count, piece = cells.graph.components()
        if count < 2:
            continue
        necked = aspect_cells(model, a, necks=True)
        if necked.graph.components()[0] == count:
            continue
        assert necked.necks and np.array_equal(necked.leaf, cells.leaf)
        inside = np.flatnonzero(~cells.part)
        u = int(inside[0])
        other = inside[piece[inside] != piece[u]]
        joined = necked.graph.components()[1]
        v = int(other[joined[other] == joined[u]][0])
        same = int(inside[(piece[inside] == piece[u]) & (inside != u)][0])
        assert not graph_for(model, a, u, same).necks and graph_for(model, a, u, v).necks
        _assert_valid_path(model, necked, a, u, v)
        return
    raise AssertionError("no aspect whose pieces only necks join")


def _assert_valid_path(model, graph, a: int, u: int, v: int) -> None:
    """A path in the aspect's graph between nodes u and v is found, and its steps are valid with
    the aspect's sign by the tests' own kinematics."""
    import time

    from plan_checker import Design, configuration_report, solve

    from region_engine.tasks.plan_path import End, path_in_aspect

    ends = [End(graph.centre[n], n, None) for n in (u, v)]
    way = path_in_aspect(model, graph, *ends, time.monotonic() + 60)
    t = np.linspace(0, 1, 21)
    poses = (way[:-1, None] + t[None, :, None] * np.diff(way, axis=0)[:, None]).reshape(-1, 3)
    d, asp = Design(DESIGN), model.aspects[a]
    joints, valid = solve(d, poses, mode_name(model.modes[asp.sheet]))
    assert valid.all() and (configuration_report(d, poses, joints)["det"] == asp.sign).all()


@pytest.mark.slow
def test_plan_graph_proves_the_necks_again_where_the_kept_ones_leave_its_ends_apart(model):
    """An aspect whose graph's pieces the build's kept neck boxes do not join (the build's
    components before its necks are not the plan graph's pieces): between those pieces the graph
    with the necks proven again too is taken (NECKS_AGAIN), and its path is valid."""
    from region_engine.tasks.plan_cells import NECKS_AGAIN, aspect_cells, graph_for

    for a in range(len(model.aspects)):
        cells = aspect_cells(model, a)
        if cells.graph.components()[0] < 2:
            continue
        kept = aspect_cells(model, a, necks=True).graph.components()[1]
        if len(np.unique(kept[: len(cells.leaf)])) < 2:
            continue  # the kept boxes join its pieces
        full = aspect_cells(model, a, necks=NECKS_AGAIN)
        joined = full.graph.components()[1]
        inside = np.flatnonzero(~cells.part)
        for u in inside:
            other = inside[(kept[inside] != kept[u]) & (joined[inside] == joined[u])]
            if len(other):
                v = int(other[0])
                assert graph_for(model, a, int(u), v).necks == NECKS_AGAIN
                _assert_valid_path(model, full, a, int(u), v)
                return
    raise AssertionError("no aspect whose kept necks leave pieces apart that proving them again joins")


@pytest.mark.slow
def test_kept_neck_boxes_join_what_proving_them_again_joins(model):
    """The build keeps its neck proofs' inside children (RegionModel.neck_boxes): for every aspect
    whose graph is in pieces, the graph with the kept boxes and those proven again joins every
    pair of leaves that proving them again alone (the version before: neck_boxes=()) joins, and
    the graph with the kept boxes alone joins a subset of those with them all; its edges through
    the boxes are those of their touching closed boxes looked up again (the kept links); every kept
    box the graph takes holds, at 5 random poses, a configuration of the sheet with the aspect's
    sign by the reference."""
    from dataclasses import replace

    from region_engine.regions.kept_necks import touching_boxes
    from region_engine.tasks.plan_cells import NECKS_AGAIN, aspect_cells

    assert len(model.neck_boxes) == len(model.trees) and sum(len(k.level) for k in model.neck_boxes)
    again = replace(model, neck_boxes=())
    rng = np.random.default_rng(3)
    took = 0
    for a, asp in enumerate(model.aspects):
        cells = aspect_cells(model, a)
        if cells.graph.components()[0] < 2:
            continue
        n = len(cells.leaf)
        kept, full = aspect_cells(model, a, necks=True), aspect_cells(model, a, necks=NECKS_AGAIN)
        before = aspect_cells(again, a, necks=True)
        assert kept.necks is True and full.necks == NECKS_AGAIN and before.necks is True
        labels = [g.graph.components()[1][:n] for g in (kept, full, before)]
        for finer, coarser in ((labels[2], labels[1]), (labels[0], labels[1])):
            pairs = np.unique(np.stack([finer, coarser], axis=1), axis=0)
            assert len(np.unique(pairs[:, 0])) == len(pairs)  # each finer piece within one coarser one
        lo, hi = kept.lo[n:], kept.hi[n:]
        if len(lo) == 0:
            continue
        tree = model.trees[asp.sheet]
        level = np.rint(np.log2((tree.box_hi - tree.box_lo)[0] / (hi - lo)[:, 0])).astype(np.int64)
        index = np.rint((lo - tree.box_lo) / (hi - lo)).astype(np.int64)
        kid, other = touching_boxes(tree, cells.leaf, level, index)
        ok = ~((other < n) & cells.part[np.minimum(other, n - 1)]) & (other != n + kid)
        want = {(min(a, b), max(a, b)) for a, b in zip((n + kid)[ok].tolist(), other[ok].tolist(), strict=True)}
        u, v, _ = kept.graph.edges()
        assert {(a, b) for a, b in zip(u.tolist(), v.tolist(), strict=True) if b >= n} == want
        took += len(lo)
        pick = rng.choice(len(lo), min(len(lo), 200), replace=False)
        poses = (lo[pick, None] + rng.random((len(pick), 5, 3)) * (hi - lo)[pick, None]).reshape(-1, 3)
        assert (ref.exact_sign(DESIGN, poses, mode_name(asp.mode)) == asp.sign).all()
    assert took
