"""Cells split only where still open (regions/subdivide.py) against brute force: the kept boxes
are the uniform refinement's decided children merged, and `touching` / `outer_pixels` are
pairwise closed-box tests."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from region_engine.paving.labels import BOUNDARY
from region_engine.paving.tree import CellTree
from region_engine.regions.subdivide import Subdivision, outer_pixels, refinements, subdivide, touching

CENTRE, RADIUS = np.array([0.41, 0.57]), 0.33


def _uniform_tree(dim: int, depth: int, periodic: tuple[bool, ...] = ()) -> CellTree:
    index = np.asarray(list(itertools.product(range(2**depth), repeat=dim)))
    level, label = np.full(len(index), depth), np.full(len(index), BOUNDARY)
    return CellTree(np.zeros(dim), np.ones(dim), depth, level, index, label, 0, periodic)


def _disk(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flag 1: the box inside the disk; open: it meets the circle (exact for boxes)."""
    far = np.maximum(np.abs(lo - CENTRE), np.abs(hi - CENTRE))
    near = np.clip(CENTRE, lo, hi) - CENTRE
    inside = (far**2).sum(axis=1) <= RADIUS**2
    outside = (near**2).sum(axis=1) > RADIUS**2
    return inside.astype(np.int8), ~inside & ~outside


def _pixels(sub: Subdivision) -> set[tuple[int, ...]]:
    out = set()
    for lo, s in zip(sub.lo, sub.span, strict=True):
        out.update(tuple(lo + o) for o in itertools.product(range(int(s)), repeat=len(lo)))
    return out


def test_kept_boxes_are_the_uniform_refinements_decided_children():
    tree = _uniform_tree(2, 3)
    extra = 4
    sub = subdivide(tree, np.arange(len(tree.label)), extra, _disk)
    n = 2 ** (tree.depth + extra)
    pix = np.asarray(list(itertools.product(range(n), repeat=2)))
    flag, _ = _disk(pix / n, (pix + 1) / n)
    assert _pixels(sub) == {tuple(p) for p in pix[flag == 1]}
    assert len(sub.lo) < int((flag == 1).sum()) / 4  # merged: far fewer boxes than pixels
    lo, hi = sub.bounds()
    assert np.all(_disk(lo, hi)[0] == 1)  # every kept box proven as a whole


def test_each_level_shows_what_is_proven_so_far():
    tree = _uniform_tree(2, 2)
    levels = list(refinements(tree, np.arange(len(tree.label)), 3, _disk))
    assert len(levels) == 3
    covered = [_pixels(s) for s in levels]
    scale = [2 ** (3 - e) for e in range(1, 4)]
    for c, s, sub in zip(covered, scale, levels, strict=True):
        assert covered[-1] >= c  # deeper levels only add
        assert sub.span.min() >= s  # nothing finer than the level reached
        assert np.all(_disk(*sub.bounds())[0] == 1)  # and each box shown proven whole


def _random_partition(rng: np.random.Generator, dim: int, level: int) -> tuple[np.ndarray, np.ndarray]:
    """Boxes of a random 2^dim-tree over [0, 2^level)^dim: (lo, span)."""
    todo, lo_out, span_out = [(np.zeros(dim, np.int64), 2**level)], [], []
    while todo:
        lo, s = todo.pop()
        if s > 1 and rng.random() < 0.6:
            half = s // 2
            todo.extend((lo + half * np.asarray(o), half) for o in itertools.product((0, 1), repeat=dim))
        else:
            lo_out.append(lo)
            span_out.append(s)
    return np.asarray(lo_out), np.asarray(span_out)


@pytest.mark.parametrize("dim, periodic", [(2, (False, False)), (2, (True, False)), (3, (False, False, True))])
def test_touching_and_outer_pixels_against_pairwise_boxes(dim, periodic):
    rng = np.random.default_rng(dim + 7 * sum(periodic))
    level = 4 if dim == 2 else 3
    n = 2**level
    lo, span = _random_partition(rng, dim, level)
    keep = rng.random(len(lo)) < 0.7
    lo, span = lo[keep], span[keep]
    sub = Subdivision(lo, span, np.ones(len(lo), np.int8), level, np.zeros(dim), np.ones(dim) / n)
    shifts = [np.asarray(s) * n for s in itertools.product(*[(-1, 0, 1) if p else (0,) for p in periodic])]
    want = set()
    for i, j in itertools.combinations(range(len(lo)), 2):
        for sh in shifts:  # closed boxes [lo, lo + span] share a point, a periodic axis wrapped
            if np.all(np.maximum(lo[i], lo[j] + sh) <= np.minimum(lo[i] + span[i], lo[j] + sh + span[j])):
                want.add((i, j))
    assert {tuple(p) for p in touching(sub, periodic).tolist()} == want
    row, pix = outer_pixels(sub, periodic)
    got = {(int(r), tuple(p)) for r, p in zip(row, pix.tolist(), strict=True)}
    assert len(got) == len(row)  # each (box, pixel) once
    expect = set()
    for i in range(len(lo)):
        for p in itertools.product(range(n), repeat=dim):
            p = np.asarray(p)
            if np.all((p >= lo[i]) & (p < lo[i] + span[i])):
                continue
            for sh in shifts:  # the unit pixel [p, p + 1] shares a point with the box
                if np.all(np.maximum(lo[i], p + sh) <= np.minimum(lo[i] + span[i], p + sh + 1)):
                    expect.add((i, tuple(p.tolist())))
    assert got == expect
