"""Segments proven by the cells they cross: every point lies in a closed leaf of an accepted kind.

A walk along each segment from leaf to leaf: the leaf just past the current point (looked up a
hair further on), then the segment's parameter interval in that leaf's box; the walk goes on
from where the segment leaves it. A segment is proven when the boxes met cover its whole
parameter range with no gap. Accepted leaves are ones whose label is a proof over the closed
box (inside(sign) of one sheet), so a proven segment needs no enclosure at all: far cheaper than
bisection (certify.py), but it cannot prove a segment through undecided cells, which
certify_segments sometimes can. Leaves tile the box by their integer indices, so two touching
leaves share their face; their float bounds may differ in the last bits, which a gap of up to
GAP (relative to the coordinates) absorbs. Periodic axes: a point is looked up modulo the period
and its leaf's box shifted to the point's copy.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .tree import CellTree

AHEAD = 1e-7  # the next leaf is looked up this many finest cells past the current point
GAP = 1e-12  # float gap between touching leaves' bounds absorbed (relative to coordinate size)
MAX_STEPS = 4096  # leaves met along one segment at most (beyond: not proven)


def walk_segments(
    tree: CellTree,
    accept: np.ndarray,
    p0: np.ndarray,
    p1: np.ndarray,
    lookup: Callable[[np.ndarray], np.ndarray] | None = None,
) -> np.ndarray:
    """For each segment p0[i] -> p1[i]: every point lies in a closed leaf l with accept[l].
    `lookup(points)`: the tree's leaf of each point (default tree.locate; a caller may hold a
    faster table of the same leaves)."""
    lookup = tree.locate if lookup is None else lookup
    p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    k = len(p0)
    d = p1 - p0
    finest = (tree.box_hi - tree.box_lo) / 2**tree.depth
    moving = d != 0
    with np.errstate(divide="ignore"):
        ahead = AHEAD * np.where(moving, finest / np.abs(d), np.inf).min(axis=1)
    ahead = np.where(np.isfinite(ahead), ahead, 0.0)  # a point segment: look at the point itself
    slop = GAP * (1.0 + np.maximum(np.abs(p0), np.abs(p1)))  # per axis, in coordinates
    t = np.zeros(k)
    proven = np.zeros(k, dtype=bool)
    live = np.arange(k)
    for _ in range(MAX_STEPS):
        if len(live) == 0:
            break
        probe = p0[live] + np.minimum(t[live] + ahead[live], 1.0)[:, None] * d[live]
        leaf = lookup(probe)
        good = leaf >= 0
        good[good] = accept[leaf[good]]
        lo, hi = tree.bounds(np.maximum(leaf, 0))
        shift = probe - tree.wrap(probe)  # whole periods on periodic axes, 0 elsewhere
        lo, hi = lo + shift - slop[live], hi + shift + slop[live]
        dl, a = d[live], p0[live]
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (lo - a) / dl, (hi - a) / dl
        still = ~moving[live]
        enter = np.where(still, -np.inf, np.minimum(ta, tb)).max(axis=1)
        leave = np.where(still, np.inf, np.maximum(ta, tb)).min(axis=1)
        held = np.all(~still | ((lo <= a) & (a <= hi)), axis=1)  # axes it does not move along
        good &= held & (enter <= t[live]) & (leave > t[live])
        t[live] = np.where(good, leave, t[live])
        done = good & (leave >= 1.0)
        proven[live[done]] = True
        live = live[good & ~done]
    return proven
