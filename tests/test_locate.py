from __future__ import annotations

import numpy as np
import pytest
from reference import Design, workspace_grid

from region_engine import locate, region_of, resolution
from region_engine.mechanisms.five_bar import PAPER_DESIGN


@pytest.mark.slow
def test_every_configuration_is_found_and_true(paper_model):
    """Configurations match an independent IK; each has its aspect's working mode and sign."""
    mech = paper_model.mechanism
    rng = np.random.default_rng(11)
    pts = rng.uniform(*paper_model.box, size=(4000, 2))
    loc = locate(paper_model, pts)
    step = 1e-3  # reference classification of tiny cells centred on the points
    for s, mode in enumerate(paper_model.modes):
        ok = loc.valid[:, s]
        ref = np.array(
            [
                workspace_grid(Design.of(PAPER_DESIGN), (p - step / 2, p + step / 2), step)["sign"][mode][0, 0]
                for p in pts
            ]
        )
        assert np.array_equal(np.where(ok, loc.det_sign[:, s], 0), ref)
        q = loc.joints[ok, s]
        assert np.abs(mech.constraints(pts[ok], q)).max() < 1e-9
        assert (mech.branch_signs(pts[ok], q) == np.asarray(mode)).all()
        have = ok & (loc.aspect[:, s] >= 0)
        for a in np.unique(loc.aspect[have, s]):
            asp = paper_model.aspects[a]
            assert asp.mode == mode
            assert (loc.det_sign[have & (loc.aspect[:, s] == a), s] == asp.sign).all()
    res = resolution(loc)
    assert (res[loc.valid] != "").all()
    assert (res == "cell").sum() > 0.98 * loc.valid.sum()
    reg = region_of(paper_model, loc)
    assert ((reg >= 0) == (loc.aspect >= 0)).all()


def test_points_near_a_boundary_are_resolved_by_a_local_check(paper_model):
    """Points in boundary cells: the local check assigns the aspect of nearby inside cells."""
    tree = paper_model.trees[0]
    ids = np.flatnonzero(tree.label == 3)[::50]
    lo, hi = tree.bounds(ids)
    pts = 0.5 * (lo + hi)
    loc = locate(paper_model, pts)
    res = resolution(loc)[:, 0]
    assert (res == "local-check").sum() > 10
    # a resolved aspect agrees with the one found a hair further inside, when that is certified
    mech = paper_model.mechanism
    for i in np.flatnonzero(res == "local-check")[:40]:
        a = loc.aspect[i, 0]
        inner = np.flatnonzero(paper_model.aspect_of[0] == a)
        c_lo, c_hi = tree.bounds(inner)
        centres = 0.5 * (c_lo + c_hi)
        nearest = centres[np.argmin(np.linalg.norm(centres - pts[i], axis=1))]
        assert np.linalg.norm(nearest - pts[i]) < 0.1
        assert mech.inverse_kinematics(pts[i : i + 1], paper_model.modes[0]).valid[0]


def test_outside_points_have_no_configuration(paper_model):
    loc = locate(paper_model, np.array([[100.0, 100.0], [3.5, -4.9], [-20, 0]]))
    assert not loc.valid.any() and (loc.aspect == -1).all()


def test_coincident_elbows_are_a_parallel_singularity(paper_model):
    """L1 = L3 and L2 = L4: with both elbows at the meeting point C of the proximal circles, P
    can be anywhere on the circle of radius L2 about C and det A = 0 all along it (design notes).
    No configuration there may be reported valid, whatever sign rounding gives det A."""
    mech = paper_model.mechanism
    c = np.array([3.5, np.sqrt(8.0**2 - 3.5**2)])
    ang = np.linspace(0.2, 2.9, 60)
    pts = c + 5.0 * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    loc = locate(paper_model, pts)
    coincide = 0
    for s, mode in enumerate(paper_model.modes):
        ik = mech.inverse_kinematics(pts, mode)
        e = mech.elbows(np.nan_to_num(ik.joints))
        on = ik.reach.all(axis=1) & (np.linalg.norm(e[:, 0] - e[:, 1], axis=1) < 1e-6)
        coincide += int(on.sum())
        assert not loc.valid[on, s].any()
        assert (loc.aspect[on, s] == -1).all()
    assert coincide >= 10


def test_start_joints_compare_modulo_2_pi_only_for_angles(paper_model):
    """A five-bar start configuration matches modulo 2 pi (angles); a 3-RPR's joints are leg
    lengths, so [rho_1 + 2 pi, rho_2, rho_3] is another (invalid) configuration, not the same."""
    import reference3 as ref

    from region_engine import build_model, design_from_dict
    from region_engine.errors import QueryError
    from region_engine.tasks.locate import match_start

    p = np.array([[0.0, 6.0]])
    loc = locate(paper_model, p)
    s = int(np.flatnonzero(loc.valid[0])[0])
    shifted = loc.joints[0, s] + np.array([2 * np.pi, -4 * np.pi])
    assert match_start(paper_model, loc, shifted) == s

    model = build_model(design_from_dict(ref.INNOCENTI_3RPR), depth=5)
    pose = np.array([[8.0, 8.0, 0.5]])
    loc = locate(model, pose)
    rho = loc.joints[0, 0]
    assert loc.valid[0, 0] and np.allclose(rho, ref.inverse_kinematics(ref.INNOCENTI_3RPR, pose, "")["joints"][0])
    assert match_start(model, loc, rho) == 0
    for leg in range(3):
        wrong = rho.copy()
        wrong[leg] += 2 * np.pi
        with pytest.raises(QueryError) as exc:
            match_start(model, loc, wrong)
        assert exc.value.field == "start.joints"
