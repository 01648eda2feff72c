"""The tree, labels and components are dimension-generic: an octree on a synthetic classifier."""

from __future__ import annotations

import numpy as np

from region_engine.paving.labels import BOUNDARY, INSIDE_POS, OUTSIDE
from region_engine.paving.tree import build_tree, connected_components

CENTRES = np.array([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0]])
R = 0.3


def balls(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Two balls: exact interval bounds of the squared distance to each centre."""
    out = np.full(len(lo), OUTSIDE, dtype=np.int8)
    for c in CENTRES:
        near = np.clip(c, lo, hi) - c
        far = np.maximum(np.abs(lo - c), np.abs(hi - c))
        d_lo, d_hi = (near**2).sum(1), (far**2).sum(1)
        out = np.where(d_hi < R * R, INSIDE_POS, np.where((d_lo <= R * R) & (out != INSIDE_POS), BOUNDARY, out))
    return out


def test_octree_volume_bounds_and_components():
    tree = build_tree(balls, np.array([-1.0, -1, -1]), np.array([1.0, 1, 1]), depth=6)
    inside = np.flatnonzero(tree.label == INSIDE_POS)
    boundary = np.flatnonzero(tree.label == BOUNDARY)
    inner = tree.volume(inside).sum()
    outer = inner + tree.volume(boundary).sum()
    true = 2 * 4 / 3 * np.pi * R**3
    assert inner < true < outer
    assert outer - inner < 0.5 * true
    pairs = tree.touching(inside)
    local = np.full(len(tree.label), -1)
    local[inside] = np.arange(len(inside))
    pairs = pairs[tree.label[pairs[:, 1]] == INSIDE_POS]
    comp = connected_components(len(inside), local[pairs])
    assert len(np.unique(comp)) == 2
    assert tree.evaluations < 8**6 / 5


def test_octree_locate_matches_cell_bounds():
    tree = build_tree(balls, np.array([-1.0, -1, -1]), np.array([1.0, 1, 1]), depth=5)
    pts = np.random.default_rng(0).uniform(-1, 1, size=(2000, 3))
    leaf = tree.locate(pts)
    lo, hi = tree.bounds(leaf)
    assert np.all((pts >= lo) & (pts <= hi))
    assert (tree.locate(np.array([[2.0, 0, 0]])) == -1).all()


def test_neighbours_from_the_dense_raster_are_containings():
    """touching() of many cells looks neighbours up in a transient raster of the deepest cells;
    it must find exactly the leaves the level-by-level descent (`containing`) finds, on a tree
    whose last axis is periodic (neighbours wrap) and whose leaves lie at many levels."""

    def seam_ball(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:  # crosses z = +-1, the seam
        out = np.full(len(lo), OUTSIDE, dtype=np.int8)
        for c in ([0.0, 0.0, 0.9], [0.0, 0.0, -1.1]):  # the ball and its image one period down
            near = np.clip(c, lo, hi) - c
            far = np.maximum(np.abs(lo - c), np.abs(hi - c))
            d_lo, d_hi = (near**2).sum(1), (far**2).sum(1)
            out = np.where(d_hi < R * R, INSIDE_POS, np.where((d_lo <= R * R) & (out != INSIDE_POS), BOUNDARY, out))
        return out

    box = np.array([-1.0, -1, -1]), np.array([1.0, 1, 1])
    tree = build_tree(seam_ball, *box, depth=6, periodic=(False, False, True))
    deepest = tree.index[tree.level == tree.depth]
    assert (deepest[:, 2] == 63).any() and (deepest[:, 2] == 0).any()  # deepest cells on both sides of the seam
    dense = tree.deepest_raster()
    assert dense is not None and dense.shape == (64, 64, 64) and (dense >= 0).all()
    # every deepest cell maps to the leaf that holds it
    rng = np.random.default_rng(0)
    cells = rng.integers(0, 64, (5000, 3))
    assert np.array_equal(dense[tuple(cells.T)], tree.containing(6, cells))
    padded = tree._padded(dense)
    levels = np.unique(tree.level)
    assert len(levels) >= 4
    for lev in levels:
        ids = np.flatnonzero(tree.level == lev)
        for diagonal in (False, True):
            slow = tree.around(int(lev), tree.index[ids], diagonal)
            fast = tree.around(int(lev), tree.index[ids], diagonal, padded)
            assert np.array_equal(slow, fast)
            if lev == tree.depth:  # deepest cells: one flat gather in the padded raster
                assert np.array_equal(slow, tree._around_deepest(tree.index[ids], diagonal, padded))
    assert len(tree.touching(np.arange(len(tree.label)), diagonal=True)) > 0


def test_containing_below_the_coarse_raster_matches_the_dense_one():
    """Below the coarse raster's level (6 for an octree), `containing` descends the levels that
    have leaves: the leaf holding cell (L, i) is the deepest raster's leaf over the cell's first
    deepest sub-cell when that leaf is at level L or coarser, else none; `deepest_leaves` (from
    the padded raster for many cells) gives containing's leaves of deepest cells."""
    tree = build_tree(balls, np.array([-1.0, -1, -1]), np.array([1.0, 1, 1]), depth=8)
    assert tree.level.max() == 8 and (tree.level == 7).any()
    dense = tree.deepest_raster()
    rng = np.random.default_rng(1)
    finer = 0
    for lev in (6, 7, 8):
        cells = rng.integers(0, 2**lev, (20_000, 3))
        want = dense[tuple((cells << (8 - lev)).T)].astype(np.int64)
        want[tree.level[want] > lev] = -1
        assert np.array_equal(tree.containing(lev, cells), want)
        finer += int((want < 0).sum())
    assert finer > 0  # some cells hold finer leaves
    cells = rng.integers(0, 256, (200_000, 3))  # enough to read them from the padded raster
    assert np.array_equal(tree.deepest_leaves(cells), tree.containing(8, cells))
    assert np.array_equal(tree.deepest_leaves(cells[:100]), tree.containing(8, cells[:100]))


def test_trees_built_together_are_the_trees_built_one_by_one():
    """build_trees classifies every sheet's cells of a level in one call: each sheet's tree is the
    one build_tree gives alone, and the distinct boxes are counted once (here two sheets: the two
    balls of `balls`, and one of them alone)."""
    from region_engine.paving.tree import build_trees

    def one(lo, hi):
        near = np.clip(CENTRES[0], lo, hi) - CENTRES[0]
        far = np.maximum(np.abs(lo - CENTRES[0]), np.abs(hi - CENTRES[0]))
        return np.where((far**2).sum(1) < R * R, INSIDE_POS, np.where((near**2).sum(1) <= R * R, BOUNDARY, OUTSIDE))

    calls = []

    def classify(lo, hi, sheet):
        calls.append(len(lo))
        return np.where(sheet == 0, balls(lo, hi), one(lo, hi)).astype(np.int8)

    box = np.array([-1.0, -1, -1]), np.array([1.0, 1, 1])
    trees, boxes = build_trees(classify, *box, 5, 2)
    alone = [build_tree(balls, *box, depth=5), build_tree(one, *box, depth=5)]
    for t, a in zip(trees, alone, strict=True):
        assert np.array_equal(t.level, a.level) and np.array_equal(t.index, a.index)
        assert np.array_equal(t.label, a.label)
        assert t.evaluations == a.evaluations
    assert len(calls) == 6  # one call per level for both sheets
    # every box the one ball asks is one the two balls ask too (its boundary is part of theirs)
    assert boxes == trees[0].evaluations < sum(t.evaluations for t in trees)


def test_components_are_labelled_by_their_smallest_member():
    """paving.tree.connected_components against networkx on random graphs (isolated nodes,
    repeated and reversed pairs, self-loops): each node's label is the smallest node of its
    networkx component."""
    import networkx as nx

    rng = np.random.default_rng(7)
    for n, m in ((1, 0), (5, 0), (50, 30), (2000, 1500), (2000, 4000)):
        pairs = rng.integers(0, n, size=(m, 2))
        pairs = np.concatenate([pairs, pairs[::3, ::-1], pairs[:5]]) if m else pairs.reshape(0, 2)
        g = nx.Graph()
        g.add_nodes_from(range(n))
        g.add_edges_from(pairs.tolist())
        want = np.empty(n, dtype=np.int64)
        for comp in nx.connected_components(g):
            want[list(comp)] = min(comp)
        assert np.array_equal(connected_components(n, pairs), want)
