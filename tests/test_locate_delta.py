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
