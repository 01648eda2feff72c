"""Self-checks of the 3-DOF reference (tests/reference3.py): its IK, det A, grid and seam logic.

The reference is what the engine is compared against, so it is checked here against facts that
do not use its own formulas: link lengths, the rigid platform, a finite-difference Jacobian of
the constraint equations, stability under refinement, and a hand-made grid crossing the seam.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from reference3 import (
    DESIGNS3,
    INNOCENTI_3RPR,
    MODES_3RRR,
    RRR_FOLDING_LIMITED,
    RRR_LIMITED,
    PoseGrid,
    components,
    count_by_class,
    default_box,
    det_a,
    elbow,
    exact_path,
    exact_sign,
    exact_signs,
    exact_valid,
    in_angle_interval,
    inverse_kinematics,
    modes,
    n_regions,
    platform_points,
    pose_grid,
    significant,
    workspace_volume,
)
from scipy import ndimage

DESIGNS = DESIGNS3


def random_poses(design: dict, n: int, seed: int = 0) -> np.ndarray:
    lo, hi = default_box(design)
    return np.random.default_rng(seed).uniform(lo, hi, size=(n, 3))


def test_platform_is_rigid_and_placed_by_the_pose():
    poses = random_poses(INNOCENTI_3RPR, 500)
    b = platform_points(INNOCENTI_3RPR, poses)
    sides = [np.linalg.norm(b[:, i] - b[:, j], axis=1) for i, j in ((0, 1), (1, 2), (0, 2))]
    np.testing.assert_allclose(np.array(sides), np.broadcast_to([[17.04], [16.54], [20.84]], (3, 500)), atol=5e-4)
    # c_1 = (0, 0): B_1 is the frame origin; B_2 - B_1 points along phi (c_2 on the platform x axis)
    np.testing.assert_allclose(b[:, 0], poses[:, :2], atol=1e-12)
    ang = np.arctan2(b[:, 1, 1] - b[:, 0, 1], b[:, 1, 0] - b[:, 0, 0])
    np.testing.assert_allclose(np.mod(ang - poses[:, 2] + np.pi, 2 * np.pi) - np.pi, 0, atol=1e-12)


def test_rpr_ik_leg_lengths():
    poses = random_poses(INNOCENTI_3RPR, 2000)
    ik = inverse_kinematics(INNOCENTI_3RPR, poses, "")
    bases = np.asarray(INNOCENTI_3RPR["bases"])
    for i in range(3):
        d = ik["platform"][:, i] - bases[i]
        np.testing.assert_allclose(ik["joints"][:, i], np.sqrt((d * d).sum(1)), rtol=1e-12)
    inside = (ik["joints"] >= 10) & (ik["joints"] <= 32)
    np.testing.assert_array_equal(ik["in_limits"], inside)
    assert 0.05 < exact_valid(INNOCENTI_3RPR, poses, "").mean() < 0.95


@pytest.mark.parametrize("name", ["rrr-symmetric", "rrr-limited"])
def test_rrr_ik_link_lengths_branch_signs_and_angles(name):
    design = DESIGNS[name]
    poses = random_poses(design, 3000, seed=1)
    bases = np.asarray(design["bases"])
    for mode in MODES_3RRR:
        ik = inverse_kinematics(design, poses, mode)
        reach = ik["reach"]
        assert reach.any(axis=0).all()
        for i, ch in enumerate(mode):
            r, e, b = reach[:, i], ik["elbows"][:, i], ik["platform"][:, i]
            np.testing.assert_allclose(np.linalg.norm(e[r] - bases[i], axis=1), design["proximal"][i], rtol=1e-9)
            np.testing.assert_allclose(np.linalg.norm(b[r] - e[r], axis=1), design["distal"][i], rtol=1e-9)
            p, q = e[r] - bases[i], b[r] - e[r]
            cross = p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]
            assert np.all(np.sign(cross) == (1 if ch == "+" else -1))
            np.testing.assert_allclose(np.cos(ik["joints"][r, i]), p[:, 0] / design["proximal"][i], atol=1e-9)
            np.testing.assert_allclose(np.sin(ik["joints"][r, i]), p[:, 1] / design["proximal"][i], atol=1e-9)
            # reach is exactly the annulus |a - b| < |B - A| < a + b
            dist = np.linalg.norm(b - bases[i], axis=1)
            a_, b_ = design["proximal"][i], design["distal"][i]
            np.testing.assert_array_equal(r, (dist > abs(a_ - b_)) & (dist < a_ + b_))


def test_elbow_branch_convention_on_a_hand_example():
    # A = (0, 0), B = (2, 0), a = b = sqrt 2: the elbows are (1, -1) and (1, 1).
    # (E - A) x (B - E) for E = (1, -1): (1, -1) x (1, 1) = 2 > 0, so "+" is the elbow on the right.
    e, ok = elbow(np.zeros(2), np.sqrt(2), np.array([[2.0, 0.0]]), np.sqrt(2), +1)
    np.testing.assert_allclose(e, [[1.0, -1.0]], atol=1e-12)
    e, ok = elbow(np.zeros(2), np.sqrt(2), np.array([[2.0, 0.0]]), np.sqrt(2), -1)
    np.testing.assert_allclose(e, [[1.0, 1.0]], atol=1e-12)
    assert ok.all()


def _constraints(design: dict, poses: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """F_i = |B_i - P_i|^2 with P_i the fixed anchor of the distal link (A_i or the elbow E_i)."""
    b = platform_points(design, poses)
    return ((b - anchors) ** 2).sum(-1)


@pytest.mark.parametrize("name", ["innocenti", "rrr-symmetric", "rrr-limited"])
def test_det_a_is_the_constraint_jacobian(name):
    """With joints fixed, dF/dX = 2 * the contract's rows, so det(dF/dX) = 8 det A (central differences)."""
    design = DESIGNS[name]
    poses = random_poses(design, 400, seed=2)
    for mode in modes(design)[:3]:
        ik = inverse_kinematics(design, poses, mode)
        ok = ik["reach"].all(1)
        x = poses[ok]
        anchors = ik["platform"][ok] - ik["u"][ok]
        h = 1e-6
        jac = np.stack(
            [
                (
                    _constraints(design, x + h * np.eye(3)[k], anchors)
                    - _constraints(design, x - h * np.eye(3)[k], anchors)
                )
                / (2 * h)
                for k in range(3)
            ],
            -1,
        )
        ref = np.linalg.det(jac) / 8
        got = det_a(design, x, mode)
        np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-6 * np.abs(ref).max())


@pytest.mark.parametrize("name", ["innocenti", "rrr-symmetric", "rrr-limited"])
def test_fast_classification_agrees_with_plain_ik(name):
    design = DESIGNS[name]
    poses = random_poses(design, 4000, seed=3)
    fast = exact_signs(design, poses)
    lo, hi = design.get("orientation_limits", (-np.pi, np.pi))
    for mode in modes(design):
        ik = inverse_kinematics(design, poses, mode)
        ok = (ik["reach"] & ik["in_limits"]).all(1) & (poses[:, 2] >= lo) & (poses[:, 2] <= hi)
        want = np.where(ok, np.sign(det_a(design, poses, mode)), 0)
        np.testing.assert_array_equal(fast[mode], want)
        np.testing.assert_array_equal(exact_sign(design, poses, mode), want)
        np.testing.assert_array_equal(exact_valid(design, poses, mode, "+"), want == 1)
        assert (want != 0).any()


def test_angle_intervals_are_modulo_two_pi():
    a = np.array([-2.0, -2.5, 0.0, 2.0, 3.5, 10.0])
    for lo in (-np.pi, 0.0, 5.0):
        assert in_angle_interval(a, lo, lo + 2 * np.pi).all()
    # [3, 4] holds -2.5 (= 3.78 mod 2 pi), 3.5 and 10 (= 3.72), not -2 (= 4.28), 0 or 2
    np.testing.assert_array_equal(in_angle_interval(a, 3.0, 4.0), [False, True, False, False, True, True])


def test_rrr_limits_matter_and_full_turns_do_not():
    poses = random_poses(RRR_LIMITED, 4000, seed=4)
    free = copy.deepcopy(RRR_LIMITED)
    free["joint_limits"] = [[0.0, 2 * np.pi]] * 3
    free["orientation_limits"] = [-3.0, -3.0 + 2 * np.pi]
    full = copy.deepcopy(RRR_LIMITED)
    full["joint_limits"] = [[-5.0, -5.0 + 2 * np.pi]] * 3
    full["orientation_limits"] = [1.0, 1.0 + 2 * np.pi]
    for mode in MODES_3RRR:
        a = exact_sign(RRR_LIMITED, poses, mode)
        b = exact_sign(free, poses, mode)
        assert np.all((a == 0) | (a == b))  # limits only remove poses
        assert (a != b).any()  # and they do remove some
        np.testing.assert_array_equal(b, exact_sign(full, poses, mode))


def _serial_poses(design: dict, leg: int, radius: float, n: int, seed: int) -> np.ndarray:
    """Poses with |B_leg - A_leg| = radius (the leg stretched or folded), random phi and direction."""
    rng = np.random.default_rng(seed)
    phi = rng.uniform(*design.get("orientation_limits", (-np.pi, np.pi)), n)
    alpha = rng.uniform(-np.pi, np.pi, n)
    b = np.asarray(design["bases"][leg]) + radius * np.stack([np.cos(alpha), np.sin(alpha)], -1)
    c = np.asarray(design["platform"][leg])
    rc = np.stack([np.cos(phi) * c[0] - np.sin(phi) * c[1], np.sin(phi) * c[0] + np.cos(phi) * c[1]], -1)
    return np.column_stack([b - rc, phi])


@pytest.mark.parametrize("name", ["rrr-symmetric", "rrr-limited"])
def test_rrr_designs_have_serial_singularities_inside_the_limits(name):
    """Just inside a leg's stretched (or folded) radius, both of its branches are valid with one det A sign:
    a real transition between working modes that differ in that leg, for every leg."""
    design = DESIGNS[name]
    for leg in range(3):
        a, b = design["proximal"][leg], design["distal"][leg]
        radii = [a + b - 1e-7] + ([abs(a - b) + 1e-7] if a != b else [])
        for radius in radii:
            poses = _serial_poses(design, leg, radius, 4000, seed=leg)
            found = 0
            for mode in MODES_3RRR:
                if mode[leg] == "-":
                    continue
                other = mode[:leg] + "-" + mode[leg + 1 :]
                s1, s2 = exact_sign(design, poses, mode), exact_sign(design, poses, other)
                found += int(((s1 != 0) & (s1 == s2)).sum())
            assert found > 0, (leg, radius)


def _grid(design: dict, n: int) -> PoseGrid:
    lo, hi = default_box(design)
    return pose_grid(design, tuple((hi - lo) / n))


def test_innocenti_counts_and_volumes_stable_under_refinement():
    grids = [_grid(INNOCENTI_3RPR, n) for n in (64, 96)]
    totals = [workspace_volume(g) for g in grids]
    comps = [significant(components(g), t) for g, t in zip(grids, totals, strict=True)]
    assert count_by_class(comps[0]) == count_by_class(comps[1]) == {("", "+"): 1, ("", "-"): 1}
    assert totals[1] == pytest.approx(totals[0], rel=0.005)
    for a, b in zip(comps[0], comps[1], strict=True):
        assert b["volume"] == pytest.approx(a["volume"], rel=0.01)
        assert a["seam"] and b["seam"]  # both aspects cross phi = +-pi
        assert exact_sign(INNOCENTI_3RPR, np.array([b["pose"]]), "")[0] == (1 if b["sign"] == "+" else -1)


@pytest.mark.parametrize("name", ["rrr-symmetric", "rrr-limited"])
def test_rrr_counts_stable_under_refinement(name):
    grids = [_grid(DESIGNS[name], n) for n in (64, 96)]
    assert grids[0].periodic == (name == "rrr-symmetric")
    counts = [count_by_class(significant(components(g, samples=False), workspace_volume(g))) for g in grids]
    assert counts[0] == counts[1]
    assert sum(counts[0].values()) > len(MODES_3RRR)  # several aspects: more than one per working mode


def test_shifted_orientation_interval_gives_the_same_components():
    """[-pi, pi] and [0, 2 pi] are the same periodic axis: the seam moves, the aspects do not."""
    shifted = copy.deepcopy(INNOCENTI_3RPR)
    shifted["orientation_limits"] = [0.0, 2 * np.pi]
    a, b = _grid(INNOCENTI_3RPR, 64), _grid(shifted, 64)
    assert a.periodic and b.periodic
    ca, cb = (significant(components(g), workspace_volume(g)) for g in (a, b))
    assert count_by_class(ca) == count_by_class(cb)
    for x, y in zip(ca, cb, strict=True):
        assert y["volume"] == pytest.approx(x["volume"], rel=0.01)
    assert workspace_volume(a) == pytest.approx(workspace_volume(b), rel=0.005)


def _synthetic(sign: np.ndarray, periodic: bool) -> PoseGrid:
    return PoseGrid({}, np.zeros(3), np.ones(3), 1.0 / np.array(sign.shape), periodic, {"": sign}, 0.0)


def test_component_crossing_the_seam_is_counted_once():
    s = np.zeros((8, 8, 12), np.int8)
    s[2:5, 2:5, :3] = 1  # one blob split by the seam phi = lo / phi = hi
    s[2:5, 2:5, -2:] = 1
    s[6:8, 6:8, 0] = 1  # touches phi = lo only: its (x, y) cells are empty at phi = hi
    s[0, 0, -1] = 1  # touches phi = hi only, elsewhere
    s[5:7, 0:2, 4:8] = -1  # a minus blob away from the seam
    periodic = components(_synthetic(s, True))
    assert sorted((c["sign"], c["cells"], c["seam"]) for c in periodic) == [
        ("+", 1, False),
        ("+", 4, False),
        ("+", 45, True),
        ("-", 16, False),
    ]
    flat = components(_synthetic(s, False))
    assert sorted(c["cells"] for c in flat if c["sign"] == "+") == [1, 4, 18, 27]
    big = next(c for c in periodic if c["seam"])
    assert big["volume"] == pytest.approx(45 / s.size)


def test_seam_merge_uses_face_contact_only():
    s = np.zeros((4, 4, 6), np.int8)
    s[1, 1, 0] = 1
    s[2, 2, -1] = 1  # diagonal across the seam: corner contact, not a face
    assert len(components(_synthetic(s, True))) == 2
    s[2, 1, -1] = 1  # joins (2, 2) within the slice phi = hi
    s[1, 1, -1] = 1  # joins (2, 1), and faces (1, 1) at phi = lo across the seam
    comps = components(_synthetic(s, True))
    assert [c["cells"] for c in comps] == [4]


def test_exact_path_confirms_real_joins_and_rejects_false_ones():
    g = _grid(INNOCENTI_3RPR, 48)
    plus, minus = (next(c for c in significant(components(g), workspace_volume(g)) if c["sign"] == s) for s in "+-")
    # the deepest cell of the + aspect on the slice phi = lo whose face neighbour across the seam is also +
    s = g.sign[""]
    depth = ndimage.distance_transform_cdt((s[:, :, 0] == 1) & (s[:, :, -1] == 1))
    ii, jj = np.unravel_index(np.argmax(depth), depth.shape)
    assert depth[ii, jj] >= 3
    lo_pose, hi_pose = g.pose((ii, jj, 0)), g.pose((ii, jj, s.shape[2] - 1))
    assert exact_path(g, "", lo_pose, hi_pose) is True  # one step, across the seam
    assert exact_path(g, "", plus["pose"], lo_pose) is True
    assert exact_path(g, "", plus["pose"], minus["pose"]) is None  # different signs
    # a forged bridge of + cells through the - aspect: the grid says joined, the exact check does not
    forged = PoseGrid(g.design, g.lo, g.hi, g.steps, g.periodic, {"": s.copy()}, 0.0)
    a, b = (np.array(((np.array(p) - g.lo) / g.steps).astype(int)) for p in (plus["pose"], minus["pose"]))
    c = a.copy()
    for axis in range(3):  # a face-connected staircase from a to b, one axis at a time
        while c[axis] != b[axis]:
            c[axis] += np.sign(b[axis] - c[axis])
            forged.sign[""][tuple(c)] = 1
    assert exact_path(forged, "", plus["pose"], minus["pose"]) is False


def test_n_regions_of_one_working_mode_are_its_components():
    g = _grid(INNOCENTI_3RPR, 32)
    regs = n_regions(g)
    comps = components(g, samples=False)
    assert sorted(r["volume"] for r in regs) == pytest.approx(sorted(c["volume"] for c in comps))
    assert all(len(r["members"]) == 1 for r in regs)


def test_n_regions_join_across_serial_singularities_and_folds(monkeypatch):
    """The held-out limited design (issue 23): two N-regions over 0.5% of the workspace, one per
    det A sign. Without joins of configurations next to each other across a serial singularity
    each component stays alone; without the joins through a folded leg (B_i = A_i, where it turns
    freely) a det A < 0 component of 0.8% stays apart; the regions' volumes are those of the
    union of their cells, below the sum over members (working modes overlap in pose space)."""
    import reference3

    g = _grid(RRR_FOLDING_LIMITED, 48)
    total = workspace_volume(g)

    def big(regs):
        return sorted((r["sign"], round(r["volume"] / total, 3)) for r in regs if r["volume"] >= 0.005 * total)

    regs = n_regions(g)
    assert [s for s, _ in big(regs)] == [-1, 1]
    assert all(r["volume"] <= r["volume_bound"] + 1e-9 for r in regs)
    assert all(r["volume"] < r["volume_bound"] for r in regs if r["volume"] >= 0.005 * total)
    comps = [c for c in components(g, samples=False) if c["volume"] >= 0.005 * total]
    assert len(big(n_regions(g, tau=0.0))) >= len(comps) > 2
    monkeypatch.setattr(reference3, "_fold_joins", lambda *a: set())
    assert len(big(n_regions(g))) == 3
