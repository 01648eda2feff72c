"""Joins a cell cannot show in 3-D (issue 23), on the held-out limited 3-RRR (tests/reference3.py
RRR_FOLDING_LIMITED: a = b, legs fold through B_i = A_i, half-turn joint limits) at depth 6:
transitions carried by connected leaves (regions/part_transitions.py), each verified on its leg's
serial singularity with the reference's own kinematics, and joins the cells alone miss."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
import reference3 as ref
from three_dof_checks import assert_transition_holds

from region_engine import build_model, design_from_dict
from region_engine.paving.labels import connected_signs, is_connected
from region_engine.regions.part_transitions import part_transitions
from region_engine.regions.transitions import find_transitions, transition_configurations

DESIGN = ref.RRR_FOLDING_LIMITED
DEPTH = 6


@pytest.fixture(scope="module")
def model():
    return build_model(design_from_dict(DESIGN), DEPTH)


def _groups(n: int, transitions) -> list[set[int]]:
    g = nx.Graph()
    g.add_nodes_from(range(n))
    g.add_edges_from((t.a, t.b) for t in transitions)
    return [set(c) for c in nx.connected_components(g)]


@pytest.mark.slow
def test_connected_parts_carry_transitions_the_cells_miss(model):
    """The cells' transitions alone (finest transition cells, folds) leave pairs of aspects
    apart that a configuration on a serial singularity inside a connected leaf joins; each such
    configuration lies in the interior of a connected leaf with a part of the transition's sign,
    and holds by the reference's kinematics."""
    mech, trees, modes = model.mechanism, model.trees, model.modes
    plain = find_transitions(mech, list(trees), modes, list(model.aspect_of))
    found = part_transitions(mech, list(trees), modes, list(model.aspect_of), list(model.part_of),
                             transition_configurations)  # fmt: skip
    assert found
    before = _groups(len(model.aspects), plain)
    where = {a: i for i, grp in enumerate(before) for a in grp}
    new = [f for f in found if where[f[0]] != where[f[1]]]
    assert new  # joins only connected leaves show at this depth
    for a, b, _, point, _, _ in found:
        sign = model.aspects[a].sign
        hit = False
        for s in (model.aspects[a].sheet, model.aspects[b].sheet):
            tree = trees[s]
            leaf = tree.locate(point[None])[0]
            if is_connected(tree.label[leaf]) and connected_signs(tree.label[leaf : leaf + 1])[0, 0 if sign > 0 else 1]:
                lo, hi = tree.bounds(np.array([leaf]))
                hit |= bool(np.all((point > lo[0]) & (point < hi[0])))
        assert hit
    for t in model.transitions:
        assert_transition_holds(model, DESIGN, t)


# issue 23's missed join: at S the `-+-` configuration moves along the ray from A_3 through B_3
# (phi held) until leg 3 is stretched, where it is also the `-++` one, which comes back to S and
# goes straight to P2 (certified in a `-++` aspect at depth 8)
S = np.array([2.4279430485072986, 0.5698879467236164, 1.9334781808263832])
P2 = np.array([3.50376033, 1.333782, 1.95945623])


def _stretched(pose: np.ndarray) -> np.ndarray:
    """The pose at which the ray from A_3 through B_3 (phi held) stretches leg 3 (|B_3 - A_3| = 10)."""
    b = ref.platform_points(DESIGN, pose[None])[0, 2]
    a = np.asarray(DESIGN["bases"][2])
    r = np.linalg.norm(b - a)
    out = pose.copy()
    out[:2] += (b - a) / r * (DESIGN["proximal"][2] + DESIGN["distal"][2] - r)
    return out


def test_the_issue_path_is_valid_by_the_reference():
    """The path of the issue, sampled with the reference's kinematics: valid with det A > 0 all
    the way in `-+-` then `-++` along the ray (|det A| >= 23), and in `-++` from S to P2."""
    x = _stretched(S)
    t = np.linspace(0.0, 1.0, 20_001)[:-1, None]  # up to (not on) the singularity
    ray = S + t * (x - S)
    for mode in ("-+-", "-++"):
        assert (ref.exact_sign(DESIGN, ray, mode) == 1).all()
        assert np.abs(ref.det_a(DESIGN, ray, mode)).min() >= 23
    seg = S + np.linspace(0.0, 1.0, 4001)[:, None] * (P2 - S)
    assert (ref.exact_sign(DESIGN, seg, "-++") == 1).all()
    e = [ref.inverse_kinematics(DESIGN, x[None], m)["elbows"] for m in ("-+-", "-++")]
    assert np.allclose(e[0], e[1], atol=1e-6)  # one configuration at the stretched pose


@pytest.mark.slow
def test_refined_corridors_join_the_aspect_at_s_across_leg_3(model):
    """The aspect holding S's `-+-` configuration is joined, across leg 3 with det A > 0, to a
    `-++` aspect by a transition that only a corridor refined below the cells proves (the cells,
    the connected parts and the folds leave it apart from the large N-region of its sign); the
    transitions hold by the reference's kinematics."""
    from region_engine.mechanisms.mechanism import mode_name
    from region_engine.tasks.locate import locate

    names = [mode_name(m) for m in model.modes]
    a = int(locate(model, S[None]).aspect[0, names.index("-+-")])
    assert a >= 0 and model.aspects[a].sign == 1
    mech, trees = model.mechanism, list(model.trees)
    cells = find_transitions(mech, trees, model.modes, list(model.aspect_of), list(model.part_of))
    have = {(t.a, t.b) for t in cells}
    below = [t for t in model.transitions if (t.a, t.b) not in have]
    across = [t for t in below if a in (t.a, t.b) and t.leg == 2]
    assert across
    other = next(t.b if t.a == a else t.a for t in across)
    assert mode_name(model.aspects[other].mode) == "-++"
    for t in below:
        assert_transition_holds(model, DESIGN, t)
    vols = model.volumes["regions"]
    big = max((r for r in model.regions if r.sign == 1), key=lambda r: vols[model.regions.index(r)]["estimate"])
    assert a in big.aspects
    apart = _groups(len(model.aspects), cells)
    assert not any(a in grp and set(big.aspects) <= grp for grp in apart)


@pytest.mark.slow
def test_crossings_kept_per_sheet_give_the_full_graphs_answers(model, monkeypatch):
    """The crossings' shortcuts change nothing: each leg pair's aspect groups, found from the sheets'
    kept components joined through the crossing cells, are the components of that pair's whole
    graph (scipy's, over every edge); the reach find_transitions keeps gives the joins enclosing the
    cells again gives, and they are the model's joins below the cells."""
    from region_engine.paving.tree import connected_components
    from region_engine.regions import crossings

    mech, trees, modes = model.mechanism, list(model.trees), model.modes
    reach: dict = {}
    cells = find_transitions(mech, trees, modes, list(model.aspect_of), list(model.part_of), reach)
    assert reach and all(len(ids) == len(r) for ids, r in reach.values())
    joined = np.empty(len(model.aspects), dtype=np.int64)
    for c, grp in enumerate(_groups(len(model.aspects), cells)):
        joined[list(grp)] = c
    sign = np.asarray([a.sign for a in model.aspects])
    checked = []
    kept_groups = crossings._aspect_groups

    def compared(sw, sv, s, cand, in_v, nodes, aspects):
        got = kept_groups(sw, sv, s, cand, in_v, nodes, aspects)
        base = len(sw.hot(s)) + len(sv.hot(s)) + len(cand)
        edges = crossings._edges(sw, sv, s, cand, in_v, nodes, aspects)
        full = connected_components(base + len(aspects), edges)[base:]
        assert np.array_equal(got[:, None] == got[None], full[:, None] == full[None])
        checked.append(len(aspects))
        return got

    monkeypatch.setattr(crossings, "_aspect_groups", compared)
    args = (mech, trees, modes, list(model.aspect_of), list(model.part_of), sign, joined)
    kept = crossings.crossing_transitions(*args, reach=reach)
    again = crossings.crossing_transitions(*args)
    assert checked and kept == again
    have = {(t.a, t.b) for t in cells}
    assert {(t.a, t.b, t.leg) for t in kept if (t.a, t.b) not in have} == {
        (t.a, t.b, t.leg) for t in model.transitions if (t.a, t.b) not in have
    }
