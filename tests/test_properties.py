"""Property-based tests (hypothesis) of the engine's answers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from region_engine import load, locate, save
from region_engine.tasks.continuous import continuous
from region_engine.tasks.curves import make_curve
from region_engine.tasks.point_to_point import point_to_point

FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
BOX = ((-6.0, 13.0), (-5.0, 13.0))  # the paper's workspace box


@pytest.fixture(scope="module")
def pool(paper_model):
    """Points of the workspace (each has at least one placed configuration)."""
    rng = np.random.default_rng(4)
    pts = rng.uniform(*paper_model.box, size=(4000, 2))
    loc = locate(paper_model, pts)
    return pts[(loc.aspect >= 0).any(axis=1)]


def point():
    return st.tuples(st.floats(*BOX[0]), st.floats(*BOX[1]))


def task(pool_size: int = 2000):
    """Mostly workspace points (indices into the pool), some anywhere in the box."""
    return st.lists(st.one_of(st.integers(0, pool_size - 1), point()), min_size=1, max_size=6)


def realise(pool, items):
    return np.asarray([pool[i % len(pool)] if isinstance(i, int) else i for i in items], dtype=float)


def regions_of(model, pts):
    loc = locate(model, pts)
    return [set(model.region_of[a] for a in row if a >= 0) for row in loc.aspect]


@FAST
@given(items=task())
def test_feasible_iff_one_region_holds_every_point(paper_model, pool, items):
    pts = realise(pool, items)
    result = point_to_point(paper_model, pts)
    common = set.intersection(*regions_of(paper_model, pts))
    assert result["feasible"] == bool(common)
    if result["feasible"]:
        region = next(i for i, r in enumerate(paper_model.regions) if r.id == result["region"])
        assert region in common
        mech = paper_model.mechanism
        for w in result["witnesses"]:
            p, q = np.asarray([w["point"]]), np.asarray([w["joints"]])
            assert np.abs(mech.constraints(p, q)).max() < 1e-9
            lo, hi = mech.joint_limits.T
            assert np.all((q >= lo - 1e-12) & (q <= hi + 1e-12))
            assert np.sign(mech.det_a(p, q)[0]) == paper_model.regions[region].sign


@FAST
@given(items=task(), extra=st.one_of(st.integers(0, 1999), point()), at=st.integers(0, 6))
def test_adding_a_point_never_makes_a_task_feasible(paper_model, pool, items, extra, at):
    pts = realise(pool, items)
    if point_to_point(paper_model, pts)["feasible"]:
        return
    more = np.insert(pts, min(at, len(pts)), realise(pool, [extra])[0], axis=0)
    assert not point_to_point(paper_model, more)["feasible"]


@FAST
@given(items=task())
def test_reversing_keeps_feasibility_and_changes(paper_model, pool, items):
    pts = realise(pool, items)
    a, b = point_to_point(paper_model, pts), point_to_point(paper_model, pts[::-1])
    assert a["feasible"] == b["feasible"]
    assert a["total_branch_changes"] == b["total_branch_changes"]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(i=st.integers(0, 1999), d=st.tuples(st.floats(-3, 3), st.floats(-3, 3)), a=st.floats(0, 1), b=st.floats(0, 1))
def test_feasible_segment_stays_feasible_on_sub_intervals(paper_model, pool, i, d, a, b):
    start = pool[i % len(pool)]
    end = start + np.asarray(d)
    if np.allclose(start, end):
        return
    whole = continuous(paper_model, make_curve({"type": "segment", "start": start.tolist(), "end": end.tolist()}))
    lo, hi = sorted((a, b))
    if not whole["feasible"] or hi - lo < 1e-6:
        return
    s, e = start + lo * (end - start), start + hi * (end - start)
    part = continuous(paper_model, make_curve({"type": "segment", "start": s.tolist(), "end": e.tolist()}))
    assert part["feasible"]
    feasible_modes = {m["working_mode"] for m in whole["modes"] if m["feasible"]}
    assert feasible_modes <= {m["working_mode"] for m in part["modes"] if m["feasible"]}


@pytest.fixture(scope="module")
def reloaded(paper_model, tmp_path_factory):
    d = tmp_path_factory.mktemp("model")
    save(paper_model, d)
    return load(d, paper_model.mechanism, paper_model.depth)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pts=st.lists(point(), min_size=1, max_size=50))
def test_point_location_survives_a_reload(paper_model, reloaded, pts):
    p = np.asarray(pts)
    a, b = locate(paper_model, p), locate(reloaded, p)
    assert np.array_equal(a.aspect, b.aspect) and np.array_equal(a.certified, b.certified)
    assert np.array_equal(a.valid, b.valid)
