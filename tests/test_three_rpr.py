"""The 3-RPR (Innocenti & Parenti-Castelli design): kinematics, enclosures, aspects and volumes
against the independent grid reference (tests/reference3.py), slices and projection, location,
the phi seam, persistence, and design validation."""

from __future__ import annotations

import numpy as np
import pytest
import reference3 as ref
import shapely
from locate_reference import block_read_mismatches
from three_dof_checks import (
    enclosure_errors,
    engine_classes,
    false_inside,
    kinematics_errors,
    reference_classes,
)

from region_engine import DesignError, build_model, design_from_dict, persistence
from region_engine.paving.labels import INSIDE_NEG, INSIDE_POS
from region_engine.regions.geometry3 import slice_geometry
from region_engine.tasks.locate import locate

DESIGN = ref.INNOCENTI_3RPR
DEPTH = 7  # 128 cells per axis (the two aspects are resolved at depth 6 too: test_connected_parts.py)


@pytest.fixture(scope="module")
def mech():
    return design_from_dict(DESIGN)


@pytest.fixture(scope="module")
def model(mech):
    return build_model(mech, DEPTH)


def test_kinematics_agree_with_the_reference(mech):
    assert mech.modes == ((),) and mech.periodic == (False, False, True)
    assert kinematics_errors(mech, DESIGN, np.random.default_rng(0)) == 0
    assert design_from_dict(mech.describe()).describe() == mech.describe()


def test_enclosures_are_sound(mech):
    assert enclosure_errors(mech, DESIGN, np.random.default_rng(1)) == 0


def test_aspects_counts_and_volumes_match_the_grid(model):
    mine = engine_classes(model)
    for n in (64, 128):
        theirs, total = reference_classes(DESIGN, n)
        assert {k: len(v) for k, v in mine.items()} == {k: len(v) for k, v in theirs.items()}, n
    assert model.volumes["workspace"]["estimate"] == pytest.approx(total, rel=0.01)
    for k, vols in mine.items():
        assert np.allclose(vols, theirs[k], rtol=0.01), (k, vols, theirs[k])


def test_volume_bounds_bracket_the_grid(model):
    theirs, _ = reference_classes(DESIGN, 96)
    v = model.volumes
    for a, av in zip(model.aspects, v["aspects"], strict=True):
        if a.sign > 0:
            assert av["inner"] < theirs[("", "+")][0] < av["outer"]
        assert av["inner"] <= av["estimate"] <= av["outer"]
    # one aspect per R_j here (no serial singularity within the limits): regions are the aspects
    assert [r.aspects for r in model.regions] == [(i,) for i in range(len(model.aspects))]
    for r, rv in zip(model.regions, v["regions"], strict=True):
        assert rv == pytest.approx(v["aspects"][r.aspects[0]])


def test_no_false_inside(model):
    assert false_inside(model, DESIGN, np.random.default_rng(2)) == 0


def test_aspects_cross_the_phi_seam(model):
    """Both aspects hold inside cells at phi = -pi and at phi = +pi (the reference agrees)."""
    tree = model.trees[0]
    lo, hi = tree.bounds()
    for a in range(2):
        ids = np.flatnonzero(model.aspect_of[0] == a)
        assert (lo[ids, 2] <= tree.box_lo[2] + 1e-12).any() and (hi[ids, 2] >= tree.box_hi[2] - 1e-12).any()


def test_locate_agrees_with_the_reference(model):
    rng = np.random.default_rng(3)
    lo, hi = model.box
    pts = lo + rng.random((5000, 3)) * (hi - lo)
    pts[:, 2] += 2 * np.pi * rng.integers(-2, 3, size=5000)  # any real phi: modulo 2 pi
    loc = locate(model, pts)
    sign = ref.exact_sign(DESIGN, pts, "")
    assert np.array_equal(np.where(loc.valid[:, 0], loc.det_sign[:, 0], 0), sign)
    leaf = model.trees[0].locate(pts)
    inside = np.isin(model.trees[0].label[leaf], (INSIDE_POS, INSIDE_NEG))
    assert (loc.aspect[inside, 0] >= 0).all()
    assert np.allclose(
        loc.joints[loc.valid[:, 0], 0], ref.inverse_kinematics(DESIGN, pts, "")["joints"][loc.valid[:, 0]]
    )


def test_slice_and_projection(model):
    phi = 0.4
    sl = slice_geometry(model, phi + 2 * np.pi)  # the same slice
    rng = np.random.default_rng(4)
    lo, hi = model.box
    xy = lo[:2] + rng.random((20000, 2)) * (hi[:2] - lo[:2])
    valid = ref.exact_valid(DESIGN, np.column_stack([xy, np.full(len(xy), phi)]), "")
    inner = shapely.contains_xy(sl.workspace.inner, xy[:, 0], xy[:, 1])
    outer = shapely.contains_xy(sl.workspace.outer, xy[:, 0], xy[:, 1])
    assert valid[inner].all() and not valid[~outer & ~shapely.intersects_xy(sl.workspace.outer.boundary, *xy.T)].any()
    area = valid.mean() * np.prod(hi[:2] - lo[:2])
    assert sl.workspace.estimate.area == pytest.approx(area, rel=0.05)
    proj = model.geometry.workspace
    pick = xy[shapely.contains_xy(proj.inner, xy[:, 0], xy[:, 1])][:300]
    phis = np.linspace(-np.pi, np.pi, 1441)
    poses = np.column_stack([np.repeat(pick, len(phis), axis=0), np.tile(phis, len(pick))])
    some = ref.exact_valid(DESIGN, poses, "").reshape(len(pick), -1).any(axis=1)
    assert some.all()


@pytest.mark.parametrize("phi", [0.0, np.pi / 2, -np.pi / 2, -np.pi, 3 * np.pi / 4])
def test_slice_on_a_layer_boundary(model, phi):
    """phi on the boundary between two layers of cells (in exact arithmetic): the slice takes one
    of the two layers, as locating a pose at phi does, not neither (floating cell bounds)."""
    sl = slice_geometry(model, phi)
    lo, hi = model.box
    xy = lo[:2] + np.random.default_rng(6).random((20000, 2)) * (hi[:2] - lo[:2])
    valid = ref.exact_valid(DESIGN, np.column_stack([xy, np.full(len(xy), phi)]), "")
    inner = shapely.contains_xy(sl.workspace.inner, xy[:, 0], xy[:, 1])
    outer = shapely.contains_xy(sl.workspace.outer, xy[:, 0], xy[:, 1])
    assert valid[inner].all() and not valid[~outer & ~shapely.intersects_xy(sl.workspace.outer.boundary, *xy.T)].any()
    assert sl.workspace.estimate.area == pytest.approx(valid.mean() * np.prod(hi[:2] - lo[:2]), rel=0.05)


def test_persistence_round_trip(model, mech, tmp_path):
    persistence.save(model, tmp_path)
    back = persistence.load(tmp_path, mech, DEPTH)
    assert back.volumes == model.volumes
    assert back.trees[0].periodic == (False, False, True)
    pts = np.random.default_rng(5).uniform(*model.box, size=(500, 3))
    assert np.array_equal(locate(back, pts).aspect, locate(model, pts).aspect)


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"platform": [[0, 0], [1, 1], [2, 2]]}, "platform", "collinear"),
        ({"bases": [[0, 0], [0, 0], [0, 10]]}, "bases", "coincide"),
        ({"leg_limits": [[0, 32], [10, 32], [10, 32]]}, "leg_limits", "0 < lower"),
        ({"leg_limits": [[1, 1.5], [1, 1.5], [1, 1.5]]}, "leg_limits", "no pose is reachable"),
        ({"orientation_limits": [1, 0]}, "orientation_limits", "empty"),
        ({"orientation_limits": [0, 7]}, "orientation_limits", "full turn"),
        ({"platform": [[0, 0], [1, 0]]}, "platform", ""),
        # lengths and coordinates within 1e5 (workspace within the queries' 1e6; no overflow)
        ({"leg_limits": [[10, 1e12], [10, 32], [10, 32]]}, "leg_limits", "within (0, 100000]"),
        ({"bases": [[0, 0], [2e6, 0], [0, 10]]}, "bases.1.0", "less than or equal to 100000"),
        ({"bases": [[0, 0], [1e300, 0], [0, 10]]}, "bases.1.0", "less than or equal to 100000"),
        ({"platform": [[0, 0], [1e300, 0], [0, 1e300]]}, "platform.1.0", "less than or equal to 100000"),
        # orientation: within +-1000 rad (the slices' phi bound), at most a turn within 1e-9
        ({"orientation_limits": [5000, 5001]}, "orientation_limits", "within [-1000, 1000] rad"),
        ({"orientation_limits": [0, 6.2832]}, "orientation_limits", "full turn"),
    ],
)
def test_bad_designs_name_the_field(change, field, words):
    with pytest.raises(DesignError) as exc:
        design_from_dict({**DESIGN, **change})
    assert exc.value.field.startswith(field)
    assert words in exc.value.reason


def test_a_full_turn_within_its_tolerance_is_periodic():
    """A width within 1e-9 of 2 pi is a full turn (periodic phi), as for full-turn joints."""
    for hi in (2 * np.pi, 2 * np.pi + 5e-10, 2 * np.pi - 5e-10):
        assert design_from_dict({**DESIGN, "orientation_limits": [0.0, hi]}).periodic == (False, False, True)
    assert design_from_dict({**DESIGN, "orientation_limits": [0.0, 6.28]}).periodic == (False, False, False)


def test_orientation_limits_make_phi_non_periodic():
    mech = design_from_dict({**DESIGN, "orientation_limits": [-0.5, 0.5]})
    assert mech.periodic == (False, False, False)
    assert mech.workspace_box()[0][2] == -0.5
    ik = mech.inverse_kinematics(np.array([[5.0, 10.0, 0.7]]))
    assert not ik.valid.any()


def _seam_xy(rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, int]:
    """An (x, y) where the reference finds phi in [2.9, 3.7] (across the seam) valid, one sign."""
    phis = np.linspace(2.9, 3.7, 400)
    for _ in range(5000):
        xy = lo[:2] + rng.random(2) * (hi[:2] - lo[:2])
        s = ref.exact_sign(DESIGN, np.column_stack([np.tile(xy, (len(phis), 1)), phis]), "")
        if s[0] != 0 and (s == s[0]).all():
            return xy, int(s[0])
    raise AssertionError("no seam-crossing position found")


def test_curves_across_the_seam_are_not_broken(model):
    from region_engine.tasks.continuous import continuous
    from region_engine.tasks.curves import make_curve
    from region_engine.tasks.point_to_point import point_to_point

    xy, sign = _seam_xy(np.random.default_rng(6), *model.box)
    specs = [
        {"type": "segment", "start": [*xy, 3.0], "end": [*xy, 3.6]},
        {"type": "polyline", "points": [[*xy, 3.0], [*xy, 3.6], [*xy, 2.95], [*xy, 3.5]]},
        {"type": "parametric", "x": f"{xy[0]}", "y": f"{xy[1]}", "phi": "3 + 0.6 * t"},
    ]
    for spec in specs:
        res = continuous(model, make_curve(spec, dim=3))
        assert res["feasible"], spec
        assert len(res["pieces"]) == 1 and res["det_a_sign"] == ("+" if sign > 0 else "-")
    res = point_to_point(model, [[*xy, 3.0], [*xy, 3.6 - 2 * np.pi], [*xy, 3.6 + 4 * np.pi]])
    assert res["feasible"] and res["total_branch_changes"] == 0
    assert len({w["aspect"] for w in res["witnesses"]}) == 1


def test_poses_need_three_coordinates(model):
    from region_engine.errors import QueryError
    from region_engine.tasks.curves import make_curve
    from region_engine.tasks.point_to_point import point_to_point

    with pytest.raises(QueryError) as exc:
        point_to_point(model, [[1.0, 2.0], [3.0, 4.0]])
    assert exc.value.field == "points"
    with pytest.raises(QueryError) as exc:
        make_curve({"type": "parametric", "x": "t", "y": "t"}, dim=3)
    assert exc.value.field == "curve.phi"
    with pytest.raises(QueryError) as exc:
        make_curve({"type": "segment", "start": [0, 0], "end": [1, 1]}, dim=3)
    assert exc.value.field == "curve.start"


def test_build_reports_progress(mech):
    seen: list[float] = []
    cells: list[int] = []
    model = build_model(mech, 4, progress=lambda f, c: (seen.append(f), cells.append(c)))
    assert seen == sorted(seen) and seen[-1] == 1.0 and 0 < seen[0] < 1
    assert cells == sorted(cells) and cells[-1] == model.stats["cells_evaluated"]


def test_a_full_turn_from_elsewhere_is_another_model_key():
    """[0, 2 pi] is the same motion as the default [-pi, pi) but another pose box: its own cache
    key (it shared the default's, so a cache could serve it a model over the other box)."""
    from region_engine.persistence import model_key

    plain = design_from_dict(ref.INNOCENTI_3RPR)
    explicit = design_from_dict({**ref.INNOCENTI_3RPR, "orientation_limits": [-np.pi, np.pi]})
    shifted = design_from_dict({**ref.INNOCENTI_3RPR, "orientation_limits": [0.0, 2 * np.pi]})
    assert model_key(plain, 6) == model_key(explicit, 6)
    assert model_key(shifted, 6) != model_key(plain, 6)
    assert shifted.describe()["orientation_limits"] == [0.0, 2 * np.pi]
    assert design_from_dict(shifted.describe()).workspace_box()[0][2] == 0.0  # the description rebuilds it


def test_g_gradient_encloses_the_derivatives_of_g(mech):
    """planar3.g_gradient (the centred form's derivative enclosure, and the monotonicity
    certificate of benchmarks/boundary_cells.py) against central differences of g written out
    from its formula, g = sum_i |c_i| sin(psi_i - phi - alpha_i) sin(psi_k - psi_j)."""
    from region_engine.mechanisms.planar3 import g_gradient

    plat = mech.plat
    n, al = plat.c_norm, plat.c_angle

    def g(v: np.ndarray) -> np.ndarray:
        psi, phi = v[:, :3], v[:, 3]
        cyc = ((0, 1, 2), (1, 2, 0), (2, 0, 1))
        return sum(n[i] * np.sin(psi[:, i] - phi - al[i]) * np.sin(psi[:, k] - psi[:, j]) for i, j, k in cyc)

    rng = np.random.default_rng(3)
    lo = rng.uniform(-4, 4, (2000, 4))
    hi = lo + rng.uniform(0, 0.3, (2000, 4))
    grads = g_gradient([(lo[:, i], hi[:, i]) for i in range(3)], lo[:, 3], hi[:, 3], plat)
    h = 1e-6
    misses = 0
    for _ in range(5):
        v = lo + rng.random(lo.shape) * (hi - lo)
        for d in range(4):
            e = np.zeros(4)
            e[d] = h
            fd = (g(v + e) - g(v - e)) / (2 * h)
            misses += int(((fd < grads[d][0] - 1e-6) | (fd > grads[d][1] + 1e-6)).sum())
    assert misses == 0
    widths = np.asarray([grads[d][1] - grads[d][0] for d in range(4)])
    assert np.median(widths) < 10 * n.sum()  # an interval, not the whole real line


def test_poses_a_few_cells_from_an_inside_cell_are_placed_in_their_aspect(model):
    """A pose in a boundary cell whose nearest inside cells of its sign are 2 or 3 cells away
    is placed by a certified segment to one of them, not left unresolved. The segment's end
    below was unresolved when location searched one cell out; the continuous check proves the
    whole segment in one aspect, which location must agree with."""
    from region_engine.tasks.continuous import continuous
    from region_engine.tasks.curves import make_curve

    start = [9.069161788929392, -29.57675613325644, 1.0743907150358911]
    end = [5.51663424228353, -24.983453712167005, 1.1744840209106537]
    got = continuous(model, make_curve({"type": "segment", "start": start, "end": end}, 3))
    assert got["feasible"] is True
    loc = locate(model, np.array([start, end]))
    assert [model.aspects[a].id for a in loc.aspect[:, 0]] == [got["aspect"]] * 2
    # random poses: few valid configurations stay unresolved, and every placed one has its sign
    lo, hi = model.trees[0].box_lo, model.trees[0].box_hi
    poses = lo + np.random.default_rng(2).random((40_000, 3)) * (hi - lo)
    loc = locate(model, poses)
    assert (loc.valid & (loc.aspect < 0)).sum() < 0.01 * loc.valid.sum()


def test_block_reads_are_the_tree_s_in_3d(model, monkeypatch):
    """locate's raster + dense blocks (+ the deeper search when they stop above the deepest level)
    against CellTree.containing at depth 7 (raster level 6)."""
    assert block_read_mismatches(model, monkeypatch) == {6: 0, 7: 0}


def test_chunked_enclosures_keep_every_field(monkeypatch):
    """planar3.chunked joins the chunks of a large call field by field, the free-configuration
    fields too (None stays None), in the boxes' order."""
    from region_engine.mechanisms import planar3
    from region_engine.mechanisms.mechanism import CellEnclosure

    monkeypatch.setattr(planar3, "CHUNK", 7)

    def enclose(lo, hi, mode, free=True):
        col = lo[:, :1].astype(np.int8)
        return CellEnclosure(np.repeat(col, 3, 1), np.repeat(col, 3, 1), col[:, 0],
                             col[:, 0] if free else None, lo[:, 0].astype(np.int64) if free else None)  # fmt: skip

    lo = np.arange(30, dtype=float)[:, None] * np.ones((1, 3))
    got = planar3.chunked(enclose, lo, lo, None)
    assert np.array_equal(got.free, np.arange(30, dtype=np.int8)) and np.array_equal(got.culprit, np.arange(30))
    assert np.array_equal(got.reach[:, 2], np.arange(30, dtype=np.int8))
    plain = planar3.chunked(lambda a, b, m: enclose(a, b, m, free=False), lo, lo, None)
    assert plain.free is None and plain.culprit is None and len(plain.det_sign) == 30
