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


@pytest.mark.slow
def test_3rrr_locate_answers_as_the_reference(rrr_model):
    rng = np.random.default_rng(21)
    lo, hi = rrr_model.box
    pts = lo + rng.random((4000, 3)) * (hi - lo)
    loc = locate(rrr_model, pts)
    _same(loc, reference_locate(rrr_model, pts))
    assert (resolution(loc) == "local-check").sum() > 1000  # the local check is exercised
    for s, mode in enumerate(rrr_model.modes):  # and validity and sign are the reference kinematics'
        assert np.array_equal(loc.det_sign[:, s], ref.exact_sign(ref.RRR_LIMITED, pts, mode_name(mode)))


@pytest.mark.slow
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


@pytest.mark.slow
@pytest.mark.parametrize("budget", [0, 64, 4096])
def test_segments_of_all_modes_at_once_answer_as_one_mode_at_a_time(rrr_model, budget, monkeypatch):
    """Any look-ahead (0: one halving per call) and the per-mode piece cap give the same answers."""
    mech = rrr_model.mechanism
    lo, hi = mech.workspace_box()
    rng = np.random.default_rng(23)
    k = 600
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
        assert 20 < got.sum() < k


@pytest.fixture(scope="module")
def rpr_models():
    """The Innocenti 3-RPR (periodic phi; both aspects cross the seam) over phi in [-pi, pi) and
    over the equivalent box [0, 2 pi): half a turn apart, so both trees have the same cells."""
    plain = build_model(design_from_dict(ref.INNOCENTI_3RPR), depth=6)
    shifted = build_model(design_from_dict({**ref.INNOCENTI_3RPR, "orientation_limits": [0.0, 2 * np.pi]}), depth=6)
    assert shifted.box[0][2] == 0.0 and shifted.trees[0].periodic == (False, False, True)
    return plain, shifted


def _one_to_one(a: np.ndarray, b: np.ndarray) -> bool:
    """Aspect numbers a and b (per pose) name the same sets: each a goes with one b and back."""
    pairs = np.unique(np.stack([a, b], 1), axis=0)
    return len(np.unique(pairs[:, 0])) == len(pairs) == len(np.unique(pairs[:, 1]))


def test_poses_either_side_of_the_phi_seam_get_the_same_answer(rpr_models):
    """(x, y, pi - eps) and (x, y, -pi + eps) are neighbours: where one is in an inside cell and
    the other in a boundary cell, the local check of the latter finds the former's aspect across
    the seam (without wrapping it searched one side only, and often found nothing)."""
    model, _ = rpr_models
    rng = np.random.default_rng(25)
    lo, hi = model.box
    xy = lo[:2] + rng.random((20000, 2)) * (hi[:2] - lo[:2])
    below = locate(model, np.column_stack([xy, np.full(len(xy), np.pi - 1e-7)]))
    above = locate(model, np.column_stack([xy, np.full(len(xy), -np.pi + 1e-7)]))
    same = below.valid[:, 0] & above.valid[:, 0] & (below.det_sign[:, 0] == above.det_sign[:, 0])
    checked = 0
    for one, other in ((below, above), (above, below)):
        pick = same & one.certified[:, 0] & ~other.certified[:, 0]
        assert np.array_equal(other.aspect[pick, 0], one.aspect[pick, 0])
        checked += int(pick.sum())
    assert checked > 20
    both = same & (below.aspect[:, 0] >= 0) & (above.aspect[:, 0] >= 0)
    assert np.array_equal(below.aspect[both, 0], above.aspect[both, 0])


def test_a_shifted_orientation_box_gives_the_same_locations(rpr_models):
    plain, shifted = rpr_models
    rng = np.random.default_rng(26)
    lo, hi = plain.box
    pts = lo + rng.random((6000, 3)) * (hi - lo)
    pts[:3000, 2] = rng.choice([-np.pi, 0.0], 3000) + (rng.random(3000) - 0.5) * 0.2  # near either seam
    a, b = locate(plain, pts), locate(shifted, pts)
    assert np.array_equal(a.valid, b.valid) and np.array_equal(a.det_sign, b.det_sign)
    assert np.allclose(a.joints[a.valid], b.joints[b.valid])
    assert np.array_equal(a.aspect >= 0, b.aspect >= 0)
    have = a.aspect[:, 0] >= 0
    assert have.sum() > 1000 and _one_to_one(a.aspect[have, 0], b.aspect[have, 0])
    # and each model answers as the reference, which wraps the same way
    for model in (plain, shifted):
        _same(locate(model, pts[:2000]), reference_locate(model, pts[:2000]))
