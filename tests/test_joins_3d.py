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
