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


def test_five_bar_enclose_modes_is_enclose_of_each_box_in_its_mode() -> None:
    """The five-bar's one call over boxes of all four modes (certify bisects both modes' pieces of a
    plan together; the build encloses a level at once) equals `enclose` per mode, field for field,
    with and without free constraints (an obstacle, link collisions, passive limits)."""
    from region_engine import design_from_dict

    circle = {"obstacles": [{"type": "circle", "center": [3.5, 4.0], "radius": 1.0}]}
    rng = np.random.default_rng(5)
    for extra in ({}, {**circle, "link_collisions": True, "passive_limits": [-1.5, 1.5]}):
        mech = design_from_dict({**PAPER_DESIGN, **extra})
        assert (mech.free_constraints is None) == (not extra)
        lo0, hi0 = mech.workspace_box()
        centre = rng.uniform(lo0, hi0, (3000, 2))
        half = rng.uniform(0, 0.05, (3000, 2)) * (hi0 - lo0)
        lo, hi = centre - half, centre + half
        which = rng.integers(0, len(mech.modes), len(lo))
        together = mech.enclose_modes(lo, hi, np.asarray(mech.modes)[which])
        for m, mode in enumerate(mech.modes):
            mine = which == m
            alone = mech.enclose(lo[mine], hi[mine], mode)
            for field in ("reach", "limits", "det_sign", "free", "culprit"):
                a, b = getattr(together, field), getattr(alone, field)
                assert (a is None and b is None) or np.array_equal(a[mine], b), (extra, mode, field)
