"""Continuous answers against dense sampling with the tests' own kinematics."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from reference import Design, _circle_meet, _cross

from region_engine import parse_mode
from region_engine.errors import QueryError
from region_engine.mechanisms.five_bar import PAPER_DESIGN
from region_engine.tasks.continuous import continuous
from region_engine.tasks.curves import make_curve
from region_engine.tasks.point_to_point import point_to_point

DES = Design.of(PAPER_DESIGN)


def sampled_ok(points: np.ndarray, mode: tuple[int, int]) -> np.ndarray:
    """Per point: valid in this mode; returns the det sign (0 where not valid)."""
    elbows, ok = [], np.ones(len(points), bool)
    for j in range(2):
        e, okj = _circle_meet(DES.bases[j], DES.proximal[j], points, DES.distal[j], -mode[j])
        th = np.arctan2(e[:, 1] - DES.bases[j][1], e[:, 0] - DES.bases[j][0])
        lo, hi = DES.limits[j]
        ok &= okj & (lo + np.mod(th - lo, 2 * np.pi) <= hi)
        elbows.append(e)
    return np.where(ok, np.sign(_cross(points - elbows[0], points - elbows[1])), 0)


def random_curves(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        if rng.uniform() < 0.6:
            a = rng.uniform([-4, -3], [11, 12])
            yield {"type": "segment", "start": a.tolist(), "end": (a + rng.normal(0, 2.5, 2)).tolist()}
        else:
            a0 = rng.uniform(-np.pi, np.pi)
            yield {
                "type": "arc",
                "center": rng.uniform([0, 2], [7, 10]).tolist(),
                "radius": float(rng.uniform(0.3, 4)),
                "start_angle": a0,
                "end_angle": a0 + float(rng.uniform(-4, 4)),
            }


@pytest.mark.slow
def test_mode_feasibility_matches_dense_sampling(paper_model):
    ts = np.linspace(0, 1, 20001)
    agree = feasible = 0
    for spec in random_curves(80, 3):
        curve = make_curve(spec)
        result = continuous(paper_model, curve)
        pts = curve.at(ts)
        for report in result["modes"]:
            sign = sampled_ok(pts, parse_mode(report["working_mode"]))
            sampled = bool((sign != 0).all() and len(np.unique(sign)) == 1)
            if report["feasible"]:
                assert sampled, (spec, report)  # a proof can never be contradicted by a sample
                feasible += 1
            elif sampled:
                # the engine found what sampling stepped over: the failure must be real
                t = report["fails_at"]
                near = curve.at(np.linspace(max(0, t - 1e-6), min(1, t + 1e-6), 2001))
                s2 = sampled_ok(near, parse_mode(report["working_mode"]))
                assert (s2 == 0).any() or len(np.unique(s2)) > 1 or report["reason"] == "serial-singularity", (
                    spec,
                    report,
                )
            else:
                # first failure: sampled valid up to fails_at, and the reference fails right after it
                t = report["fails_at"]
                before = ts < t - 1e-6
                if before.any() and t > 0:
                    assert (sign[before] != 0).all() and len(np.unique(sign[before])) == 1, (spec, report)
                after = curve.at(np.linspace(t, min(1.0, t + 1e-6), 200))
                s3 = sampled_ok(after, parse_mode(report["working_mode"]))
                assert (s3 == 0).any() or len(np.unique(np.concatenate([s3, sign[before][-1:]]))) > 1 or t == 0.0
            agree += 1
    assert feasible > 20 and agree == 80 * 4


def test_feasible_curve_samples_are_point_to_point_with_no_change(paper_model):
    count = 0
    for spec in random_curves(40, 8):
        result = continuous(paper_model, make_curve(spec), samples=15)
        if not result["feasible"]:
            continue
        count += 1
        pts = [w["point"] for w in result["witnesses"]]
        ptp = point_to_point(paper_model, pts)
        assert ptp["feasible"] and ptp["total_branch_changes"] == 0
        aspect = next(a for a in paper_model.aspects if a.id == result["aspect"])
        mech = paper_model.mechanism
        for w in result["witnesses"]:
            p, q = np.asarray([w["point"]]), np.asarray([w["joints"]])
            assert np.abs(mech.constraints(p, q)).max() < 1e-9
            assert tuple(mech.branch_signs(p, q)[0]) == aspect.mode
            assert np.sign(mech.det_a(p, q)[0]) == aspect.sign
    assert count > 5


def test_short_violation_is_not_stepped_over(paper_model):
    """A polyline whose middle vertex lies 1e-7 beyond leg 1's reach (r = L1 + L2 = 13),
    met at a shallow angle: it leaves the workspace over about 6e-6 in t, between the
    samples of a 20001-point check. The engine must find and locate it."""
    ang = 0.8
    u, n = np.array([np.cos(ang), np.sin(ang)]), np.array([-np.sin(ang), np.cos(ang)])
    top = (13 + 1e-7) * u
    pts = [top - 0.4 * n - 0.02 * u, top, top + 0.3 * n - 0.02 * u]
    curve = make_curve({"type": "polyline", "points": [p.tolist() for p in pts]})
    l1, l2 = np.linalg.norm(pts[1] - pts[0]), np.linalg.norm(pts[2] - pts[1])
    t_top = l1 / (l1 + l2)
    ts = np.linspace(0, 1, 20001)
    assert np.min(np.abs(ts - t_top)) > 5e-6  # the vertex is no sample (the dip is ~5e-6 wide)
    result = continuous(paper_model, curve)
    checked = 0
    for report in result["modes"]:
        sign = sampled_ok(curve.at(ts), parse_mode(report["working_mode"]))
        if not ((sign != 0).all() and len(np.unique(sign)) == 1):
            continue  # this mode fails elsewhere too
        checked += 1  # sampling calls this mode feasible; it is not
        assert not report["feasible"]
        assert 0 < t_top - report["fails_at"] < 1e-5
        assert report["reason"] == "unreachable" and report["leg"] == 1
        before = sampled_ok(
            curve.at(np.linspace(0, report["fails_at"] - 1e-8, 5001)), parse_mode(report["working_mode"])
        )
        assert (before != 0).all()
        after = curve.at(np.array([report["fails_at"] + 2e-9]))
        assert np.linalg.norm(after[0]) > 13
    assert checked >= 2


def test_pieces_and_reconfigurations(paper_model):
    result = continuous(paper_model, make_curve({"type": "segment", "start": [3.5, 8], "end": [8, 3]}))
    assert not result["feasible"]
    pieces = result["pieces"]
    assert len(pieces) >= 2 and pieces[0]["t_start"] == 0 and pieces[-1]["t_end"] == 1
    for p, q in itertools.pairwise(pieces):
        assert q["t_start"] <= p["t_end"] + 1e-8
    assert len(result["reconfigurations"]) == len(pieces) - 1
    for r in result["reconfigurations"]:
        a = next(x for x in paper_model.aspects if x.id == r["from_aspect"])
        b = next(x for x in paper_model.aspects if x.id == r["to_aspect"])
        assert r["possible"] == (a.region == b.region)


def test_outside_curve(paper_model):
    result = continuous(paper_model, make_curve({"type": "segment", "start": [40, 40], "end": [41, 40]}))
    assert not result["feasible"] and result["pieces"] == []
    assert {m["reason"] for m in result["modes"]} == {"unreachable"}
    assert result["diagnostics"]["uncovered_at"] == 0.0


def test_parametric_and_bezier(paper_model):
    circle = make_curve({"type": "parametric", "x": "3.5 + 2*cos(2*pi*t)", "y": "9 + 1.5*sin(2*pi*t)"})
    result = continuous(paper_model, circle, samples=5)
    assert result["feasible"] and len(result["witnesses"]) == 5
    bez = make_curve({"type": "bezier", "control_points": [[2, 8], [4, 11], [6, 6], [5, 9]]})
    r2 = continuous(paper_model, bez)
    assert r2["feasible"] == all(m["feasible"] for m in r2["modes"] if m["working_mode"] == r2["working_mode"])


@pytest.mark.parametrize(
    ("spec", "field"),
    [
        ({"type": "spiral"}, "curve.type"),
        ({"type": "segment", "start": [0, 0]}, "curve.end"),
        ({"type": "segment", "start": [1, 1], "end": [1, 1]}, "curve.end"),
        ({"type": "segment", "start": [1, float("nan")], "end": [1, 1]}, "curve.start"),
        ({"type": "segment", "start": [1, float("inf")], "end": [1, 1]}, "curve.start"),
        ({"type": "polyline", "points": [[1, 1], [1, 1], [1, 1]]}, "curve.points"),
        ({"type": "polyline", "points": [[1, 1, 1], [2, 2, 2]]}, "curve.points"),
        ({"type": "arc", "center": [0, 0], "radius": 0, "start_angle": 0, "end_angle": 1}, "curve.radius"),
        ({"type": "arc", "center": [0, 0], "radius": 1, "start_angle": 1, "end_angle": 1}, "curve.end_angle"),
        ({"type": "bezier", "control_points": [[1, 1], [1, 1]]}, "curve.control_points"),
        ({"type": "parametric", "x": "__import__('os')", "y": "t"}, "curve.x"),
        ({"type": "parametric", "x": "t.__class__", "y": "t"}, "curve.x"),
        ({"type": "parametric", "x": "t", "y": "foo(t)"}, "curve.y"),
        ({"type": "parametric", "x": "t", "y": "1/0"}, "curve.y"),
        ({"type": "parametric", "x": "sqrt(-1)", "y": "t"}, "curve.x"),
        ({"type": "parametric", "x": "t", "y": "t" + "+t" * 5000}, "curve.y"),
        ({"type": "parametric", "x": "2", "y": "3"}, "curve"),
        ({"type": "parametric", "x": "exp(exp(exp(10*t)))", "y": "t"}, "curve.x"),
    ],
)
def test_malformed_curves(spec, field):
    with pytest.raises(QueryError) as exc:
        make_curve(spec)
    assert exc.value.field == field and exc.value.reason


@pytest.mark.parametrize("inside", ["t*t - 0.6*t + 0.0899999999", "(t - 0.3)^2 - 1e-10"])
def test_a_curve_undefined_just_past_a_regular_pose_says_so(paper_model, inside):
    """sqrt((t - 0.3)^2 - 1e-10) has no value on (0.29999, 0.30001); written expanded, its
    enclosure stays possibly undefined a while before (dependency), so the proof stops early,
    at a regular pose. The reason must be the curve's (undefined), never a parallel
    singularity that is not there; 'at' only where the proven undefined stretch starts."""
    curve = make_curve({"type": "parametric", "x": f"3.5 + sqrt({inside})", "y": "8"}, 2)
    got = continuous(paper_model, curve)
    assert got["feasible"] is False and got["diagnostics"]["proven"] is True
    edge = 0.3 - 1e-5  # where the curve stops having a value
    assert {m["reason"] for m in got["modes"]} == {"undefined"}
    assert all(0.299 < m["fails_at"] <= edge + 1e-9 for m in got["modes"])
    reason = got["diagnostics"]["reason"]
    assert reason.startswith("the curve is undefined")
    t = float(reason.rsplit("=", 1)[1])
    assert (" near t = " in reason) == (t < edge - 1e-8)  # "at" only where the stretch starts
