"""Point location on a Delta answers as before its two speed-ups (tests/locate_reference.py: one
sheet at a time, every candidate certified, the nearest success kept, numpy's IK): a few
configurations' candidates certified in one call (locate.AT_ONCE), the compiled IK once the model
is warm. And so does the five-bar with a few points."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from locate_reference import reference_locate

from region_engine.paving.labels import BOUNDARY
from region_engine.tasks.locate import resolution
from region_engine.tasks.warm import warm

loc_module = importlib.import_module("region_engine.tasks.locate")


def _same(loc, want) -> None:
    for name in ("valid", "det_sign", "aspect", "certified"):
        assert np.array_equal(getattr(loc, name), want[name]), name
    assert np.array_equal(loc.joints, want["joints"], equal_nan=True)


def _near_boundaries(model, rng: np.random.Generator, k: int) -> np.ndarray:
    """Poses in boundary leaves of every sheet (where the local check works), and uniform ones."""
    out = [model.box[0] + rng.random((k, 3)) * (model.box[1] - model.box[0])]
    for tree in model.trees:
        ids = np.flatnonzero(tree.label == BOUNDARY)
        lo, hi = tree.bounds(rng.choice(ids, k))
        out.append(lo + rng.random(lo.shape) * (hi - lo))
    return np.concatenate(out)


@pytest.mark.parametrize("at_once", [0, 10**6])
def test_delta_locate_answers_as_the_reference(wide_delta, at_once, monkeypatch):
    """Batches small and large, candidates certified in rounds (0) or at once, IK numpy's or
    compiled (as once the model is warm): every array as the reference's."""
    monkeypatch.setattr(loc_module, "AT_ONCE", at_once)
    warm(wide_delta)  # the kernels loaded; which IK locate takes is set below
    rng = np.random.default_rng(31)
    checked = 0
    for batch, compiled in ((3, False), (20, False), (3, True), (20, True)):
        monkeypatch.setattr(loc_module, "warmed", lambda model, c=compiled: c)
        pts = _near_boundaries(wide_delta, rng, batch)
        loc = loc_module.locate(wide_delta, pts)
        _same(loc, reference_locate(wide_delta, pts))
        checked += int((resolution(loc) == "local-check").sum())
    assert checked > 20  # the local check decided configurations


def test_five_bar_locate_of_a_few_points_answers_as_the_reference(paper_model):
    rng = np.random.default_rng(32)
    tree = paper_model.trees[0]
    ids = np.flatnonzero(tree.label == BOUNDARY)
    checked = 0
    for _ in range(20):
        lo, hi = tree.bounds(rng.choice(ids, 8))
        pts = lo + rng.random(lo.shape) * (hi - lo)
        loc = loc_module.locate(paper_model, pts)
        _same(loc, reference_locate(paper_model, pts))
        checked += int((resolution(loc) == "local-check").sum())
    assert checked > 20


@pytest.fixture(scope="module")
def full_turn_delta():
    """The full-turn Delta at depth 4: its arms reach cos theta = (r - R) / a, where the three rods
    are parallel on a sphere (det A of rank 1 there, >= 0 on both sides: a double zero)."""
    import reference_delta

    from region_engine import build_model, design_from_dict

    return build_model(design_from_dict(reference_delta.DELTA_FULL_TURN), 4)


def _parallel_rod_poses(mech, rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Poses on the spheres where all three arms sit at cos theta = (r - R) / a (the rods'
    common foot C = (0, 0, -a sin theta), |P - C| = b), and the outward normals there."""
    r, big, a, b = mech.plat.platform_radius, mech.plat.base_radius, mech.proximal, mech.distal
    theta = np.arccos((r - big) / a) * rng.choice([-1.0, 1.0], k)
    n = rng.normal(size=(k, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    return np.column_stack([np.zeros(k), np.zeros(k), -a * np.sin(theta)]) + b * n, n


def test_segments_through_parallel_rods_fail_as_without_the_pose_search(full_turn_delta):
    """Segments across the parallel-rods sphere, in the mode whose configuration is singular there
    (|det A| at the crossing within rounding, tested): never proven, with the pose search (which
    fails them early) or without (bisection to MAX_HALVINGS); segments beside them answer alike."""
    from region_engine.paving import certify

    mech = full_turn_delta.mechanism
    rng = np.random.default_rng(33)
    on, normal = _parallel_rod_poses(mech, rng, 40)
    dets = mech.all_modes(on)[1]
    singular = np.abs(dets) <= mech.det_tolerance  # (modes, k)
    mode, pose = np.nonzero(singular)
    assert len(pose) >= 20
    side = np.where(np.nan_to_num(dets[mode, pose]) >= 0, 1, -1)
    p0, p1 = on[pose] - 0.02 * normal[pose], on[pose] + 0.02 * normal[pose]
    both = certify.certify_segments_by_mode
    with_search = both(mech, mech.modes, mode, side, p0, p1, witness=True)
    without = both(mech, mech.modes, mode, side, p0, p1)
    assert not with_search.any() and not without.any()
    q0 = on[pose] + 0.1 * rng.normal(size=p0.shape)  # segments elsewhere, some proven
    q1 = q0 + 0.02 * rng.normal(size=q0.shape)
    q_sign = np.where(np.nan_to_num(mech.all_modes(q0)[1][mode, np.arange(len(q0))]) >= 0, 1, -1)
    near = both(mech, mech.modes, mode, q_sign, q0, q1, witness=True)
    assert np.array_equal(near, both(mech, mech.modes, mode, q_sign, q0, q1))
    assert near.any()


def test_full_turn_locate_answers_as_the_reference(full_turn_delta, monkeypatch):
    """Poses beside the parallel-rods sphere and in boundary leaves of every sheet: every array as
    the reference's (plain bisection, no pose search), and the search refuted segments."""
    from region_engine.paving import certify

    refuted = []
    search = certify._invalid_pose

    def counted(*args):
        out = search(*args)
        refuted.append(int(out.sum()))
        return out

    monkeypatch.setattr(certify, "_invalid_pose", counted)
    rng = np.random.default_rng(34)
    on, normal = _parallel_rod_poses(full_turn_delta.mechanism, rng, 30)
    pts = np.concatenate([on + 0.03 * rng.uniform(-1, 1, (30, 1)) * normal, _near_boundaries(full_turn_delta, rng, 2)])
    for batch in (pts[:20], pts):  # all candidates at once (AT_ONCE), then in rounds
        loc = loc_module.locate(full_turn_delta, batch)
        _same(loc, reference_locate(full_turn_delta, batch))
    assert sum(refuted) > 0


@pytest.mark.parametrize("name", ["full_turn_delta", "wide_delta", "paper_model"])
def test_candidates_skipped_only_where_none_is_near(name, request, monkeypatch):
    """The coarse mask (_Sheets.may_find) leaves out of the candidates' search only
    configurations around which the full search finds no target leaf: the same candidates."""
    model = request.getfixturevalue(name)
    sheets, tree = loc_module._sheets(model), model.trees[0]
    rng = np.random.default_rng(35)
    k = 3000
    idx = rng.integers(0, 2**tree.depth, size=(k, tree.dim))
    idx[:4] = [[0] * tree.dim, [2**tree.depth - 1] * tree.dim, [1] * tree.dim, [2**tree.depth - 2] * tree.dim]
    cols, sign = rng.integers(0, len(model.trees), k), rng.choice([-1, 1], k)
    skipped = ~sheets.may_find(cols, idx, sign)
    masked = loc_module._candidates(tree, sheets, cols, idx, sign, loc_module.CANDIDATES)
    monkeypatch.setattr(type(sheets), "may_find", lambda self, c, i, s: np.ones(len(i), dtype=bool))
    full = loc_module._candidates(tree, sheets, cols, idx, sign, loc_module.CANDIDATES)
    for a, b in zip(masked, full, strict=True):
        assert np.array_equal(a, b)
    assert skipped.any() and not np.isin(np.flatnonzero(skipped), full[0]).any()
