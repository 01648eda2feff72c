"""The 2^n-tree with a periodic axis: cells at phi = -pi and phi = +pi touch, so a set that
crosses the seam is one component, whatever interval of length 2 pi the box uses."""

from __future__ import annotations

import numpy as np
import pytest

from region_engine.paving.labels import BOUNDARY, INSIDE_POS, OUTSIDE
from region_engine.paving.tree import build_tree, connected_components

R = 0.6
TWO_PI = 2 * np.pi


def _angle_gap(lo: np.ndarray, hi: np.ndarray, centre: float) -> tuple[np.ndarray, np.ndarray]:
    """Nearest and farthest periodic distance from `centre` to angles in [lo, hi] (width < pi)."""
    a = np.mod(lo - centre + np.pi, TWO_PI) - np.pi  # lo relative to centre, in [-pi, pi)
    b = a + (hi - lo)
    near = np.where((a <= 0) & (b >= 0), 0.0, np.minimum(np.abs(a), np.abs(b)))
    near = np.where(b >= np.pi, np.minimum(near, np.abs(b - TWO_PI)), near)
    far = np.where((a <= np.pi) & (b >= np.pi), np.pi, np.maximum(np.abs(a), np.abs(b)))
    far = np.minimum(far, np.pi)
    return near, far


def balls(centres: list[tuple[float, float, float]]):
    """Balls in (x, y, phi) with the periodic distance in phi: exact interval bounds."""

    def classify(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        out = np.full(len(lo), OUTSIDE, dtype=np.int8)
        for cx, cy, cp in centres:
            c = np.array([cx, cy])
            near_xy = np.clip(c, lo[:, :2], hi[:, :2]) - c
            far_xy = np.maximum(np.abs(lo[:, :2] - c), np.abs(hi[:, :2] - c))
            wide = (hi[:, 2] - lo[:, 2]) >= np.pi
            n_p, f_p = _angle_gap(lo[:, 2], hi[:, 2], cp)
            n_p = np.where(wide, 0.0, n_p)
            f_p = np.where(wide, np.pi, f_p)
            d_lo = (near_xy**2).sum(1) + n_p**2
            d_hi = (far_xy**2).sum(1) + f_p**2
            inside = d_hi < R * R
            maybe = d_lo <= R * R
            out = np.where(inside, INSIDE_POS, np.where(maybe & (out != INSIDE_POS), BOUNDARY, out))
        return out

    return classify


def components(tree) -> tuple[int, float]:
    inside = np.flatnonzero(tree.label == INSIDE_POS)
    local = np.full(len(tree.label), -1)
    local[inside] = np.arange(len(inside))
    pairs = tree.touching(inside)
    pairs = pairs[tree.label[pairs[:, 1]] == INSIDE_POS]
    comp = connected_components(len(inside), local[pairs])
    return len(np.unique(comp)), float(tree.volume(inside).sum())


@pytest.mark.parametrize("shift", [0.0, 0.7, -2.1])
def test_seam_crossing_ball_is_one_component_for_any_phi_interval(shift):
    classify = balls([(0.0, 0.0, np.pi), (0.0, 0.0, 0.0)])  # one ball on the seam, one in the middle
    lo, hi = np.array([-1.0, -1.0, -np.pi + shift]), np.array([1.0, 1.0, np.pi + shift])
    tree = build_tree(classify, lo, hi, depth=6, periodic=(False, False, True))
    count, volume = components(tree)
    assert count == 2
    reference = build_tree(classify, np.array([-1.0, -1, -np.pi]), np.array([1.0, 1, np.pi]), 6, (False, False, True))
    assert volume == pytest.approx(components(reference)[1], rel=0.02)
    true = 2 * 4 / 3 * np.pi * R**3
    assert volume < true


def test_without_periodicity_the_seam_cuts_the_ball():
    """The same set on a non-periodic axis splits in two at the seam: the test above can fail."""
    classify = balls([(0.0, 0.0, np.pi), (0.0, 0.0, 0.0)])
    tree = build_tree(classify, np.array([-1.0, -1, -np.pi]), np.array([1.0, 1, np.pi]), depth=6)
    assert components(tree)[0] == 3


def test_points_are_taken_modulo_the_period():
    classify = balls([(0.0, 0.0, np.pi)])
    tree = build_tree(classify, np.array([-1.0, -1, -np.pi]), np.array([1.0, 1, np.pi]), 5, (False, False, True))
    pts = np.random.default_rng(0).uniform([-1, -1, -np.pi], [1, 1, np.pi], size=(500, 3))
    turned = pts + np.array([0.0, 0.0, TWO_PI]) * np.random.default_rng(1).integers(-3, 4, size=(500, 1))
    assert np.array_equal(tree.locate(pts), tree.locate(turned))
    assert (tree.locate(pts) >= 0).all()
    lo, hi = tree.bounds(tree.locate(turned))
    assert np.all((pts >= lo) & (pts <= hi))


def test_leaves_are_compact():
    tree = build_tree(balls([(0.0, 0.0, 0.0)]), np.array([-1.0, -1, -np.pi]), np.array([1.0, 1, np.pi]), 6)
    assert tree.index.dtype.itemsize <= 4 and tree.level.dtype.itemsize == 1 and tree.label.dtype.itemsize == 1


def test_pad_raster_is_numpys_pad_axis_by_axis():
    """tree.pad_raster (one buffer) against np.pad one axis after the other (wrap on periodic
    axes, -1 elsewhere), for every choice of periodic axes in 2-D and 3-D."""
    import itertools

    from region_engine.paving.tree import pad_raster

    rng = np.random.default_rng(3)
    for dim in (2, 3):
        dense = rng.integers(0, 1000, size=(4, 5, 6)[:dim]).astype(np.int32)
        for periodic in itertools.product((False, True), repeat=dim):
            want = dense
            for ax in range(dim):
                pad = [(0, 0)] * dim
                pad[ax] = (1, 1)
                want = np.pad(want, pad, mode="wrap") if periodic[ax] else np.pad(want, pad, constant_values=-1)
            assert np.array_equal(pad_raster(dense, periodic), want), periodic
