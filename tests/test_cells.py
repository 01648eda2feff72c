"""Cell labels are proofs: exact evaluation at random points of labelled cells agrees."""

from __future__ import annotations

import numpy as np

from region_engine.paving.labels import BOUNDARY, INSIDE_NEG, INSIDE_POS, OUTSIDE


def test_inside_and_outside_cells_hold_at_random_points(paper_model):
    rng = np.random.default_rng(7)
    mech = paper_model.mechanism
    checked = 0
    for s, mode in enumerate(paper_model.modes):
        tree = paper_model.trees[s]
        for label, sign in ((INSIDE_POS, 1), (INSIDE_NEG, -1), (OUTSIDE, 0)):
            ids = np.flatnonzero(tree.label == label)
            ids = rng.choice(ids, size=min(3000, len(ids)), replace=False)
            lo, hi = tree.bounds(ids)
            pts = (lo[:, None] + rng.uniform(size=(len(ids), 8, 2)) * (hi - lo)[:, None]).reshape(-1, 2)
            ik = mech.inverse_kinematics(pts, mode)
            if sign == 0:
                assert not ik.valid.any()
            else:
                assert ik.valid.all()
                det = mech.det_a(pts, ik.joints)
                assert (np.sign(det) == sign).all()
                assert (mech.branch_signs(pts, ik.joints) == np.asarray(mode)).all()
            checked += len(pts)
    assert checked > 50_000


def test_tree_is_adaptive_and_leaves_tile_the_box(paper_model):
    for tree in paper_model.trees:
        vol = tree.volume(np.arange(len(tree.label))).sum()
        assert np.isclose(vol, np.prod(tree.box_hi - tree.box_lo))
        assert (tree.level[tree.label == BOUNDARY] == tree.depth).all()
        assert tree.level.min() < tree.depth - 4
    uniform = len(paper_model.modes) * 4**paper_model.depth
    assert paper_model.stats["cells_evaluated"] * 20 < uniform


def test_transitions_lie_on_the_named_legs_singularity(paper_model):
    mech = paper_model.mechanism
    assert paper_model.transitions
    for t in paper_model.transitions:
        a, b = paper_model.aspects[t.a], paper_model.aspects[t.b]
        assert a.sign == b.sign and a.region == b.region
        differ = [j for j in range(mech.n_legs) if a.mode[j] != b.mode[j]]
        assert differ == [t.leg]
        p, q = np.asarray([t.point]), np.asarray([t.joints])
        assert np.abs(mech.constraints(p, q)).max() < 1e-9
        b_jj = mech.b_diag(p, q)[0]
        scale = 2 * mech.proximal * mech.distal
        assert abs(b_jj[t.leg]) < 1e-6 * scale[t.leg]
        other = 1 - t.leg
        assert abs(b_jj[other]) > 1e-3 * scale[other]
        assert np.sign(mech.det_a(p, q)[0]) == a.sign
        lo, hi = mech.joint_limits.T
        assert np.all((q[0] >= lo - 1e-12) & (q[0] <= hi + 1e-12))
