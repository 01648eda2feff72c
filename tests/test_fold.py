"""Joins through a folded leg (a_j = b_j, or a fold gap far below a cell): issue 10, part 4.

With a = b the folded leg puts P on its base, where the leg turns freely, so both branches
meet at one workspace point over an interval of joint values; no workspace cell sees it.
Counts are checked against the joint-space reference, the bridges' paths against the
reference's own direct kinematics, and the answers' transition configurations exactly.
"""

from __future__ import annotations

import numpy as np
import pytest
from reference import Design, JointReference, _circle_meet, _cross, joint_space_classes

from region_engine import build_model, design_from_dict
from region_engine.tasks.point_to_point import point_to_point

PI = np.pi
TASK = [[9.674, 3.7463], [0.0951, 1.6084]]


def fold_design(distal: float) -> dict:
    return {
        "kind": "five-bar",
        "bases": [[0, 0], [7, 0]],
        "proximal": [6, 6],
        "distal": [distal, distal],
        "joint_limits": [[0, PI], [0, PI]],
    }


@pytest.fixture(scope="module")
def equal_model():
    return build_model(design_from_dict(fold_design(6.0)), depth=9)


def per_class(model) -> dict:
    out: dict = {}
    for a in model.aspects:
        out[(a.sign, a.mode)] = out.get((a.sign, a.mode), 0) + 1
    return out


@pytest.mark.parametrize("distal", [6.0, 5.999])
def test_n_regions_match_the_joint_space_reference(distal, equal_model):
    des = Design.of(fold_design(distal))
    model = equal_model if distal == 6.0 else build_model(design_from_dict(fold_design(distal)), depth=9)
    ref = JointReference(des, n=1000)
    assert len(model.regions) == 2 * len(np.unique(ref.domain[ref.domain > 0])) == 2
    assert per_class(model) == {k: v for k, v in joint_space_classes(des).items() if v}


def test_the_issue_task_is_feasible_through_the_fold(equal_model):
    model, mech = equal_model, equal_model.mechanism
    # independently: one R_j of the joint-space reference holds a configuration of both points
    ref = JointReference(Design.of(fold_design(6.0)), n=1000)
    confs = ref.configurations(np.asarray(TASK))
    assert {c[0] for c in confs[0]} & {c[0] for c in confs[1]}
    r = point_to_point(model, TASK)
    assert r["feasible"] and r["total_branch_changes"] >= 1
    region = next(x for x in model.regions if x.id == r["region"])
    lo, hi = mech.joint_limits.T
    vias = [ch["via"] for pair in r["branch_changes"] for ch in pair["changes"]]
    for ch in (ch for pair in r["branch_changes"] for ch in pair["changes"]):
        p, q, leg = np.asarray([ch["via"]["point"]]), np.asarray([ch["via"]["joints"]]), ch["leg"] - 1
        assert np.abs(mech.constraints(p, q)).max() < 1e-9
        assert np.all((q[0] >= lo) & (q[0] <= hi))
        assert abs(mech.b_diag(p, q)[0, leg]) < 1e-9
        det = mech.det_a(p, q)[0]
        assert np.sign(det) == region.sign and abs(det) > 1e-3
    assert any(np.linalg.norm(np.asarray(v["point"]) - mech.bases, axis=1).min() < 1e-12 for v in vias)


def test_fold_bridges_hold_against_the_reference_kinematics(equal_model):
    """Each bridge's path, sampled densely with the reference's direct kinematics: det A keeps
    the bridge's sign, joints stay in limits, the ends' branches differ in the folded leg only."""
    mech = equal_model.mechanism
    des = Design.of(fold_design(6.0))
    bridges = mech.fold_bridges(1.0)
    assert len(bridges) > 50
    for br in bridges[::7]:
        q0 = np.asarray(br.via_joints)
        for mode, point, q1 in br.ends:
            qs = q0 + np.linspace(0, 1, 400)[:, None] * (np.asarray(q1) - q0)
            assert np.all((qs >= des.limits[:, 0]) & (qs <= des.limits[:, 1]))
            c = des.bases[0] + des.proximal[0] * np.stack([np.cos(qs[:, 0]), np.sin(qs[:, 0])], -1)
            d = des.bases[1] + des.proximal[1] * np.stack([np.cos(qs[:, 1]), np.sin(qs[:, 1])], -1)
            ps = []
            for side in (1, -1):
                p, ok = _circle_meet(c, des.distal[0], d, des.distal[1], side)
                assert ok.all()
                ps.append(p)
            sides = [np.sign(_cross(p - c, p - d)) for p in ps]
            p = ps[0] if sides[0][0] == br.sign else ps[1]
            assert np.all(np.sign(_cross(p - c, p - d)) == br.sign)
            assert np.allclose(p[0], br.via_point, atol=1e-9) and np.allclose(p[-1], point, atol=1e-9)
            s = [np.sign(_cross(e[-1] - des.bases[j], p[-1] - e[-1])) for j, e in enumerate((c, d))]
            assert tuple(int(x) for x in s) == tuple(mode)
        assert br.ends[0][0][br.leg] != br.ends[1][0][br.leg]
        assert br.ends[0][0][1 - br.leg] == br.ends[1][0][1 - br.leg]


def test_a_fold_family_turns_its_leg_through_regular_configurations(equal_model):
    """a = b: bridges of one family share P = A_j and theta_k; turning theta_j between their
    vias (reference kinematics) keeps det A's sign and the joints in limits."""
    mech = equal_model.mechanism
    des = Design.of(fold_design(6.0))
    fams: dict = {}
    for br in mech.fold_bridges(1.0):
        assert br.family >= 0
        fams.setdefault(br.family, []).append(br)
    assert len(fams) >= 4
    for members in fams.values():
        j = members[0].leg
        qs = np.asarray([br.via_joints for br in members])
        assert np.allclose(qs[:, 1 - j], qs[0, 1 - j]) and len({br.sign for br in members}) == 1
        p = des.bases[j]
        assert all(np.allclose(br.via_point, p) for br in members)
        th = np.linspace(qs[:, j].min(), qs[:, j].max(), 2000)
        assert np.all((th >= des.limits[j, 0]) & (th <= des.limits[j, 1]))
        ej = des.bases[j] + des.proximal[j] * np.stack([np.cos(th), np.sin(th)], -1)
        ek = des.bases[1 - j] + des.proximal[1 - j] * np.array([np.cos(qs[0, 1 - j]), np.sin(qs[0, 1 - j])])
        c, d = (ej, ek) if j == 0 else (ek, ej)
        assert np.all(np.sign(_cross(p - c, p - d)) == members[0].sign)
