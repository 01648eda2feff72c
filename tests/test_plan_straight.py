"""Straight segments of plans (tasks/plan_straight.py): the compiled walk through the lookup
table agrees with paving.walk's, the segments proven with pieces bisected are valid by the
tests' own kinematics (sampled), and nothing the two proofs before (bisection of the whole
segment, the walk) proved is lost."""

from __future__ import annotations

import numpy as np
from plan_checker import Design, configuration_report, solve

from region_engine.mechanisms.five_bar import PAPER_DESIGN
from region_engine.paving.certify import certify_segments_by_mode
from region_engine.paving.walk import walk_segments
from region_engine.tasks.locate import leaf_finder
from region_engine.tasks.lookup import table
from region_engine.tasks.plan_cells import aspect_cells
from region_engine.tasks.plan_straight import _walk, prove_straight


def test_straight_segments_by_walk_and_pieces(paper_model) -> None:
    model, d = paper_model, Design(PAPER_DESIGN)
    assert table(model) is not None  # the compiled walk is the one tested
    rng = np.random.default_rng(3)
    pieces = 0
    for a in range(len(model.aspects)):
        cells = aspect_cells(model, a)
        tree = model.trees[cells.sheet]
        leaves = np.flatnonzero(cells.accept)
        if len(leaves) < 10:
            continue
        lo, hi = tree.bounds(rng.choice(leaves, 120))
        p = lo + (hi - lo) * rng.random(lo.shape)
        q = np.roll(p, 1, axis=0)
        status, _, _ = _walk(model, a, p, q)
        walked = walk_segments(tree, cells.accept, p, q, leaf_finder(model, cells.sheet))
        assert np.array_equal(status == 1, walked)
        new = prove_straight(model, [a] * len(p), p, q)
        asp = model.aspects[a]
        n = len(p)
        old = walked | certify_segments_by_mode(model.mechanism, model.modes, np.full(n, asp.sheet),
                                                np.full(n, asp.sign), p, q)  # fmt: skip
        assert not (old & ~new).any()  # nothing lost
        pieces += int((new & (status == 0)).sum())
        rows = np.flatnonzero(new)
        t = np.linspace(0, 1, 201)
        poses = (p[rows, None] + t[None, :, None] * (q - p)[rows, None]).reshape(-1, 2)
        name = "".join("+" if s > 0 else "-" for s in model.modes[asp.sheet])
        joints, valid = solve(d, poses, name)
        assert (valid & (configuration_report(d, poses, joints)["det"] == asp.sign)).all(), asp.id
    assert pieces > 0  # some proven through pieces outside the inside leaves
