"""The proofs plans rest on, checked against the tests' own kinematics: segments walked through
inside leaves (paving/walk.py), a revolute leg's reach along a segment (mechanisms/rr_leg.py),
the 3-RPR's part retractions and the 3-RRR's segments through a leg folded onto its base."""

from __future__ import annotations

import itertools

import numpy as np
from plan_checker import Design, configuration_report, solve
from reference3 import INNOCENTI_3RPR, RRR_LIMITED, exact_sign

from region_engine import design_from_dict
from region_engine.mechanisms.five_bar import PAPER_DESIGN
from region_engine.mechanisms.rr_leg import reaches_along
from region_engine.paving.labels import INSIDE_NEG, INSIDE_POS
from region_engine.paving.walk import walk_segments

RNG = np.random.default_rng(7)


def test_walked_segments_are_valid(paper_model) -> None:
    """Segments the walk proves stay valid in the sheet with the sign (sampled by the reference)."""
    d = Design(PAPER_DESIGN)
    proven = 0
    for sheet, mode in enumerate(paper_model.modes):
        tree = paper_model.trees[sheet]
        name = "".join("+" if s > 0 else "-" for s in mode)
        for sign, label in ((1, INSIDE_POS), (-1, INSIDE_NEG)):
            lo, hi = tree.bounds(RNG.choice(np.flatnonzero(tree.label == label), 400))
            p = lo + (hi - lo) * RNG.random(lo.shape)
            q = np.roll(p, 1, axis=0) * 0.3 + p * 0.7  # short and long segments
            ok = walk_segments(tree, tree.label == label, p, q)
            rows = np.flatnonzero(ok)
            t = np.linspace(0, 1, 41)
            poses = (p[rows, None] + t[None, :, None] * (q - p)[rows, None]).reshape(-1, 2)
            qs, valid = solve(d, poses, name)
            assert (valid & (configuration_report(d, poses, qs)["det"] == sign)).all(), name
            proven += len(rows)
            assert (~ok).any()  # some segments leave the cells: the walk does not prove everything
    assert proven > 1000


def test_reach_along_a_segment_is_exact() -> None:
    """reaches_along says True exactly when every sampled point of the path is within the
    annulus |a - b| <= r <= a + b (but for paths grazing it by less than the sampling)."""
    base, a, b = np.array([1.0, -2.0]), 6.0, 4.5
    for _ in range(3):
        b0 = base + RNG.uniform(-11, 11, (1000, 2))
        b1 = b0 + RNG.normal(0, 3, (1000, 2))
        got = reaches_along(base, a, b, b0, b1)
        t = np.linspace(0, 1, 1001)
        r = np.linalg.norm(b0[:, None] + t[None, :, None] * (b1 - b0)[:, None] - base, axis=-1)
        inside = ((r <= a + b) & (r >= abs(a - b))).all(axis=1)
        clear = ((r < a + b - 1e-3) & (r > abs(a - b) + 1e-3)).all(axis=1)
        assert not (got & ~inside).any()  # never claims a path that leaves the annulus
        assert got[clear].all()  # always claims one well within it
        assert got.any() and (~got).any()


def test_part_retractions_stay_valid() -> None:
    """A valid pose of a connected cell slid to its corner K along the proof's axes stays valid
    with the part's sign (the reference samples the slides)."""
    mech = design_from_dict(INNOCENTI_3RPR)
    from region_engine import build_model
    from region_engine.paving.retraction import retractions

    model = build_model(mech, 5)
    tree = model.trees[0]
    conn = np.flatnonzero(tree.label >= 4)
    lo, hi = tree.bounds(RNG.choice(conn, min(60, len(conn)), replace=False))
    checked = 0
    for sign in (1, -1):
        ok, corner, order = retractions(mech, lo, hi, (), np.full(len(lo), sign))
        for i in np.flatnonzero(ok):
            x = lo[i] + (hi[i] - lo[i]) * RNG.random((200, 3))
            x = x[exact_sign(INNOCENTI_3RPR, x, "") == sign][:5]
            for start in x:
                path = [start]
                for axis in order[i]:
                    nxt = path[-1].copy()
                    nxt[axis] = corner[i][axis]
                    path.append(nxt)
                t = np.linspace(0, 1, 25)
                poses = np.concatenate([p + t[:, None] * (q - p) for p, q in itertools.pairwise(path)])
                assert (exact_sign(INNOCENTI_3RPR, poses, "") == sign).all()
                checked += 1
    assert checked >= 10


def _proven_fold_pair(mech, fold, joints, leg, t, s, mode, flipped):
    """With the folded leg's joint at t: (det A sign, step, the two ends fold +- step across the
    fold in the leg's direction of motion) when det A is away from 0 there and both segments from
    the fold (one per branch of the leg) are proven, else None."""
    q = joints.copy()
    q[leg] = t
    det = mech.det_a(fold[None], q[None])[0]
    if abs(det) < 1e-6:
        return None
    sign = int(np.sign(det))
    delta = t + s * np.pi / 2
    step = 0.05 * np.r_[np.cos(delta), np.sin(delta), np.zeros(len(fold) - 2)]
    ends = np.stack([fold + step, fold - step])
    if not (mech.fold_segments(fold, ends[:1], mode, leg, sign)[0]
            and mech.fold_segments(fold, ends[1:], flipped, leg, sign)[0]):  # fmt: skip
        return None
    return sign, step, ends


def test_segments_through_a_folded_leg() -> None:
    """rrr-limited's leg 3 (a = b) folded onto its base: the segments a plan takes through the fold
    (B_3 on one line through A_3, the leg's joint continuous) are proven, and valid by the
    reference; a segment that leaves the valid set is not proven."""
    mech = design_from_dict(RRR_LIMITED)
    leg = 2
    plat = mech.plat
    proven_pairs = 0
    for phi in np.linspace(-1.2, 1.2, 5):
        ang = phi + plat.c_angle[leg]
        fold = np.r_[mech.bases[leg] - plat.c_norm[leg] * np.array([np.cos(ang), np.sin(ang)]), phi]
        for signs in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            for s in (1, -1):
                mode = (*signs, s)
                flipped = (*signs, -s)
                ik = mech.inverse_kinematics(fold[None], mode)
                if not (ik.reach[0, :2].all() and ik.in_limits[0, :2].all()):
                    continue
                for t in np.linspace(*mech.joint_limits[leg], 6)[1:-1]:
                    pair = _proven_fold_pair(mech, fold, ik.joints[0], leg, t, s, mode, flipped)
                    if pair is None:
                        continue
                    sign, step, ends = pair
                    proven_pairs += 1
                    u = np.linspace(0.02, 1, 30)[:, None]
                    for end, m in ((ends[0], mode), (ends[1], flipped)):
                        name = "".join("+" if x > 0 else "-" for x in m)
                        poses = fold + u * (end - fold)
                        assert (exact_sign(RRR_LIMITED, poses, name) == sign).all()
                    far = fold + 40 * step  # 2 units out: leaves the valid set of some mode
                    if (exact_sign(RRR_LIMITED, fold + u * (far - fold), "".join(
                            "+" if x > 0 else "-" for x in mode)) != sign).any():
                        assert not mech.fold_segments(fold, far[None], mode, leg, sign)[0]
    assert proven_pairs >= 5


FOLD_FIVE_BAR = {"kind": "five-bar", "bases": [[0, 0], [7, 0]], "proximal": [6, 6], "distal": [6, 6],
                 "joint_limits": [[0, np.pi], [0, np.pi]]}  # fmt: skip


def test_five_bar_segments_through_a_folded_leg() -> None:
    """The five-bar with a = b (P on a leg's base folds it): the segments a plan takes through the
    fold (P on one line through the base, the folded joint continuous), proven by the same code as
    the 3-RRR's (rr_leg.prove_fold_segments), are valid in their modes with det A of the sign by
    the tests' own five-bar reference; a segment leaving the valid set is not proven."""
    from reference import Design as Design2
    from reference import exact_sign as exact_sign2

    mech = design_from_dict(FOLD_FIVE_BAR)
    ref = Design2.of(FOLD_FIVE_BAR)
    proven_pairs = refused = 0
    u = np.linspace(0.02, 1, 30)[:, None]
    for leg in (0, 1):
        k = 1 - leg
        fold = mech.bases[leg].astype(float)
        for s_k in (1, -1):
            for s in (1, -1):
                mode, flipped = [0, 0], [0, 0]
                mode[k] = flipped[k] = s_k
                mode[leg], flipped[leg] = s, -s
                ik = mech.inverse_kinematics(fold[None], tuple(mode))
                if not (ik.reach[0, k] and ik.in_limits[0, k]):
                    continue
                for t in np.linspace(*mech.joint_limits[leg], 7)[1:-1]:
                    pair = _proven_fold_pair(mech, fold, ik.joints[0], leg, t, s, tuple(mode), tuple(flipped))
                    if pair is None:
                        continue
                    sign, step, ends = pair
                    proven_pairs += 1
                    for end, m in ((ends[0], mode), (ends[1], flipped)):
                        assert (exact_sign2(ref, fold + u * (end - fold), tuple(m)) == sign).all()
                    far = fold + 200 * step  # 10 units out: past the leg's reach 2a = 12 or the other's
                    if (exact_sign2(ref, fold + u * (far - fold), tuple(mode)) != sign).any():
                        assert not mech.fold_segments(fold, far[None], tuple(mode), leg, sign)[0]
                        refused += 1
    assert proven_pairs >= 4 and refused >= 1
