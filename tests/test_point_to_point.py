"""Point-to-point answers: witnesses are true, feasibility and minimal branch changes
agree with the independent joint-space reference."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from reference import Design, JointReference

from region_engine import locate, parse_mode
from region_engine.errors import QueryError
from region_engine.mechanisms.five_bar import PAPER_DESIGN
from region_engine.tasks.point_to_point import point_to_point


@pytest.fixture(scope="module")
def ref():
    return JointReference(Design.of(PAPER_DESIGN))


@pytest.fixture(scope="module")
def robust_points(paper_model, ref):
    """Random workspace points whose configurations all sit well inside their classes."""
    rng = np.random.default_rng(5)
    pts = rng.uniform(*paper_model.box, size=(6000, 2))
    confs = ref.configurations(pts)
    keep = [i for i, c in enumerate(confs) if c and all(r for _, _, r in c)]
    loc = locate(paper_model, pts[keep])
    ok = (loc.valid.sum(axis=1) == (loc.aspect >= 0).sum(axis=1)) & np.array(
        [len(confs[i]) for i in keep]
    ) == loc.valid.sum(axis=1)
    keep = [k for k, good in zip(keep, ok, strict=True) if good]
    return pts[keep], [confs[i] for i in keep]


def check_witnesses(model, result):
    mech = model.mechanism
    for w in result["witnesses"]:
        p, q = np.asarray([w["point"]]), np.asarray([w["joints"]])
        assert np.abs(mech.constraints(p, q)).max() < 1e-9
        lo, hi = mech.joint_limits.T
        assert np.all((q[0] >= lo - 1e-12) & (q[0] <= hi + 1e-12))
        assert np.sign(mech.det_a(p, q)[0]) == (1 if w["det_a_sign"] == "+" else -1)
        assert tuple(mech.branch_signs(p, q)[0]) == parse_mode(w["working_mode"])
        asp = next(a for a in model.aspects if a.id == w["aspect"])
        assert asp.mode == parse_mode(w["working_mode"]) and asp.region == result["region"]
    for pair in result["branch_changes"]:
        assert pair["count"] == len(pair["changes"])
        for ch in pair["changes"]:
            p, q = np.asarray([ch["via"]["point"]]), np.asarray([ch["via"]["joints"]])
            leg = ch["leg"] - 1
            assert np.abs(mech.constraints(p, q)).max() < 1e-9
            assert abs(mech.b_diag(p, q)[0, leg]) < 1e-6 * 2 * mech.proximal[leg] * mech.distal[leg]
            region = next(r for r in model.regions if r.id == result["region"])
            assert np.sign(mech.det_a(p, q)[0]) == region.sign
            assert ch["from"] != ch["to"]


def reference_answer(ref, confs):
    """Brute force over every choice of configuration: feasibility and fewest changes."""
    best = None
    for choice in itertools.product(*confs):
        if len({c[0] for c in choice}) != 1:
            continue
        cost = sum(ref.distance[a[1], b[1]] for a, b in itertools.pairwise(choice))
        best = cost if best is None else min(best, cost)
    return best


def test_random_point_sets_against_reference(paper_model, ref, robust_points):
    pts, confs = robust_points
    rng = np.random.default_rng(9)
    feasible = 0
    for _ in range(300):
        k = int(rng.integers(2, 5))
        idx = rng.choice(len(pts), size=k, replace=False)
        result = point_to_point(paper_model, pts[idx])
        expected = reference_answer(ref, [confs[i] for i in idx])
        assert result["feasible"] == (expected is not None)
        if expected is None:
            assert result["diagnostics"]["longest_feasible_prefix"] < k
            continue
        feasible += 1
        assert result["total_branch_changes"] == expected
        assert sum(p["count"] for p in result["branch_changes"]) == expected
        check_witnesses(paper_model, result)
    assert feasible > 100


def test_same_working_mode_can_need_two_changes(paper_model, ref):
    """T3 and T4 share working mode -+ and sign +, yet lie two crossings apart: a point
    whose only N1 configuration is in T3, then one whose only N1 configuration is in T4,
    starting in T3, needs two branch changes although both witnesses are in mode -+."""
    t3, t4 = paper_model.aspect_index("T3"), paper_model.aspect_index("T4")
    assert paper_model.aspects[t3].mode == paper_model.aspects[t4].mode
    rng = np.random.default_rng(2)
    pts = rng.uniform(*paper_model.box, size=(20000, 2))
    loc = locate(paper_model, pts)
    n1 = (loc.aspect >= 0) & (paper_model.region_of[np.maximum(loc.aspect, 0)] == 0)

    def only(a):
        return np.flatnonzero((n1.sum(axis=1) == 1) & ((loc.aspect == a) & n1).any(axis=1) & loc.certified.any(axis=1))

    p, q = pts[only(t3)[0]], pts[only(t4)[0]]
    s = paper_model.aspects[t3].sheet
    start = loc.joints[only(t3)[0], s]
    result = point_to_point(paper_model, [p, q], start=start.tolist())
    assert result["feasible"] and result["region"] == "N1"
    a, b = result["witnesses"]
    assert (a["aspect"], b["aspect"]) == ("T3", "T4")
    assert a["working_mode"] == b["working_mode"] == "-+"
    assert result["total_branch_changes"] == 2
    legs = [c["leg"] for c in result["branch_changes"][0]["changes"]]
    assert sorted(legs) == [1, 1] or len(set(legs)) == 2
    # the reference agrees: from the start configuration's aspect, the fewest changes is 2
    first = [c for c in ref.configurations(np.asarray([p]))[0] if ref.modes[c[1]] == (-1, 1) and c[0][0] == 1]
    expected = reference_answer(ref, [first, ref.configurations(np.asarray([q]))[0]])
    assert expected == 2
    check_witnesses(paper_model, result)


def test_points_in_one_aspect_need_no_change(paper_model):
    ids = np.flatnonzero(paper_model.aspect_of[0] == 0)[::500]
    lo, hi = paper_model.trees[0].bounds(ids)
    result = point_to_point(paper_model, 0.5 * (lo + hi))
    assert result["feasible"] and result["total_branch_changes"] == 0


def test_infeasible_explains(paper_model):
    n1_only = n2_only = None
    rng = np.random.default_rng(1)
    pts = rng.uniform(*paper_model.box, size=(3000, 2))
    loc = locate(paper_model, pts)
    reg = np.where(loc.aspect >= 0, paper_model.region_of[np.maximum(loc.aspect, 0)], -1)
    for i, row in enumerate(reg):
        s = set(row[row >= 0].tolist())
        if s == {0} and n1_only is None:
            n1_only = pts[i]
        if s == {1} and n2_only is None:
            n2_only = pts[i]
    result = point_to_point(paper_model, [n1_only, n2_only, [50, 50]])
    assert not result["feasible"] and result["region"] is None
    d = result["diagnostics"]
    assert d["outside_workspace"] == [2]
    assert d["regions_per_point"] == [["N1"], ["N2"], []]
    assert d["longest_feasible_prefix"] == 1


def test_start_configuration_is_honoured(paper_model):
    pts = np.array([[3.5, 8.0], [1.0, 10.0]])
    loc = locate(paper_model, pts)
    for s in np.flatnonzero(loc.valid[0]):
        result = point_to_point(paper_model, pts, start=loc.joints[0, s].tolist())
        assert np.allclose(result["witnesses"][0]["joints"], loc.joints[0, s])
    with pytest.raises(QueryError) as exc:
        point_to_point(paper_model, pts, start=[0.1, 0.1])
    assert exc.value.field == "start.joints"


@pytest.mark.parametrize(
    ("points", "words"),
    [
        ([], "at least one"),
        ([[1, 2, 3]], "2 coordinates"),
        ([[float("nan"), 1]], "finite"),
        ("abc", "numeric"),
        ([[1, "x"]], "numeric"),
        ([[0, 0]] * 10_001, "more than 10000"),
    ],
)
def test_bad_points(paper_model, points, words):
    with pytest.raises(QueryError) as exc:
        point_to_point(paper_model, points)
    assert exc.value.field == "points" and words in exc.value.reason
