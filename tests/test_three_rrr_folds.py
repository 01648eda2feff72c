"""Joins through a 3-RRR leg with a_1 = b_1, folded at B_1 = A_1 where it turns freely.

The design is tests/reference3.py's RRR_LIMITED with a_1 = b_1 = 6 (leg 3 has a_3 = b_3 already).
Leg 1 folded puts B_1 on A_1, a line of poses (one per orientation) that no cell sees; there the
engine proves joins along paths of configurations (mechanisms/three_rrr_folds.py). Here each such
join is checked with the reference's kinematics along a path built independently: hold theta_1 at
the via's value and turn B_1 about its elbow through A_1. At this depth two pairs of aspects are
joined ONLY through this fold (3 N-regions without these transitions, 2 with them).
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
import reference3 as ref
from fold_paths import fold_path, held_leg_ok

from region_engine import build_model, design_from_dict
from region_engine.mechanisms.mechanism import mode_name
from region_engine.tasks.locate import locate

DESIGN = {**ref.RRR_LIMITED, "proximal": [6.0, 5.5, 5.0], "distal": [6.0, 5.0, 5.0]}
DEPTH = 6
LEG = 0  # the leg made free here; leg 3 (index 2) has a_3 = b_3 in RRR_LIMITED itself
FREE_LEGS = (0, 2)


@pytest.fixture(scope="module")
def model():
    return build_model(design_from_dict(DESIGN), DEPTH)


def _free_folds(model, leg: int = LEG) -> list:
    bases = np.asarray(DESIGN["bases"])
    out = []
    for t in model.transitions:
        b_pt = ref.platform_points(DESIGN, np.asarray(t.point)[None])[0, t.leg]
        if t.leg == leg and np.hypot(*(b_pt - bases[leg])) < 1e-9:
            out.append(t)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("leg", FREE_LEGS)
def test_joins_through_the_free_fold_hold_with_the_reference_kinematics(model, leg):
    """For each transition through B_i = A_i (legs 1 and 3): the via configuration is valid for both aspects
    (held leg reaches, other legs within limits, det A of the join's sign); along tau in [-1, 1]
    (2001 samples) the valid part of the path starts at the via on both sides, leg i's joint is
    the held one there (the reference's IK in the side's mode gives it), and the first pose of
    it located in an aspect of the side's sheet is in the transition's aspect of that sheet."""
    folds = _free_folds(model, leg)
    assert folds
    taus = np.linspace(0.0, 1.0, 2001)
    for t in folds:
        pa, pb = model.aspects[t.a], model.aspects[t.b]
        assert pa.sign == pb.sign and pa.mode[leg] == -pb.mode[leg]
        theta = t.joints[leg]
        for p in (pa, pb):
            assert held_leg_ok(DESIGN, np.asarray(t.point), leg, theta, mode_name(p.mode), pa.sign)[0]
        for side in (1, -1):
            poses = fold_path(DESIGN, np.asarray(t.point), leg, theta, side * taus)
            aspect = t.a if pa.mode[leg] == -side else t.b  # (E - A) x (B - E) = -a b sin(tau)
            mode = mode_name(model.aspects[aspect].mode)
            good = held_leg_ok(DESIGN, poses, leg, theta, mode, pa.sign)
            stop = int(np.argmin(good)) if not good.all() else len(good)
            assert stop > 10, (t, side)
            ik = ref.inverse_kinematics(DESIGN, poses[1:stop], mode)
            assert np.abs(np.angle(np.exp(1j * (ik["joints"][:, leg] - theta)))).max() < 1e-9
            found = locate(model, poses[1:stop]).aspect[:, model.aspects[aspect].sheet]
            if (found >= 0).any():
                assert found[found >= 0][0] == aspect, (t, side)
            else:  # the path stays in boundary cells: a sampled straight move to the aspect's cells
                assert _sampled_link(model, poses[1:stop:50], aspect, mode), (t, side)


def _sampled_link(model, poses: np.ndarray, aspect: int, mode: str) -> bool:
    """Some pose links to the nearest cell centre of `aspect` by a straight move along which the
    reference finds a configuration in `mode` with the aspect's det A sign (400 samples)."""
    sheet = model.aspects[aspect].sheet
    tree = model.trees[sheet]
    lo, hi = tree.bounds(np.flatnonzero(model.aspect_of[sheet] == aspect))
    centres = 0.5 * (lo + hi)
    for p in poses:
        c = centres[np.argmin(np.linalg.norm((centres - p) / (tree.box_hi - tree.box_lo), axis=1))]
        line = p + np.linspace(0, 1, 400)[:, None] * (c - p)
        if (ref.exact_sign(DESIGN, line, mode) == model.aspects[aspect].sign).all():
            return True
    return False


@pytest.mark.slow
def test_some_aspects_are_joined_only_through_the_free_fold(model):
    folds = _free_folds(model)
    g = nx.Graph()
    g.add_nodes_from(range(len(model.aspects)))
    g.add_edges_from((t.a, t.b) for t in model.transitions if t not in folds)
    assert nx.number_connected_components(g) > len(model.regions)
    assert any(not nx.has_path(g, t.a, t.b) for t in folds)


def test_fold_families_do_not_depend_on_the_limits_numbers():
    """Families (bridges whose ends all share one R_j) from limits shifted by full turns are the
    same groups. The arc index is now 0..2 relative to the limits, so packing (leg, combination,
    orientation, arc) into one key is injective by construction (before, arcs of large limits went
    past their 8 slots; a collision then needed arcs 8 apart in one design, which limits under a
    full turn do not give, so this test passes on the old code too: it guards the property)."""
    shifted = {
        **ref.RRR_LIMITED,
        "joint_limits": [[x + 8 * np.pi for x in lim] for lim in ref.RRR_LIMITED["joint_limits"]],
    }

    def groups(design: dict) -> set:
        out: dict[int, set] = {}
        for b in design_from_dict(design).fold_bridges(0.64):
            if b.family >= 0:
                out.setdefault(b.family, set()).add((b.leg, tuple(np.round(b.via_point, 9))))
        return {frozenset(g) for g in out.values()}

    plain = groups(ref.RRR_LIMITED)
    assert plain and groups(shifted) == plain
