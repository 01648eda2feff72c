"""Connected leaves (labels.py, paving/retraction.py): cells crossed by the boundary that stay
leaves because each det A sign's valid part is proven connected. Checked against the
independent reference kinematics (tests/reference3.py): a flood fill of a pose grid per cell
finds each part in one piece (and, as a control, several pieces in cells the proof rejects), no
part called empty holds a valid pose, and location puts poses of one part in one aspect of the
grid reference."""

from __future__ import annotations

import numpy as np
import pytest
import reference3 as ref
from scipy import ndimage
from three_dof_checks import engine_classes, false_connected, reference_classes

from region_engine import build_model, design_from_dict
from region_engine.paving.labels import connected_signs, is_connected, label_sign
from region_engine.paving.retraction import connected_parts
from region_engine.regions import aspects, build
from region_engine.tasks.locate import locate

DESIGN = ref.INNOCENTI_3RPR
DEPTH = 6
N = 9  # poses per axis of a cell's flood-fill grid, ends included


@pytest.fixture(scope="module")
def mech():
    return design_from_dict(DESIGN)


@pytest.fixture(scope="module")
def model(mech):
    return build_model(mech, DEPTH)


def _pieces(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(k, 2): 6-connected pieces of the valid poses of det A > 0 and < 0 on an N^3 grid of each
    box, by the reference. The retraction the proof uses moves along grid lines toward a face,
    an edge, a corner, so a proven part is one piece on the grid too."""
    t = np.linspace(0.0, 1.0, N)
    grid = np.stack(np.meshgrid(t, t, t, indexing="ij"), -1).reshape(-1, 3)
    poses = (lo[:, None, :] + grid[None] * (hi - lo)[:, None, :]).reshape(-1, 3)
    sign = ref.exact_sign(DESIGN, poses, "").reshape((len(lo),) + (N,) * 3)
    return np.array([[ndimage.label(cell == s)[1] for s in (1, -1)] for cell in sign])


def test_each_part_of_a_connected_leaf_is_one_piece(model):
    tree = model.trees[0]
    ids = np.flatnonzero(is_connected(tree.label))
    assert len(ids) > 1000  # the 3-RPR tree has them at every level from 4 to depth - 1
    pick = np.random.default_rng(0).choice(ids, size=1500, replace=False)
    pieces = _pieces(*tree.bounds(pick))
    assert (pieces <= 1).all()
    has = connected_signs(tree.label[pick])
    assert not ((pieces > 0) & ~has).any()  # no valid pose in a part called empty
    assert (pieces[has] == 1).mean() > 0.9  # the grid sees most parts the label names


def test_the_flood_fill_finds_split_parts_where_the_proof_fails(mech):
    """Control: cells at level 3 to 5 that the proof rejects, with both valid and invalid poses;
    some have a part in several pieces, so the fill above could have failed."""
    lo0, hi0 = mech.workspace_box()
    rng = np.random.default_rng(1)
    split = 0
    for lev in (3, 4, 5):
        size = (hi0 - lo0) / 2**lev
        idx = rng.integers(0, 2**lev, size=(1500, 3))
        lo = lo0 + idx * size
        status = connected_parts(mech, lo, lo + size, ())
        rejected = (status < 0).any(axis=1)
        split += int((_pieces(lo[rejected], lo[rejected] + size) > 1).any(axis=1).sum())
    assert split >= 5


def test_aspects_through_connected_leaves_match_the_grid(mech, model, monkeypatch):
    """At depth 6 the aspects are the grid's (counts at 64^3 and 128^3, volumes within 1%). Parts
    that no touching leaf links are linked by segments from their corner, or else their leaves
    split finer; with neither, they would be aspects of their own."""
    mine = engine_classes(model)
    for n in (64, 128):
        theirs, _ = reference_classes(DESIGN, n)
        assert {k: len(v) for k, v in mine.items()} == {k: len(v) for k, v in theirs.items()}, n
    for k, vols in mine.items():
        assert np.allclose(vols, theirs[k], rtol=0.01), (k, vols, theirs[k])
    monkeypatch.setattr(aspects, "part_joins", lambda *a: np.zeros((0, 2), dtype=np.int64))
    unjoined = build_model(mech, DEPTH)  # parts left alone are split to the deepest cells instead
    assert len(unjoined.aspects) == len(model.aspects)
    assert unjoined.stats["cells_evaluated"] > model.stats["cells_evaluated"]
    monkeypatch.setattr(build, "ORPHAN_ROUNDS", 0)  # neither: part-only components become aspects
    assert len(build_model(mech, DEPTH).aspects) > len(model.aspects)


def test_no_valid_pose_in_a_part_called_empty(model):
    assert false_connected(model, DESIGN, np.random.default_rng(2), k=50_000) == 0


def test_corners_are_valid_poses_of_their_part(mech, model):
    tree = model.trees[0]
    ids = np.flatnonzero(is_connected(tree.label))[:3000]
    status, corner = connected_parts(mech, *tree.bounds(ids), (), corners=True)
    assert (status >= 0).all()  # the leaves' own certificate, asked again, holds
    assert np.array_equal(status == 1, connected_signs(tree.label[ids]))
    for col, s in enumerate((1, -1)):
        got = status[:, col] == 1
        assert (ref.exact_sign(DESIGN, corner[got, col], "") == s).all()


def test_poses_of_connected_leaves_are_placed_in_the_grid_component_they_lie_in(model):
    """Valid poses drawn in connected leaves are certified by their leaf (no local check), and
    two such poses share an engine aspect exactly when they share a component of the 128^3
    grid reference (at cell centres; poses whose grid cell's centre is invalid or of the other
    det A sign are left out: these leaves lie on the boundary, where the two may differ)."""
    tree = model.trees[0]
    ids = np.flatnonzero(is_connected(tree.label))
    rng = np.random.default_rng(3)
    pick = rng.choice(ids, size=20_000, p=tree.volume(ids) / tree.volume(ids).sum())
    lo, hi = tree.bounds(pick)
    pts = lo + rng.random(lo.shape) * (hi - lo)
    loc = locate(model, pts)
    valid = loc.valid[:, 0]
    assert valid.sum() > 2000
    assert loc.certified[valid, 0].all() and (loc.aspect[valid, 0] >= 0).all()
    signs = np.asarray([a.sign for a in model.aspects])
    assert np.array_equal(signs[loc.aspect[valid, 0]], loc.det_sign[valid, 0])
    n = 128
    grid = ref.pose_grid(DESIGN, tuple((model.box[1] - model.box[0]) / n), box=model.box)
    label, big = _grid_components(grid.sign[""])
    cell = np.clip(((pts - grid.lo) / (grid.hi - grid.lo) * n).astype(int), 0, n - 1)
    theirs = label[tuple(cell.T)]
    same = grid.sign[""][tuple(cell.T)] == loc.det_sign[:, 0]  # the cell centre has the pose's sign
    keep = valid & same & np.isin(theirs, big)  # in a component over 1% of the grid's workspace
    assert keep.sum() > 0.5 * valid.sum()
    pairs = np.unique(np.stack([loc.aspect[keep, 0], theirs[keep]], axis=1), axis=0)
    assert len(np.unique(pairs[:, 0])) == len(pairs) == len(np.unique(pairs[:, 1]))  # one-to-one


def _grid_components(sign: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Component label per grid cell (face-connected per det A sign, periodic in phi; 0 where
    invalid) and the labels of the components over 1% of the valid cells."""
    out = np.zeros(sign.shape, dtype=np.int64)
    top = 0
    for s in (1, -1):
        lab, k = ndimage.label(sign == s, structure=ref.FACE)
        parent = np.arange(k + 1)
        a, b = lab[:, :, 0], lab[:, :, -1]
        for i, j in np.unique(np.stack([a[(a > 0) & (b > 0)], b[(a > 0) & (b > 0)]], -1), axis=0):
            ri, rj = _root(parent, i), _root(parent, j)
            parent[max(ri, rj)] = min(ri, rj)
        roots = np.array([_root(parent, i) for i in range(k + 1)])
        out = np.where(lab > 0, top + roots[lab], out)
        top += k + 1
    counts = np.bincount(out.ravel())
    big = np.flatnonzero(counts >= 0.01 * (sign != 0).sum())
    return out, big[big > 0]


def _root(parent: np.ndarray, i: int) -> int:
    while parent[i] != i:
        i = parent[i]
    return int(i)


@pytest.mark.parametrize(("limits", "depth"), [((0.0, 3.0), 7), ((0.3, 2.2), 6)])
def test_aspects_with_orientation_limits_match_the_grid(limits, depth):
    """Orientation limits cut the aspects into pieces the grid counts (64^3 and 128^3). With [0, 3]
    at depth 7 some parts reach no inside leaf (their leaves are split finer, not aspects of their
    own); with [0.3, 2.2] at depth 6 a retraction corner lies on a leg limit (a part without
    volume: the cell is split, not certified)."""
    design = {**DESIGN, "orientation_limits": list(limits)}
    model = build_model(design_from_dict(design), depth)
    mine = engine_classes(model)
    for n in (64, 128):
        theirs, _ = reference_classes(design, n)
        assert {k: len(v) for k, v in mine.items()} == {k: len(v) for k, v in theirs.items()}, n
    assert all(a.area_inner > 0 for a in model.aspects)


def test_a_corner_within_the_tolerances_proves_nothing():
    """Two cells a review found: a 2e-6-wide box whose corner K of the det A < 0 part has |det A|
    below det_tolerance (839 of 1000 poses in it are valid with det A < 0: the part must not be
    called empty), and a cell whose corner lies exactly on rho_1 = 10 (every pose inside it is
    invalid: the part has no volume and must not be called non-empty). Both stay unproven."""
    o11 = design_from_dict({**DESIGN, "orientation_limits": [-1.0, 1.0]})
    lo = np.array([[-11.625642557510547, -24.112310937681166, 0.4141425739104305]])
    hi = np.array([[-11.625640202057808, -24.1123097969738, 0.41414276036683784]])
    pts = lo + np.random.default_rng(0).random((1000, 3)) * (hi - lo)
    assert (ref.exact_sign({**DESIGN, "orientation_limits": [-1.0, 1.0]}, pts, "") < 0).sum() > 500
    assert connected_parts(o11, lo, hi, ())[0, 1] == -1
    o03 = design_from_dict({**DESIGN, "orientation_limits": [0.3, 2.2]})
    lo, hi = np.array([[4.0, 6.0, 2.140625]]), np.array([[6.0, 8.0, 2.2]])
    pts = lo + np.random.default_rng(1).random((4000, 3)) * (hi - lo)
    assert (ref.exact_sign({**DESIGN, "orientation_limits": [0.3, 2.2]}, pts, "") == 0).all()
    assert (connected_parts(o03, lo, hi, ())[0] != 1).all()


def test_splitting_every_connected_leaf_gives_the_tree_without_them(mech):
    """split_leaves on all connected leaves gives build_tree without `settle`: the same leaves and
    labels, and the same evaluations (those of the nodes below the split leaves are added); a
    deepest leaf passed to it is kept."""
    from region_engine.paving.labels import BOUNDARY, OUTSIDE, connected_label, label_cells
    from region_engine.paving.tree import build_tree, split_leaves

    lo, hi = mech.workspace_box()

    def classify(a, b):
        return label_cells(mech.enclose(a, b, ()))

    def settle(a, b):  # connected leaves only (a cell proven empty is split here, as without settle)
        lab = connected_label(connected_parts(mech, a, b, ()))
        return np.where(lab == OUTSIDE, BOUNDARY, lab)

    coarse = build_tree(classify, lo, hi, 6, mech.periodic, settle=settle)
    plain = build_tree(classify, lo, hi, 6, mech.periodic)
    conn = np.flatnonzero(is_connected(coarse.label))
    deepest = np.flatnonzero(coarse.level == coarse.depth)[:3]
    split = split_leaves(coarse, np.concatenate([conn, deepest]), classify)

    def leaves(t):
        return sorted(zip(t.level.tolist(), map(tuple, t.index.tolist()), t.label.tolist(), strict=True))

    assert len(conn) > 100 and leaves(split) == leaves(plain)
    assert split.evaluations == plain.evaluations and split.periodic == plain.periodic


def test_the_tree_keeps_each_parts_corner_and_the_joins_do_not_depend_on_it(mech, model):
    """The corners the tree keeps (CellTree.corner, from its own proof) are the certificate's
    corners asked again; the parts' face joins are the same with them as without (a tree loaded
    from a cache keeps none: the joins then sample and prove the faces)."""
    from region_engine.paving.retraction import corner_poses
    from region_engine.paving.tree import CellTree
    from region_engine.regions.parts import face_joins

    tree = model.trees[0]
    ids = np.flatnonzero(is_connected(tree.label))
    status, corner = connected_parts(mech, *tree.bounds(ids), (), corners=True)
    for col in (0, 1):
        kept = corner_poses(*tree.bounds(ids), tree.corner[ids, col])
        assert np.array_equal(np.isnan(kept), np.isnan(corner[:, col]))
        assert np.array_equal(kept[status[:, col] == 1], corner[status[:, col] == 1, col])
    pairs = tree.touching(ids, diagonal=True)
    pairs = pairs[is_connected(tree.label[pairs[:, 1]])][:4000]
    for col, s in enumerate((1, -1)):
        has = connected_signs(tree.label[pairs[:, 0]])[:, col] & connected_signs(tree.label[pairs[:, 1]])[:, col]
        a, b = pairs[has, 0], pairs[has, 1]
        sign = np.full(len(a), s)
        with_corners = face_joins(mech, (), tree, a, b, sign)
        assert with_corners.mean() > 0.5
        bare = CellTree(tree.box_lo, tree.box_hi, tree.depth, tree.level, tree.index, tree.label, 0, tree.periodic)
        assert np.array_equal(with_corners, face_joins(mech, (), bare, a, b, sign))


def test_face_joins_kept_for_a_build_are_the_face_joins(mech, model):
    """parts.part_edges with a build's kept answers (corridors.Proofs.faces): the same edges as
    without, the second time too, with a fifth of the pairs asked first (the rest then worked out); a
    bare tree (no corners kept) is not answered from the first tree's answers (the key holds the
    corners), and gives the same edges still."""
    from region_engine.paving.tree import CellTree
    from region_engine.regions.parts import part_edges

    tree = model.trees[0]
    inside = np.flatnonzero(label_sign(tree.label) != 0)
    ids = np.concatenate([inside, np.flatnonzero(is_connected(tree.label))])
    pairs = tree.touching(ids, diagonal=True)
    want = part_edges(mech, (), tree, inside, pairs)
    kept: dict = {}
    part_edges(mech, (), tree, inside, pairs[::5], kept)
    n = sum(map(len, kept.values()))
    for _ in range(2):
        got = part_edges(mech, (), tree, inside, pairs, kept)
        assert all(np.array_equal(x, y) for x, y in zip(got, want, strict=True))
    assert 0 < n < sum(map(len, kept.values()))
    bare = CellTree(tree.box_lo, tree.box_hi, tree.depth, tree.level, tree.index, tree.label, 0, tree.periodic)
    before = sum(map(len, kept.values()))
    got = part_edges(mech, (), bare, inside, pairs, kept)
    assert all(np.array_equal(x, y) for x, y in zip(got, want, strict=True))
    assert sum(map(len, kept.values())) > before
