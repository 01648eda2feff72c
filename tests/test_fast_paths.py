"""The small-query fast paths give the general code's answers exactly."""

from __future__ import annotations

import importlib

import numpy as np
from conftest import SPLIT_DESIGN

from region_engine import design_from_dict, locate, paper_design
from region_engine.paving.labels import label_sign

p2p = importlib.import_module("region_engine.tasks.point_to_point")  # the package re-exports the function


def test_small_dynamic_programming_equals_the_vectorised_one(monkeypatch):
    rng = np.random.default_rng(0)
    for trial in range(400):
        k, w, p, n_r = (int(rng.integers(lo, hi)) for lo, hi in ((2, 9), (1, 5), (1, 15), (1, 3)))
        dist = rng.integers(0, 4, size=(k, k)).astype(float)
        dist = np.minimum(dist, dist.T)
        np.fill_diagonal(dist, 0)
        dist[rng.random((k, k)) < 0.2] = np.inf
        asp = rng.integers(-1, k, size=(n_r, p, w))
        if trial % 3 == 0:
            asp[rng.random(asp.shape) < 0.5] = -1
        small = p2p._layered_shortest_path_small(dist, asp)
        monkeypatch.setattr(p2p, "SMALL_DP", -1)
        general = p2p._layered_shortest_path(dist, asp)
        monkeypatch.undo()
        assert np.array_equal(small[0], general[0]) and np.array_equal(small[1], general[1])


def test_all_modes_at_once_equals_inverse_kinematics_per_mode():
    rng = np.random.default_rng(1)
    for mech in (paper_design(), design_from_dict(SPLIT_DESIGN)):
        lo, hi = mech.workspace_box()
        pts = rng.uniform(lo - 2, hi + 2, size=(500, 2))
        pts[0] = mech.bases[0]  # r = 0 at a base
        iks, det = mech.all_modes(pts)
        for ik, mode, d in zip(iks, mech.modes, det, strict=True):
            ref = mech.inverse_kinematics(pts, mode)
            assert np.array_equal(ik.reach, ref.reach) and np.array_equal(ik.in_limits, ref.in_limits)
            assert np.allclose(ik.joints, ref.joints, equal_nan=True, atol=1e-12)
            ok = ik.valid
            assert np.allclose(d[ok], mech.det_a(pts[ok], ik.joints[ok]), rtol=1e-9, atol=1e-9)


def test_locate_in_one_numbering_equals_each_sheets_tree(split_model):
    rng = np.random.default_rng(2)
    pts = rng.uniform(*split_model.box, size=(2000, 2))
    loc = locate(split_model, pts)
    for s, tree in enumerate(split_model.trees):
        leaf = tree.locate(pts)
        lab = label_sign(tree.label[np.maximum(leaf, 0)])
        asp = np.where(leaf >= 0, split_model.aspect_of[s][np.maximum(leaf, 0)], -1)
        cert = loc.valid[:, s] & (asp >= 0) & (lab == loc.det_sign[:, s])
        assert np.array_equal(loc.certified[:, s], cert)
        assert np.array_equal(loc.aspect[cert, s], asp[cert])
