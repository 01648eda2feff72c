"""Full-turn joints are periodic: limits of width 2 pi are no limit, wherever the seam lies.

The counts are checked against the joint-space reference on a torus (tests/reference.py),
and that reference against a workspace grid (which has no seam at all).
"""

from __future__ import annotations

import numpy as np
import pytest
from reference import Design, JointReference, joint_space_classes, workspace_components, workspace_grid

from region_engine import build_model, design_from_dict
from region_engine.mechanisms.intervals import interval_in_limits, joint_in_limits
from region_engine.mechanisms.mechanism import ALL, PARTIAL
from region_engine.tasks.continuous import continuous
from region_engine.tasks.curves import segment
from region_engine.tasks.point_to_point import point_to_point

PI = np.pi
SEAMS = {"-pi": [-PI, PI], "0": [0.0, 2 * PI], "-pi/2": [-PI / 2, 1.5 * PI]}


def full_turn_design(lim: list[float]) -> dict:
    return {
        "kind": "five-bar",
        "bases": [[0, 0], [7, 0]],
        "proximal": [8, 8],
        "distal": [5, 5],
        "joint_limits": [lim] * 2,
    }


def per_class(model) -> dict:
    out: dict = {}
    for a in model.aspects:
        out[(a.sign, a.mode)] = out.get((a.sign, a.mode), 0) + 1
    return out


@pytest.fixture(scope="module")
def models():
    return {k: build_model(design_from_dict(full_turn_design(lim)), depth=9) for k, lim in SEAMS.items()}


def test_torus_reference_agrees_with_a_workspace_grid():
    """The reference itself: the torus count equals the seamless workspace grid's, per class."""
    des = Design.of(full_turn_design(SEAMS["-pi"]))
    torus = {k: v for k, v in joint_space_classes(des, n=600).items() if v}
    grid = workspace_grid(des, (np.array([-6.0, -13.0]), np.array([13.0, 13.0])), 0.03)
    ws: dict = {}
    for c in workspace_components(grid):
        ws[(c["sign"], c["mode"])] = ws.get((c["sign"], c["mode"]), 0) + 1
    assert torus == ws
    assert sum(torus.values()) == 10  # also Caro et al. (2014) for q in [-pi, pi]^2
    for lim in SEAMS.values():  # wherever the seam is cut
        assert {k: v for k, v in joint_space_classes(Design.of(full_turn_design(lim)), n=600).items() if v} == torus


def test_counts_match_the_reference_for_every_seam(models):
    des = Design.of(full_turn_design(SEAMS["-pi"]))
    ref = {k: v for k, v in joint_space_classes(des, n=600).items() if v}
    jr = JointReference(des, n=600)
    n_regions = 2 * len(np.unique(jr.domain[jr.domain > 0]))
    for key, model in models.items():
        assert per_class(model) == ref, key
        assert len(model.aspects) == 10 and len(model.regions) == n_regions == 2, key


def test_equivalent_intervals_give_the_same_cells_and_areas(models):
    base = models["-pi"]
    for key, model in models.items():
        assert np.allclose(model.box[0], base.box[0]) and np.allclose(model.box[1], base.box[1]), key
        for t0, t1 in zip(base.trees, model.trees, strict=True):
            assert np.array_equal(t0.label, t1.label) and np.array_equal(t0.index, t1.index), key
        mine = [(a.sign, a.mode, round(a.area_inner, 9)) for a in model.aspects]
        assert mine == [(a.sign, a.mode, round(a.area_inner, 9)) for a in base.aspects], key
        assert [r.area_inner for r in model.regions] == pytest.approx([r.area_inner for r in base.regions])


def _check_joints(model, points, joints):
    mech = model.mechanism
    p, q = np.asarray(points, float).reshape(-1, 2), np.asarray(joints, float).reshape(-1, 2)
    assert np.abs(mech.constraints(p, q)).max() < 1e-9
    lo = mech.joint_limits[:, 0]
    assert np.all((q >= lo) & (q < lo + 2 * PI))  # reported inside [lo, lo + 2 pi)


def test_equivalent_intervals_give_the_same_answers(models):
    rng = np.random.default_rng(5)
    pts = rng.uniform([-6, -13], [13, 13], (40, 2))
    answers = {}
    for key, model in models.items():
        out = []
        for i in range(0, 40, 2):
            r = point_to_point(model, pts[i : i + 2])
            out.append((r["feasible"], r["region"]))
            for w in r["witnesses"]:
                _check_joints(model, w["point"], w["joints"])
            for pair in r["branch_changes"]:
                for ch in pair["changes"]:
                    _check_joints(model, ch["via"]["point"], ch["via"]["joints"])
        answers[key] = out
    assert answers["0"] == answers["-pi"] == answers["-pi/2"]
    assert any(f for f, _ in answers["0"]) and not all(f for f, _ in answers["0"])


def test_a_segment_across_the_seam_is_tracked(models):
    """Issue 10's repro: theta2 passes -180 deg at t = 0.808; no wall there for a full turn."""
    seen = set()
    for key, model in models.items():
        r = continuous(model, segment([-2.22, -5.6851], [-0.53, -4.8346]), samples=11)
        assert r["feasible"], key
        feasible_modes = {m["working_mode"] for m in r["modes"] if m["feasible"]}
        assert feasible_modes == {"++", "-+"}, key
        seen.add((r["aspect"], r["working_mode"]))
        for w in r["witnesses"]:
            _check_joints(model, w["point"], w["joints"])
    assert len(seen) == 1


def test_point_wise_limits_and_intervals_across_the_seam():
    theta = np.array([PI - 1e-13, PI, PI + 1e-13, -PI - 1e-13, 3.0, -3.0])
    for lo, hi in ([-PI, PI], [-PI, -PI + 2 * PI - 5e-10], [0.0, 2 * PI]):
        rep, ok = joint_in_limits(theta, lo, hi, 1e-12)
        assert ok.all() and np.all((rep >= lo) & (rep < lo + 2 * PI))
        assert np.allclose(np.exp(1j * rep), np.exp(1j * theta))
        # an interval that wraps past lo + 2 pi is inside a full turn, not partial
        status = interval_in_limits(
            np.array([lo + 2 * PI - 0.1, lo - 0.1]), np.array([lo + 2 * PI + 0.1, lo + 0.1]), lo, hi
        )
        assert (status == ALL).all()
    # a limit just short of a full turn (by more than the tolerance) keeps its wall
    status = interval_in_limits(np.array([PI - 0.1]), np.array([PI + 0.1]), -PI, PI - 1e-3)
    assert (status == PARTIAL).all()
    assert not joint_in_limits(np.array([PI - 1e-4]), -PI, PI - 1e-3, 1e-12)[1].any()


def test_thin_tails_join_their_aspect_at_depth_11():
    """At depth 11 the full-turn design's sheet +- shows 3-cell pieces of a sliver between
    leg 1's inner reach circle and det A = 0, cut off by boundary cells (14 aspects instead
    of 10). Refining the boundary cells around them proves them part of their aspect."""
    from region_engine.paving.labels import label_cells
    from region_engine.paving.tree import build_tree
    from region_engine.regions.aspects import sheet_components

    des = full_turn_design(SEAMS["-pi"])
    mech = design_from_dict(des)
    mode = (1, -1)
    lo, hi = mech.workspace_box()
    tree = build_tree(lambda a, b: label_cells(mech.enclose(a, b, mode)), lo, hi, 11)
    comps = sheet_components(mech, mode, tree)
    ref = joint_space_classes(Design.of(des), n=600)
    mine = {s: sum(1 for sign, _, _ in comps if sign == s) for s in (1, -1)}
    assert mine == {1: ref[(1, mode)], -1: ref[(-1, mode)]}
    assert min(len(ids) for _, ids, _ in comps) > 100
