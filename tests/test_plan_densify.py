"""Densification's IK (tasks/plan_densify.py): the compiled path (the mechanism's all_modes_small)
gives _solve's answer, joints and validity, pose for pose (poses near the serial singularities
included: those it leaves to _solve), and densified points are their poses' configurations by the
tests' own kinematics with joint steps of at most STEP."""

from __future__ import annotations

import numpy as np
from plan_checker import Design, solve

from region_engine.mechanisms.five_bar import PAPER_DESIGN
from region_engine.mechanisms.mechanism import angular_joints, mode_name
from region_engine.tasks import point_to_point
from region_engine.tasks.plan_densify import STEP, _solve, _solve_compiled, densify


def test_compiled_configurations_are_solve_s(paper_model) -> None:
    mech = paper_model.mechanism
    lo, hi = paper_model.box
    rng = np.random.default_rng(5)
    p = lo + (hi - lo) * rng.random((4000, 2))
    for mode in paper_model.modes:
        for sign in (-1, 1):
            fast, ok_fast = _solve_compiled(mech, mode, sign, p)
            slow, ok_slow = _solve(mech, mode, sign, p)
            assert np.array_equal(ok_fast, ok_slow) and ok_fast.any()
            assert np.array_equal(fast[ok_fast], slow[ok_slow])


def test_densified_points_are_configurations(paper_model) -> None:
    d, mech = Design(PAPER_DESIGN), paper_model.mechanism
    way = np.array([[3.5, 8.0], [3.8, 8.3], [4.1, 8.1]])
    ans = point_to_point(paper_model, way.tolist())
    assert ans["feasible"] and ans["total_branch_changes"] == 0
    asp = next(a for a in paper_model.aspects if a.id == ans["witnesses"][0]["aspect"])
    mode = paper_model.modes[asp.sheet]
    (poses, q), (one, q_one) = densify(mech, mode, asp.sign, [way, way[:1]], angular_joints(mech))
    assert np.array_equal(poses[0], way[0]) and np.array_equal(poses[-1], way[-1]) and len(one) == 1
    for p, j in ((poses, q), (one, q_one)):
        ref, valid = solve(d, p, mode_name(mode))
        assert valid.all() and np.abs(np.angle(np.exp(1j * (ref - j)))).max() < 1e-9
    assert np.abs(np.diff(q, axis=0)).max() <= STEP + 1e-12 and len(poses) > 5


def test_paths_of_several_modes_densify_as_each_alone(paper_model) -> None:
    """Paths of different working modes and signs densified in one call (a mode per path, one IK
    call a round) are each path densified alone in its mode, array for array; per-row modes in
    the compiled IK are _solve's per mode."""
    mech, angular = paper_model.mechanism, angular_joints(paper_model.mechanism)
    ways, modes, signs = [], [], []
    assert [tuple(m) for m in paper_model.modes] == [tuple(m) for m in mech.modes]  # a sheet indexes mech.modes
    for points in ([[3.5, 8.0], [3.8, 8.3], [4.1, 8.1]], [[8.0, 3.0], [7.5, 3.5]], [[0.5, 4.3], [0.3, 9.0]]):
        way = np.array(points)
        ans = point_to_point(paper_model, way.tolist())
        if not (ans["feasible"] and ans["total_branch_changes"] == 0):
            continue
        asp = next(a for a in paper_model.aspects if a.id == ans["witnesses"][0]["aspect"])
        ways.append(way)
        modes.append(asp.sheet)
        signs.append(asp.sign)
    assert len(set(modes)) >= 2  # the test mixes modes
    together = densify(mech, np.array(modes), np.array(signs), ways, angular)
    for way, m, s, (poses, q) in zip(ways, modes, signs, together, strict=True):
        ((alone_p, alone_q),) = densify(mech, paper_model.modes[m], s, [way], angular)
        assert np.array_equal(poses, alone_p) and np.array_equal(q, alone_q)
    lo, hi = paper_model.box
    p = lo + (hi - lo) * np.random.default_rng(6).random((3000, 2))
    w, sign = np.arange(3000) % len(mech.modes), np.where(np.arange(3000) % 3 == 0, 1, -1)
    fast, ok = _solve_compiled(mech, w, sign, p)
    for m, mode in enumerate(mech.modes):
        for s in (-1, 1):
            rows = (w == m) & (sign == s)
            slow, ok_slow = _solve(mech, mode, s, p[rows])
            assert np.array_equal(ok[rows], ok_slow) and np.array_equal(fast[rows][ok_slow], slow[ok_slow])
