"""Point location's local check, vectorised over working modes (region_engine/tasks/locate.py,
paving/certify.py), answers exactly as the one-sheet-at-a-time version (tests/locate_reference.py)
on many random poses, and validity and det A sign agree with the independent 3-DOF kinematics."""

from __future__ import annotations

import numpy as np
import pytest
import reference3 as ref
from locate_reference import certify_segments as reference_certify
from locate_reference import reference_locate

from region_engine import build_model, design_from_dict
from region_engine.mechanisms.mechanism import mode_name
from region_engine.paving import certify
from region_engine.tasks.locate import locate, resolution


@pytest.fixture(scope="module")
def rrr_model():
    return build_model(design_from_dict(ref.RRR_LIMITED), depth=5)


def _same(loc, want) -> None:
    for name in ("valid", "det_sign", "aspect", "certified"):
        assert np.array_equal(getattr(loc, name), want[name]), name
    assert np.array_equal(loc.joints, want["joints"], equal_nan=True)


def test_3rrr_locate_answers_as_the_reference(rrr_model):
    rng = np.random.default_rng(21)
    lo, hi = rrr_model.box
    pts = lo + rng.random((4000, 3)) * (hi - lo)
    loc = locate(rrr_model, pts)
    _same(loc, reference_locate(rrr_model, pts))
    assert (resolution(loc) == "local-check").sum() > 1000  # the local check is exercised
    for s, mode in enumerate(rrr_model.modes):  # and validity and sign are the reference kinematics'
        assert np.array_equal(loc.det_sign[:, s], ref.exact_sign(ref.RRR_LIMITED, pts, mode_name(mode)))


def test_farther_candidates_are_tried_where_the_nearest_fails(rrr_model, monkeypatch):
    """With few halvings allowed many nearest segments fail: the next candidates decide, as in
    the reference (which tries all of them and keeps the nearest success)."""
    monkeypatch.setattr(certify, "MAX_HALVINGS", 2)
    monkeypatch.setattr("locate_reference.MAX_HALVINGS", 2)
    rng = np.random.default_rng(24)
    lo, hi = rrr_model.box
    pts = lo + rng.random((3000, 3)) * (hi - lo)
    want = reference_locate(rrr_model, pts)
    _same(locate(rrr_model, pts), want)
    monkeypatch.setattr("locate_reference.CANDIDATES", 1)
    nearest_only = reference_locate(rrr_model, pts)
    assert (nearest_only["aspect"] >= 0).sum() + 5 < (want["aspect"] >= 0).sum()


def test_planar_locate_answers_as_the_reference(paper_model):
    rng = np.random.default_rng(22)
    tree = paper_model.trees[0]
    ids = np.flatnonzero(tree.label == 3)  # poses in boundary cells, where the local check works
    lo, hi = tree.bounds(rng.choice(ids, 3000))
    pts = lo + rng.random(lo.shape) * (hi - lo)
    loc = locate(paper_model, pts)
    _same(loc, reference_locate(paper_model, pts))
    assert (resolution(loc) == "local-check").sum() > 1000


@pytest.mark.parametrize("budget", [0, 64, 4096])
def test_segments_of_all_modes_at_once_answer_as_one_mode_at_a_time(budget, monkeypatch):
    """Any look-ahead (0: one halving per call) and the per-mode piece cap give the same answers."""
    mech = design_from_dict(ref.RRR_LIMITED)
    lo, hi = mech.workspace_box()
    rng = np.random.default_rng(23)
    k = 1500
    p0 = lo + rng.random((k, 3)) * (hi - lo)
    p1 = p0 + (rng.random((k, 3)) - 0.5) * 0.05 * (hi - lo)
    which = rng.integers(0, len(mech.modes), k)
    sign = rng.choice([-1, 1], k)
    monkeypatch.setattr(certify, "LOOKAHEAD_PIECES", budget)
    for cap in (200_000, 40):
        monkeypatch.setattr(certify, "MAX_PIECES", cap)
        monkeypatch.setattr("locate_reference.MAX_PIECES", cap)
        got = certify.certify_segments_by_mode(mech, mech.modes, which, sign, p0, p1)
        want = np.zeros(k, dtype=bool)
        for m, mode in enumerate(mech.modes):
            mine = which == m
            want[mine] = reference_certify(mech, mode, sign[mine], p0[mine], p1[mine])
        assert np.array_equal(got, want), cap
        assert 50 < got.sum() < k
