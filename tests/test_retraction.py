"""The generic connectedness proof (paving/retraction.py) on the 3-RRR, and the constraint and
gradient enclosures it reads (mechanisms/planar3_constraints.py), against tests/reference3.py's
independent kinematics: values and finite-difference derivatives at sampled poses lie in the
enclosures (next to the serial singularities too, where the derivatives are unbounded but may
keep a sign), a flood fill of reference poses finds each proven part in one piece and none in a
part called empty, and the parts' corners are valid poses of their sign. The 3-RPR's proof (the
same code) is tested in test_connected_parts.py."""

from __future__ import annotations

import numpy as np
import pytest
import reference3 as ref
from scipy import ndimage

from region_engine import design_from_dict
from region_engine.mechanisms.mechanism import mode_name
from region_engine.paving.labels import connected_label, connected_signs, is_connected, label_cells
from region_engine.paving.retraction import connected_parts, status
from region_engine.paving.tree import build_tree

DESIGN = ref.RRR_FOLDING_LIMITED  # issue 23's held-out design: a = b (legs fold), joint limits
MODES = ((-1, 1, -1), (1, 1, 1))
N = 7  # poses per axis of a cell's flood-fill grid


@pytest.fixture(scope="module")
def mech():
    return design_from_dict(DESIGN)


@pytest.fixture(scope="module")
def sheets(mech):
    lo, hi = mech.workspace_box()
    out = {}
    for mode in MODES:

        def classify(a, b, mode=mode):
            return label_cells(mech.enclose(a, b, mode))

        def settle(a, b, mode=mode):
            return connected_label(connected_parts(mech, a, b, mode))

        out[mode] = build_tree(classify, lo, hi, 6, mech.periodic, settle=settle)
    return out


def _boxes(mech, rng, k, scale, near_leg=None):
    lo0, hi0 = mech.workspace_box()
    c = lo0 + rng.random((k, 3)) * (hi0 - lo0)
    if near_leg is not None:  # centres next to leg near_leg's stretched singularity (r = a + b)
        b_pts = ref.platform_points(DESIGN, c)[:, near_leg]
        base = np.asarray(DESIGN["bases"][near_leg])
        u = (b_pts - base) / np.linalg.norm(b_pts - base, axis=1)[:, None]
        reach = DESIGN["proximal"][near_leg] + DESIGN["distal"][near_leg]
        c[:, :2] += u * (reach - rng.random(k)[:, None] * 0.3 - np.linalg.norm(b_pts - base, axis=1)[:, None])
    w = (hi0 - lo0) * scale * (0.2 + rng.random((k, 3)))
    return c - w / 2, c + w / 2


@pytest.mark.parametrize("near_leg", [None, 0, 2])
def test_values_and_derivatives_lie_in_the_enclosures(mech, near_leg):
    """At poses sampled in random boxes, each column's status agrees with the reference (an angle
    column ALL: the joint within its limits; det ALL: det A of that sign), and central differences
    of the exact margins (which have each column's sign and, for the angles and det A, its
    derivative up to a positive factor) lie within the derivative enclosures' signs."""
    rng = np.random.default_rng(0 if near_leg is None else 1 + near_leg)
    bad = checked = 0
    for mode in MODES:
        lo, hi = _boxes(mech, rng, 600, 0.02, near_leg)
        enc = mech.constraint_boxes(lo, hi, mode, gradients=True)
        st = status(enc.value, enc.closed)
        pts = lo[:, None] + rng.random((len(lo), 6, 3)) * (hi - lo)[:, None]
        flat = pts.reshape(-1, 3)
        ik = ref.inverse_kinematics(DESIGN, flat, mode_name(mode))
        sign = ref.exact_sign(DESIGN, flat, mode_name(mode)).reshape(len(lo), 6)
        reach = ik["reach"].reshape(len(lo), 6, 3)
        limits = ik["in_limits"].reshape(len(lo), 6, 3)
        for i in range(3):
            full = (st[:, 4 * i + 2] == 2) & (st[:, 4 * i + 3] == 2)
            bad += int((full[:, None] & reach[..., i] & ~limits[..., i]).sum())
            gone = (st[:, 4 * i] == 0) | (st[:, 4 * i + 1] == 0)
            bad += int((gone[:, None] & reach[..., i]).sum())
        bad += int(((st[:, 12] == 2)[:, None] & (sign == -1)).sum() + ((st[:, 12] == 0)[:, None] & (sign == 1)).sum())
        h = 1e-7 * (hi - lo).max(axis=0)
        for ax in range(3):
            e = np.zeros(3)
            e[ax] = h[ax]
            up, down = (mech.constraint_margins(flat + s * e, mode)[0] for s in (1, -1))
            fd = (up - down).reshape(len(lo), 6, -1)
            inside = np.all((pts + e <= hi[:, None]) & (pts - e >= lo[:, None]), axis=-1)
            cols = [2, 3, 6, 7, 10, 11, 12]  # angle columns and det A: the margin is the column itself
            g = enc.grad[:, None, cols, ax]
            f = fd[..., cols]
            ok = inside[..., None] & np.isfinite(f) & (np.abs(f) > 1e-9 * h[ax]) & (np.abs(f) < 1.0)
            checked += int(ok.sum())
            bad += int((ok & (((g[..., 0] > 0) & (f < 0)) | ((g[..., 1] < 0) & (f > 0)))).sum())
    assert checked > 50_000
    assert bad == 0


def _pieces(lo: np.ndarray, hi: np.ndarray, mode: str) -> np.ndarray:
    """(k, 2): 6-connected pieces of the valid poses of det A > 0 and < 0 on an N^3 grid of each box."""
    t = np.linspace(0.0, 1.0, N)
    grid = np.stack(np.meshgrid(t, t, t, indexing="ij"), -1).reshape(-1, 3)
    poses = (lo[:, None, :] + grid[None] * (hi - lo)[:, None, :]).reshape(-1, 3)
    sign = ref.exact_sign(DESIGN, poses, mode).reshape((len(lo),) + (N,) * 3)
    return np.array([[ndimage.label(cell == s)[1] for s in (1, -1)] for cell in sign])


def test_each_proven_part_is_one_piece_and_parts_called_empty_have_no_valid_pose(sheets):
    seen = 0
    for mode, tree in sheets.items():
        ids = np.flatnonzero(is_connected(tree.label))
        pick = np.random.default_rng(2).choice(ids, size=min(700, len(ids)), replace=False)
        pieces = _pieces(*tree.bounds(pick), mode_name(mode))
        has = connected_signs(tree.label[pick])
        assert (pieces <= 1).all()
        assert not ((pieces > 0) & ~has).any()
        seen += len(pick)
    assert seen > 1000


def test_corners_are_valid_poses_of_their_part(mech, sheets):
    for mode, tree in sheets.items():
        ids = np.flatnonzero(is_connected(tree.label))[:2000]
        st, corner = connected_parts(mech, *tree.bounds(ids), mode, corners=True)
        assert np.array_equal(st == 1, connected_signs(tree.label[ids]))
        for col, s in enumerate((1, -1)):
            got = st[:, col] == 1
            assert (ref.exact_sign(DESIGN, corner[got, col], mode_name(mode)) == s).all()


def test_boxes_across_a_fold_are_never_proven_non_empty(mech):
    """Boxes around leg 1's fold B_1 = A_1 (where the leg's direction, and every derivative
    through it, is undefined) are never proven to hold a connected part."""
    rng = np.random.default_rng(3)
    phi = rng.uniform(-np.pi, np.pi, 400)
    c = np.asarray(DESIGN["platform"][0])
    o = np.asarray(DESIGN["bases"][0]) - np.stack([np.cos(phi) * c[0] - np.sin(phi) * c[1],
                                                   np.sin(phi) * c[0] + np.cos(phi) * c[1]], 1)  # fmt: skip
    centre = np.concatenate([o, phi[:, None]], 1)
    half = np.array([0.05, 0.05, 0.02])
    for mode in MODES:
        st = connected_parts(mech, centre - half, centre + half, mode)
        assert not (st == 1).any()


def test_all_working_modes_built_together_give_each_modes_own_tree(mech):
    """The sheets built level by level together (regions.build: one enclosure call per level with a
    mode per box, legs worked out once per box, the proof over all sheets' cells at once) are the
    trees build_tree gives each working mode alone, and each box is enclosed once."""
    from region_engine.regions.build import _build_sheets

    trees, boxes = _build_sheets(mech, 4)
    lo, hi = mech.workspace_box()
    for mode, tree in zip(mech.modes, trees, strict=True):

        def classify(a, b, mode=mode):
            return label_cells(mech.enclose(a, b, mode))

        def settle(a, b, mode=mode):
            return connected_label(connected_parts(mech, a, b, mode))

        alone = build_tree(classify, lo, hi, 4, mech.periodic, settle=settle)
        assert np.array_equal(tree.index, alone.index) and np.array_equal(tree.label, alone.label)
    assert boxes < sum(t.evaluations for t in trees) / 2


def test_the_five_bar_is_one_more_instance_of_the_proof():
    """The five-bar's columns (mechanisms/five_bar_constraints.py: two revolute arms with a rod at
    P, det A's sine) read by the same proof: on random cells of the paper's design and of a variant
    whose joints turn fully, each proven part is one piece of an 17 x 17 grid of reference poses
    (tests/reference.py's own kinematics), none lies in a part called empty, the corners are valid
    with their sign, and the proof decides most undecided cells of the finest sizes."""
    import reference as ref2

    from region_engine import paper_design

    mech = paper_design()
    for limits in (None, [[-np.pi, np.pi]] * 2):
        design = mech.describe() if limits is None else {**mech.describe(), "joint_limits": limits}
        m = design_from_dict(design)
        d = ref2.Design.of(design)
        lo0, hi0 = m.workspace_box()
        rng = np.random.default_rng(5)
        t = np.linspace(0.0, 1.0, 17)
        grid = np.stack(np.meshgrid(t, t, indexing="ij"), -1).reshape(-1, 2)
        proven = undecided = 0
        for mode in m.modes:
            for lev in (6, 8, 10):
                size = (hi0 - lo0) / 2**lev
                lo = lo0 + rng.integers(0, 2**lev, size=(3000, 2)) * size
                hi = lo + size
                crossed = label_cells(m.enclose(lo, hi, mode)) == 3
                lo, hi = lo[crossed], hi[crossed]
                st, corner = connected_parts(m, lo, hi, mode, corners=True)
                undecided += len(lo)
                proven += int((st >= 0).all(axis=1).sum())
                pts = lo[:, None, :] + grid[None] * (hi - lo)[:, None, :]
                sign = ref2.exact_sign(d, pts, mode).reshape(len(lo), 17, 17)
                for col, s in enumerate((1, -1)):
                    assert not ((st[:, col] == 0)[:, None, None] & (sign == s)).any()  # empty: no valid pose
                    for r in np.flatnonzero(st[:, col] == 1):
                        assert ndimage.label(sign[r] == s)[1] <= 1
                    got = st[:, col] == 1
                    assert (ref2.exact_sign(d, corner[got, col], mode) == s).all()
        assert proven > 0.5 * undecided
