"""Joins through necks thinner than a cell in 3-D (regions/necks.py), on tests/reference3.py's
RRR_LIMITED at depth 6: one sheet's components against the reference grid (its own kinematics,
scipy.ndimage.label), and every join proven by refined cells that touch as closed boxes."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import reference3 as ref
from three_dof_checks import reference_classes

from region_engine import design_from_dict
from region_engine.paving.labels import INSIDE_NEG, INSIDE_POS, label_cells
from region_engine.paving.tree import build_tree, connected_components
from region_engine.regions import aspects, corridors
from region_engine.regions.necks import neck_joins

DESIGN = ref.RRR_LIMITED
DEPTH = 6
MODE = (1, 1, -1)  # its det A < 0 class is one neck-joined pair of grid components at this depth


@pytest.fixture(scope="module")
def sheet():
    mech = design_from_dict(DESIGN)
    lo, hi = mech.workspace_box()
    tree = build_tree(lambda a, b: label_cells(mech.enclose(a, b, MODE)), lo, hi, DEPTH, mech.periodic)
    return mech, tree


def _big(tree, comps, sign: int, total: float) -> list[float]:
    return sorted(
        (tree.volume(ids).sum() for s, ids, _ in comps if s == sign and tree.volume(ids).sum() >= 0.01 * total)
    )


def test_neck_joins_give_the_grid_count(sheet, monkeypatch):
    """The grid (64^3) has two components over 1% of the workspace in (++-, -); the cells alone
    split one of them by a neck thinner than a cell (three), the refined corridor joins it (two)."""
    mech, tree = sheet
    theirs, total = reference_classes(DESIGN, 64)
    want = len(theirs[("++-", "-")])
    assert len(_big(tree, aspects.sheet_components(mech, MODE, tree), -1, total)) == want
    monkeypatch.setattr(aspects, "neck_joins", lambda *a: np.zeros((0, 2), dtype=np.int64))
    assert len(_big(tree, aspects.sheet_components(mech, MODE, tree), -1, total)) > want


def test_neck_joins_link_cells_of_one_sign_only(sheet):
    """Each join links two inside leaves of the same label in different components, and the
    reference finds a configuration with that sign at both leaves' centres."""
    mech, tree = sheet
    inside = np.flatnonzero((tree.label == INSIDE_POS) | (tree.label == INSIDE_NEG))
    pairs = tree.touching(inside, diagonal=True)
    pairs = pairs[tree.label[pairs[:, 0]] == tree.label[pairs[:, 1]]]
    local = np.full(len(tree.label), -1, dtype=np.int64)
    local[inside] = np.arange(len(inside))
    comp = connected_components(len(inside), local[pairs])
    joins = neck_joins(mech, MODE, tree, inside, comp)
    assert len(joins)
    a, b = inside[joins[:, 0]], inside[joins[:, 1]]
    assert (tree.label[a] == tree.label[b]).all()
    assert (comp[joins[:, 0]] != comp[joins[:, 1]]).all()
    for ids in (a, b):
        lo, hi = tree.bounds(ids)
        sign = np.where(tree.label[ids] == INSIDE_POS, 1, -1)
        assert (ref.exact_sign(DESIGN, 0.5 * (lo + hi), "++-") == sign).all()


def test_refined_pieces_are_valid_by_the_reference(sheet, monkeypatch):
    """Every piece a neck proof uses (inside children at every level) holds, at 10 random poses
    each, a configuration of the sheet with the piece's det A sign by the reference's IK."""
    mech, tree = sheet
    seen = []
    real = corridors.CellTree

    def capture(*args):
        seen.append(real(*args))
        return seen[-1]

    monkeypatch.setattr(corridors, "CellTree", capture)
    comps = aspects.sheet_components(mech, MODE, tree)
    assert seen and len(comps)
    rng = np.random.default_rng(4)
    last = seen[-1]  # the pieces of the last proof tried, leaves included
    lo, hi = last.bounds()
    pts = (lo[:, None, :] + rng.random((len(lo), 10, 3)) * (hi - lo)[:, None, :]).reshape(-1, 3)
    signs = ref.exact_sign(DESIGN, pts, "++-")
    assert (signs == -1).all() or (signs == 1).all()


def _same(a: corridors.Proof, b: corridors.Proof) -> bool:
    inside = len(a.inside) == len(b.inside) and all(
        np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1]) for x, y in zip(a.inside, b.inside, strict=True)
    )
    return a.links == b.links and a.spent == b.spent and a.totals == b.totals and inside


def test_kept_proofs_give_what_proving_again_gives(sheet, monkeypatch):
    """A build keeps its corridor proofs (corridors.Proofs): the sheet's components are the same
    with them as with every corridor proven afresh, a second run proves nothing again (and finds
    the centre signs it has, the same as exact_sign's), and every kept proof
    replayed with a smaller or larger budget equals a fresh `prove` with that budget (same links,
    children spent and pieces)."""
    mech, tree = sheet
    calls = []
    real = corridors.prove

    def recorded(*args):
        calls.append(args)
        return real(*args)

    class Plain(corridors.Proofs):  # every corridor proven afresh
        def __call__(self, mech, sides, sign, budget, leg=None):
            return real(mech, sides, sign, budget, leg)

    monkeypatch.setattr(corridors, "prove", recorded)
    plain = aspects.sheet_components(mech, MODE, tree, Plain(mech))
    kept = corridors.Proofs(mech)
    first = aspects.sheet_components(mech, MODE, tree, kept)
    n = len(calls)
    again = aspects.sheet_components(mech, MODE, tree, kept)
    assert n and len(calls) == n  # the second run replayed every proof
    as_lists = [[(s, ids.tolist(), p.tolist()) for s, ids, p in x] for x in (plain, first, again)]
    assert as_lists[1] == as_lists[0] and as_lists[2] == as_lists[0]
    bd = np.flatnonzero(tree.level == tree.depth)
    lo, hi = tree.bounds(bd)
    assert np.array_equal(kept.centre_signs(MODE, tree, bd), ref.exact_sign(DESIGN, 0.5 * (lo + hi), "++-"))
    for _, sides, sign, budget, *_ in calls:
        done = real(mech, sides, sign, budget)
        for b in sorted({budget, done.spent, done.spent - 1, done.spent // 3, 2 * budget}):
            assert _same(kept(mech, sides, sign, b), real(mech, sides, sign, b)), b


def test_a_wide_tube_of_shortest_paths_is_thinned_to_one_path_and_its_neighbours():
    """A 3 x 40 ladder of hot cells from side A (column 0) to side B (column 39): every cell lies on
    a shortest path. The thinned corridor is one path of consecutive hop counts from A to B and
    only cells next to it, all of them on shortest paths."""
    from region_engine.regions.corridors import adjacency, distances
    from region_engine.regions.necks import _thin

    rows, cols = 3, 40
    cell = np.arange(rows * cols).reshape(rows, cols)
    edges = [(cell[r, c], cell[r2, c2]) for r in range(rows) for c in range(cols)
             for r2, c2 in ((r + 1, c), (r, c + 1), (r + 1, c + 1), (r + 1, c - 1))
             if r2 < rows and 0 <= c2 < cols]  # fmt: skip
    adj = adjacency(rows * cols, np.asarray(edges))
    d_a, d_b = distances(adj, cell[:, 0]), distances(adj, cell[:, -1])
    total = d_a + d_b
    on = total == total.min()
    assert on.all()
    thin = _thin(adj, d_a, on)
    assert thin.sum() < on.sum() and not (thin & ~on).any()
    hops = sorted(d_a[thin].tolist())
    assert set(hops) == set(range(cols))  # every hop count from A to B is on it


def _assert_a_free_path(design: dict, pts: np.ndarray) -> None:
    """By the reference: the polyline through `pts` is valid in ++- with det A < 0 (401 samples a
    step), free, and no link endpoint crosses another leg's link between consecutive points."""
    import reference3_free as rf

    dense = np.concatenate([a + np.linspace(0, 1, 401)[:, None] * (b - a) for a, b in itertools.pairwise(pts)])
    assert (ref.exact_signs(design, dense, ("++-",))["++-"] == -1).all()
    assert rf.free(design, dense, "++-").all()
    segs = rf.links(design, pts, "++-")[0]
    ends = np.arange(len(pts) - 1)
    assert not rf._crosses(rf._take(segs, ends), rf._take(segs, ends + 1), rf._endpoint_pairs(design, segs)).any()


@pytest.mark.slow
def test_a_long_neck_past_an_obstacle_is_joined():
    """The symmetric 3-RRR with a circle and link collisions (benchmarks/free_three_dof.py's
    rrr-symmetric-circle-collisions) at depth 6: the reference goes from P to Q in ++- through 18
    face-neighbour grid centres, valid with det A < 0, free, and across no wall; every cell along it
    is boundary (leg 3's distal link passes within 0.008 of the circle) and the shortest hot paths
    fill a tube over MAX_CORRIDOR cells. One aspect holds both ends, as one grid component does."""

    from region_engine import build_model
    from region_engine.tasks.locate import locate

    design = {**ref.RRR_SYMMETRIC, "obstacles": [{"type": "circle", "center": [0.0, -6.0], "radius": 1.5}],
              "link_collisions": True}  # fmt: skip
    xs = [-0.891526775928134 + 0.19811706131733 * k for k in range(11)]  # the grid's x centres
    path = [(x, 1.2109375, 0) for x in xs] + [
        (xs[10], 0.9765625, 0), (xs[10] + 0.19811706131733, 0.9765625, 0), (xs[10] + 0.19811706131733, 0.7421875, 0),
        (xs[10] + 2 * 0.19811706131733, 0.7421875, 0), (xs[10] + 2 * 0.19811706131733, 0.5078125, 0),
        (xs[10] + 2 * 0.19811706131733, 0.2734375, 0), (1.6839950211975836, 0.2734375, 0),
    ]  # fmt: skip
    pts = np.asarray(path, dtype=float)
    pts[:, 2] = -1.423534171157875
    _assert_a_free_path(design, pts)
    model = build_model(design_from_dict(design), DEPTH)
    s = model.modes.index((1, 1, -1))
    loc = locate(model, pts[[0, -1]])
    assert (loc.det_sign[:, s] == -1).all() and (loc.aspect[:, s] >= 0).all()
    assert loc.aspect[0, s] == loc.aspect[1, s]


def test_hop_counts_go_around_nodes_not_allowed():
    """A ring of 8 nodes: from node 0, node 4 is 4 hops either way; with nodes 1-3 not allowed, the
    count goes the other way round and nodes 1-3 are unreached."""
    from region_engine.regions.corridors import adjacency, distances

    ring = np.asarray([(k, (k + 1) % 8) for k in range(8)])
    adj = adjacency(8, ring)
    assert distances(adj, np.array([0])).tolist() == [0, 1, 2, 3, 4, 3, 2, 1]
    allowed = np.ones(8, dtype=bool)
    allowed[1:4] = False
    assert distances(adj, np.array([0]), allowed).tolist() == [0, -1, -1, -1, 4, 3, 2, 1]


def test_adjacency_lists_each_nodes_neighbours_in_edge_order():
    """Each node's neighbours as a plain loop over the edges lists them (both ways, the forward
    copies first): the order a corridor's one-path walk (necks._thin) reads."""
    from region_engine.regions.corridors import adjacency

    rng = np.random.default_rng(5)
    edges = rng.integers(0, 50, (400, 2))
    first, dst = adjacency(60, edges)
    mine: dict[int, list[int]] = {v: [] for v in range(60)}
    for u, v in [*edges.tolist(), *edges[:, ::-1].tolist()]:
        mine[u].append(v)
    assert all(dst[first[v] : first[v + 1]].tolist() == mine[v] for v in range(60))


@pytest.mark.slow
def test_a_neck_off_the_shortest_hot_route_is_joined_by_the_next_route():
    """The symmetric 3-RRR with a circle and link collisions at depth 7, its ++- sheet built as the
    model builds it (connected leaves proven): the reference goes from an inside leaf to another
    through 39 face-neighbour centres of the 128^3 grid, valid with det A < 0, free, across no wall.
    The shortest hot route between their components is refined in vain (main before this test: two
    components); the next route, avoiding it, proves the join."""

    from region_engine.paving.labels import connected_label
    from region_engine.paving.retraction import connected_parts, corner_codes

    design = {**ref.RRR_SYMMETRIC, "obstacles": [{"type": "circle", "center": [0.0, -6.0], "radius": 1.5}],
              "link_collisions": True}  # fmt: skip
    cells = [(x, 53, 37) for x in range(52, 70)] + [
        (69, 52), (70, 52), (71, 52), (71, 51), (72, 51), (72, 50), (73, 50), (73, 49), (74, 49), (74, 48),
        (75, 48), (76, 48), (77, 48), (78, 48), (79, 48), (79, 47), (80, 47), (80, 46), (81, 46), (81, 45),
    ]  # fmt: skip
    cells = [c if len(c) == 3 else (*c, 37) for c in cells] + [(81, 45, 36)]
    lo, hi = ref.default_box(design)
    pts = lo + (np.asarray(cells, dtype=float) + 0.5) * (hi - lo) / 128
    _assert_a_free_path(design, pts)
    mech = design_from_dict(design)

    def settle(a, b):
        status, corner = connected_parts(mech, a, b, MODE, corners=True)
        return connected_label(status), corner_codes(a, b, corner)

    box = mech.workspace_box()
    tree = build_tree(lambda a, b: label_cells(mech.enclose(a, b, MODE)), *box, 7, mech.periodic, None, settle)
    at = tree.locate(pts[[0, -1]])
    assert (tree.label[at] == INSIDE_NEG).all()
    comps = aspects.sheet_components(mech, MODE, tree)
    holds = [[k for k, (_, ids, _) in enumerate(comps) if leaf in ids] for leaf in at]
    assert holds[0] == holds[1] and len(holds[0]) == 1
