"""The paper's statements and the engine's counts and areas, against independent references."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from conftest import SPLIT_DESIGN
from reference import Design, joint_space_classes, workspace_area, workspace_components, workspace_grid

from region_engine import locate
from region_engine.mechanisms.five_bar import PAPER_DESIGN


def test_workspace_path_connected_but_not_n_connected(paper_model):
    geom = paper_model.geometry
    w = geom.workspace
    assert w.inner.geom_type == "Polygon"  # one connected certified piece
    assert w.inner.area > 0.99 * w.estimate.area
    assert len(paper_model.regions) == 2
    for region in geom.regions:  # no N-region is the whole workspace
        assert region.outer.area < w.inner.area * 0.99


def test_union_of_t_regions_by_sign_is_the_n_region(paper_model):
    geom = paper_model.geometry
    by_sign = {1: [], -1: []}
    for a, shape in zip(paper_model.aspects, geom.aspects, strict=True):
        by_sign[a.sign].append(shape.estimate)
    n1, n2 = paper_model.regions
    assert (n1.sign, n2.sign) == (1, -1)
    for region, shape in zip(paper_model.regions, geom.regions, strict=True):
        union = shapely.union_all(by_sign[region.sign])
        assert union.symmetric_difference(shape.estimate).area < 1e-9
        assert len(region.aspects) == len(by_sign[region.sign])


def test_aspect_counts_match_joint_space_reference(paper_model):
    ref = joint_space_classes(Design.of(PAPER_DESIGN))
    mine: dict = {}
    for a in paper_model.aspects:
        mine[(a.sign, a.mode)] = mine.get((a.sign, a.mode), 0) + 1
    assert mine == {k: v for k, v in ref.items() if v}
    # not one aspect per class: the (+, -+) class holds two
    assert max(ref.values()) >= 2


@pytest.fixture(scope="module")
def workspace_reference(paper_model):
    grid = workspace_grid(Design.of(PAPER_DESIGN), paper_model.box, 0.01)
    return grid, workspace_components(grid)


def test_areas_match_workspace_grid_reference(paper_model, workspace_reference):
    grid, comps = workspace_reference
    geom = paper_model.geometry
    total = workspace_area(grid)
    assert abs(geom.workspace.estimate.area - total) / total < 0.005
    assert geom.workspace.inner.area <= total <= geom.workspace.outer.area
    matched = set()
    for c in comps:
        s = paper_model.modes.index(c["mode"])
        sample = c["points"][:: max(1, len(c["points"]) // 400)]
        asp = locate(paper_model, sample).aspect[:, s]
        asp = asp[asp >= 0]
        a = int(np.bincount(asp).argmax())
        assert (asp == a).mean() > 0.99
        aspect = paper_model.aspects[a]
        assert (aspect.mode, aspect.sign) == (c["mode"], c["sign"])
        matched.add(a)
        areas = geom.aspects[a].areas
        tol = 0.02 if c["area"] < 0.01 * total else 0.005
        assert abs(areas["estimate"] - c["area"]) / c["area"] < tol, aspect.id
        assert areas["inner"] <= c["area"] <= areas["outer"], aspect.id
    assert matched == set(range(len(paper_model.aspects)))


def test_n_region_areas_match_reference(paper_model, workspace_reference):
    grid, _ = workspace_reference
    geom = paper_model.geometry
    for region, shape in zip(paper_model.regions, geom.regions, strict=True):
        union = np.zeros_like(grid["sign"][(1, 1)], dtype=bool)
        for mode, sign_map in grid["sign"].items():
            if any(paper_model.aspects[i].mode == mode for i in region.aspects):
                union |= sign_map == region.sign
        ref = union.sum() * grid["step"] ** 2
        assert abs(shape.estimate.area - ref) / ref < 0.005
        assert shape.inner.area <= ref <= shape.outer.area


def test_split_joint_space_gives_more_regions_than_signs(split_model):
    ref = joint_space_classes(Design.of(SPLIT_DESIGN))
    mine: dict = {}
    for a in split_model.aspects:
        mine[(a.sign, a.mode)] = mine.get((a.sign, a.mode), 0) + 1
    assert mine == {k: v for k, v in ref.items() if v}
    signs = {r.sign for r in split_model.regions}
    assert len(split_model.regions) == 4 > len(signs) == 2
    # the two R_j of one sign lie in different halves of the plane (above / below the bases)
    geom = split_model.geometry
    for sign in (1, -1):
        ys = [geom.regions[i].inner.centroid.y for i, r in enumerate(split_model.regions) if r.sign == sign]
        assert min(ys) < 0 < max(ys)


SMALL_FOLD = {
    "kind": "five-bar",
    "bases": [[0, 0], [7, 0]],
    "proximal": [6, 6],
    "distal": [5.99, 5.99],
    "joint_limits": [[0, 3.141592653589793], [0, 3.141592653589793]],
}


def test_joins_across_a_singularity_smaller_than_a_cell():
    """Leg folded with the platform within 0.01 of its base (|L1 - L2| = 0.01, about one
    cell): the aspects join only there. Local refinement finds the joins: as many R_j as the
    joint-space reference, and every transition lies on its leg's singularity."""
    from reference import JointReference

    from region_engine import build_model, design_from_dict

    model = build_model(design_from_dict(SMALL_FOLD), depth=10)
    ref = JointReference(Design.of(SMALL_FOLD), n=1200)
    assert len(model.regions) == 2 * len(np.unique(ref.domain[ref.domain > 0])) == 2
    mine: dict = {}
    for a in model.aspects:
        mine[(a.sign, a.mode)] = mine.get((a.sign, a.mode), 0) + 1
    assert mine == {k: v for k, v in joint_space_classes(Design.of(SMALL_FOLD)).items() if v}
    mech = model.mechanism
    folded = 0
    for t in model.transitions:
        p, q = np.asarray([t.point]), np.asarray([t.joints])
        assert np.abs(mech.constraints(p, q)).max() < 1e-9
        assert abs(mech.b_diag(p, q)[0, t.leg]) < 1e-6 * 2 * mech.proximal[t.leg] * mech.distal[t.leg]
        assert np.sign(mech.det_a(p, q)[0]) == model.aspects[t.a].sign == model.aspects[t.b].sign
        folded += np.linalg.norm(p[0] - mech.bases[t.leg]) < 0.02
    assert folded >= 2  # the joins near the bases, one per det A sign
