"""Free-aspects (issue 12): obstacles, link collisions and passive limits, against the tests'
own workspace-grid reference (reference_free.py: own IK, own collision tests, ndimage.label)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from reference_free import (
    MODES,
    _meet,
    _seg_point_dist,
    config_free,
    free_aspects,
    free_grid,
    free_links,
    free_sign,
    n_regions,
)

from region_engine.errors import DesignError
from region_engine.mechanisms import design_from_dict
from region_engine.mechanisms.constraints import ALL, NONE
from region_engine.mechanisms.five_bar import PAPER_DESIGN
from region_engine.paving.labels import INSIDE_NEG, INSIDE_POS, OUTSIDE
from region_engine.regions.build import build_model
from region_engine.tasks.continuous import continuous
from region_engine.tasks.curves import make_curve
from region_engine.tasks.locate import locate

DEPTH = 9
STEP = 0.02  # reference grid step (workspace units)
CIRCLE = {"obstacles": [{"type": "circle", "center": [3.5, 4.0], "radius": 1.0}]}  # between the legs
DESIGNS = {
    "circle between the legs": {**PAPER_DESIGN, **CIRCLE},
    "link collisions": {**PAPER_DESIGN, "link_collisions": True},
    "link collisions, passive angle in [-pi/2, pi/2]": {
        **PAPER_DESIGN,
        "link_collisions": True,
        "passive_limits": [-math.pi / 2, math.pi / 2],
    },
}
FULL_TURN = {
    **PAPER_DESIGN,
    "joint_limits": [[-math.pi, math.pi], [-math.pi, math.pi]],
    "link_collisions": True,
}


@pytest.fixture(scope="module", params=list(DESIGNS))
def case(request):
    design = DESIGNS[request.param]
    model = build_model(design_from_dict(design), DEPTH)
    grid = free_grid(design, model.box, STEP)
    aspects = free_aspects(grid)
    return design, model, grid, aspects, n_regions(grid, aspects)


def _match(model, grid, aspects) -> dict[int, int]:
    """Reference aspect -> engine aspect holding most of its pixels (by point location)."""
    px, py = np.meshgrid(grid["x"], grid["y"], indexing="ij")
    out = {}
    for i, a in enumerate(aspects):
        pts = np.stack([px[a["mask"]], py[a["mask"]]], -1)
        s = model.modes.index(a["mode"])
        leaf = model.trees[s].locate(pts)
        asp = model.aspect_of[s][leaf[leaf >= 0]]
        asp = asp[asp >= 0]
        assert len(asp), f"reference aspect {a['mode']}, {a['sign']}, area {a['area']:.3f} not found"
        out[i] = int(np.bincount(asp).argmax())
    return out


def test_aspect_and_region_counts_match_the_reference(case):
    _, model, grid, aspects, regions = case
    big = [i for i, a in enumerate(model.aspects) if model.geometry.aspects[i].areas["estimate"] >= 0.01]
    match = _match(model, grid, aspects)
    assert sorted(match.values()) == sorted(big)  # one engine aspect per reference aspect, and no other
    for i, a in enumerate(aspects):
        e = model.aspects[match[i]]
        assert (e.mode, e.sign) == (a["mode"], a["sign"])
    mine = {frozenset(a for a in r.aspects if a in big) for r in model.regions} - {frozenset()}
    ref = {frozenset(match[i] for i in comp) for comp in regions}
    assert mine == ref


def test_areas_match_the_reference(case):
    _, model, grid, aspects, _ = case
    match = _match(model, grid, aspects)
    for i, a in enumerate(aspects):
        areas = model.geometry.aspects[match[i]].areas
        # 1% (under 3 area units: 0.03 units, depth 9's and the grid's resolution; the benchmark
        # checks 1% for every aspect at depth 11 against a finer grid)
        tol = max(0.01 * a["area"], 0.03)
        assert abs(areas["estimate"] - a["area"]) <= tol, (model.aspects[match[i]].id, areas, a["area"])
        assert areas["inner"] <= a["area"] + tol and a["area"] <= areas["outer"] + tol


def test_no_false_inside_or_outside_in_sampled_points(case):
    design, model, *_ = case
    rng = np.random.default_rng(7)
    for s, w in enumerate(model.modes):
        tree = model.trees[s]
        for label, want in ((INSIDE_POS, 1), (INSIDE_NEG, -1), (OUTSIDE, 0)):
            ids = np.flatnonzero(tree.label == label)
            if len(ids) == 0:
                continue
            ids = rng.choice(ids, size=min(3000, len(ids)), replace=False)
            lo, hi = tree.bounds(ids)
            pts = lo + rng.random(lo.shape) * (hi - lo)
            sign, _ = free_sign(design, pts, w)
            assert (sign == want).all(), (w, label, pts[sign != want][:3])


def test_transition_configurations_are_free(case):
    design, model, *_ = case
    assert model.transitions
    for t in model.transitions:
        assert config_free(design, np.asarray(t.point), np.asarray(t.joints)), t


def test_point_location_checks_every_configuration_exactly(case):
    design, model, *_ = case
    rng = np.random.default_rng(3)
    lo, hi = model.box
    pts = lo + rng.random((4000, 2)) * (hi - lo)
    loc = locate(model, pts)
    for s, w in enumerate(model.modes):
        sign, _ = free_sign(design, pts, w)
        assert (loc.valid[:, s] == (sign != 0)).mean() > 0.999  # disagreements only on boundaries
        assert (loc.det_sign[loc.valid[:, s], s] == sign[loc.valid[:, s]]).all()


# ------------------------------------------------------------ continuous, hand-made case
TWO = {
    **PAPER_DESIGN,
    "obstacles": [
        {"type": "circle", "center": [2.3, 9.5], "radius": 0.4},
        {"type": "circle", "center": [4.7, 9.5], "radius": 0.4},
    ],
}


@pytest.fixture(scope="module")
def two_model():
    return build_model(design_from_dict(TWO), DEPTH)


def _first_contact(x: float, mode: tuple[int, int]) -> tuple[float, int]:
    """The reference's first t where the segment x = const, y = 7.5 + 3 t meets an obstacle."""
    t = np.linspace(0, 1, 4001)
    sign, hit = free_sign(TWO, np.stack([np.full_like(t, x), 7.5 + 3 * t], -1), mode)
    k = int(np.argmax(sign == 0))
    a, b = t[k - 1], t[k]
    for _ in range(60):
        m = 0.5 * (a + b)
        s, _ = free_sign(TWO, np.array([[x, 7.5 + 3 * m]]), mode)
        a, b = (m, b) if s[0] != 0 else (a, m)
    return b, int(hit[k])


def test_segment_between_two_obstacles_is_feasible(two_model):
    r = continuous(two_model, make_curve({"type": "segment", "start": [3.5, 7.5], "end": [3.5, 10.5]}))
    assert r["feasible"] and r["working_mode"] == "+-"
    t = np.linspace(0, 1, 2001)
    sign, _ = free_sign(TWO, np.stack([np.full_like(t, 3.5), 7.5 + 3 * t], -1), (1, -1))
    assert (sign == sign[0]).all() and sign[0] != 0  # the reference agrees: free all along, one sign


def test_segment_clipping_an_obstacle_fails_at_first_contact(two_model):
    r = continuous(two_model, make_curve({"type": "segment", "start": [3.0, 7.5], "end": [3.0, 10.5]}))
    assert not r["feasible"]
    mode = next(m for m in r["modes"] if m["working_mode"] == "+-")
    t_ref, obstacle = _first_contact(3.0, (1, -1))
    assert mode["reason"] == "obstacle" and mode["obstacle"] == obstacle == 0
    assert abs(mode["fails_at"] - t_ref) < 1e-6
    # the named link is the one touching it at first contact (reference geometry)
    p = np.array([3.0, 7.5 + 3 * t_ref])
    bases, prox, dist = (np.asarray(TWO[k], float) for k in ("bases", "proximal", "distal"))
    e = [_meet(bases[j], prox[j], p, dist[j], -(1, -1)[j])[0] for j in range(2)]
    links = {"leg 1 proximal": (bases[0], e[0]), "leg 1 distal": (e[0], p), "leg 2 proximal": (bases[1], e[1]),
             "leg 2 distal": (e[1], p)}  # fmt: skip
    gap = {n: float(_seg_point_dist(a, b, np.array([2.3, 9.5]))) - 0.4 for n, (a, b) in links.items()}
    assert abs(gap[mode["link"]]) < 1e-5 and min(gap.values()) > -1e-5


# ------------------------------------------------------------ the constraint module itself
def test_cell_statuses_are_proofs_for_sampled_configurations():
    """ALL: every sampled configuration of the cell is free; NONE: none is (reference tests)."""
    design = {**PAPER_DESIGN, **CIRCLE, "link_collisions": True, "passive_limits": [-1.2, 1.9], "link_radius": 0.1}
    mech = design_from_dict(design)
    rng = np.random.default_rng(11)
    lo_b, hi_b = mech.workspace_box()
    seen = {ALL: 0, NONE: 0}
    for size in (0.4, 0.1, 0.02):
        lo = lo_b + rng.random((3000, 2)) * (hi_b - lo_b)
        hi = lo + size
        for w in MODES:
            enc = mech.enclose(lo, hi, w)
            for status in (ALL, NONE):
                rows = np.flatnonzero(enc.free == status)[:300]
                pts = lo[rows, None] + rng.random((len(rows), 30, 2)) * size
                ik = mech.inverse_kinematics(pts.reshape(-1, 2), w)
                have = np.isfinite(ik.joints).all(axis=1)
                e = mech.elbows(np.nan_to_num(ik.joints))
                ok = free_links(design, pts.reshape(-1, 2), e[:, 0], e[:, 1])
                want = status == ALL
                assert (ok[have] == want).all(), (w, size, status)
                seen[status] += int(have.sum())
    assert seen[ALL] > 1000 and seen[NONE] > 1000  # both proofs are exercised


@pytest.mark.parametrize(
    ("extra", "field"),
    [
        ({"obstacles": [{"type": "polygon", "points": [[0, 5], [1, 5]]}]}, "obstacles.0.polygon.points"),
        (
            {"obstacles": [{"type": "polygon", "points": [[2, 5], [4, 7], [4, 5], [2, 7]]}]},
            "obstacles.0.polygon.points",
        ),
        ({"obstacles": [{"type": "circle", "center": [3, 5], "radius": -1}]}, "obstacles.0.circle.radius"),
        ({"obstacles": [{"type": "circle", "center": [0.5, 0.5], "radius": 1}]}, "obstacles"),
        ({"obstacles": [{"type": "polygon", "points": [[6, -1], [8, -1], [8, 1], [6, 1]]}]}, "obstacles"),
        ({"link_radius": -0.1}, "link_radius"),
        ({"passive_limits": [-4, 1]}, "passive_limits"),
        ({"passive_limits": [1, 0.5]}, "passive_limits"),
        ({"passive_limits": [-math.pi, 1]}, "passive_limits"),
    ],
)
def test_bad_constraint_fields_are_named(extra, field):
    with pytest.raises(DesignError) as err:
        design_from_dict({**PAPER_DESIGN, **extra})
    assert err.value.field == field, err.value


def test_design_round_trips_through_describe():
    design = {**PAPER_DESIGN, **CIRCLE, "link_collisions": True, "link_radius": 0.05, "passive_limits": [-1.0, 2.0]}
    d = design_from_dict(design).describe()
    assert d["obstacles"] == CIRCLE["obstacles"] and d["link_collisions"] and d["link_radius"] == 0.05
    assert design_from_dict(d).describe() == d
    assert "obstacles" not in design_from_dict(PAPER_DESIGN).describe()


@pytest.mark.slow
def test_polygon_obstacle_is_certified():
    """A square obstacle: every inside cell's sampled configurations miss it (shapely check)."""
    import shapely

    square = [[3.0, 3.5], [4.0, 3.5], [4.0, 4.5], [3.0, 4.5]]
    mech = design_from_dict({**PAPER_DESIGN, "obstacles": [{"type": "polygon", "points": square}]})
    model = build_model(mech, 7)
    poly = shapely.Polygon(square)
    rng = np.random.default_rng(5)
    for s, w in enumerate(model.modes):
        ids = np.flatnonzero(model.trees[s].label == (INSIDE_POS if w[0] == w[1] else INSIDE_NEG))
        ids = ids[:500]
        lo, hi = model.trees[s].bounds(ids)
        pts = lo + rng.random(lo.shape) * (hi - lo)
        ik = mech.inverse_kinematics(pts, w)
        e = mech.elbows(ik.joints)
        for j in range(2):
            for a, b in ((mech.bases[j] + 0 * pts, e[:, j]), (e[:, j], pts)):
                lines = shapely.linestrings(np.stack([a, b], 1))
                assert not shapely.intersects(lines, poly).any()


@pytest.mark.slow
# ------------------------------------------------------------ full-turn joints (after task B)
def test_full_turn_joints_with_link_collisions_match_the_reference():
    for design in (FULL_TURN, {**FULL_TURN, "passive_limits": [-math.pi / 2, math.pi / 2]}):
        model = build_model(design_from_dict(design), DEPTH)
        grid = free_grid(design, model.box, STEP)
        aspects = free_aspects(grid)
        match = _match(model, grid, aspects)
        big = [i for i, a in enumerate(model.aspects) if model.geometry.aspects[i].areas["estimate"] >= 0.01]
        assert sorted(match.values()) == sorted(big)
        mine = {frozenset(a for a in r.aspects if a in big) for r in model.regions} - {frozenset()}
        assert mine == {frozenset(match[i] for i in comp) for comp in n_regions(grid, aspects)}


# ------------------------------------------------------------ app: GeoJSON, picture, CLI
def test_geojson_and_picture_show_the_obstacles(two_model):
    from app.formats.geojson import features
    from app.formats.render import render_png

    obst = [f for f in features(two_model, None, "estimate") if f["properties"]["kind"] == "obstacle"]
    assert [f["id"] for f in obst] == ["O1", "O2"]
    assert obst[0]["properties"]["center"] == [2.3, 9.5] and obst[0]["geometry"]["type"] == "Polygon"
    ring = np.asarray(obst[0]["geometry"]["coordinates"][0])
    assert np.allclose(np.hypot(*(ring - [2.3, 9.5]).T), 0.4, atol=1e-3)
    assert features(two_model, "obstacle", "inner") == obst
    png = render_png(two_model)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_builds_a_design_file(tmp_path: Path):
    design = tmp_path / "d.json"
    design.write_text(json.dumps({**PAPER_DESIGN, **CIRCLE}))
    env = {"FEASIBILITY_RESOLUTION": "6", "FEASIBILITY_CACHE_DIR": str(tmp_path / "cache"), "PATH": ""}
    root = Path(__file__).resolve().parents[1]
    run = subprocess.run(
        [sys.executable, "-m", "app", "build", "--design", str(design)],
        capture_output=True,
        text=True,
        env={**env, "PYTHONPATH": str(root)},
        cwd=root,
        check=True,
    )
    assert "aspects" in run.stdout and list((tmp_path / "cache").glob("model-*/meta.json"))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**PAPER_DESIGN, "obstacles": [{"type": "circle", "center": [0, 0], "radius": 1}]}))
    run = subprocess.run(
        [sys.executable, "-m", "app", "build", "--design", str(bad)],
        capture_output=True,
        text=True,
        env={**env, "PYTHONPATH": str(root)},
        cwd=root,
    )
    assert run.returncode != 0 and "obstacles" in run.stderr


@pytest.mark.slow
def test_a_short_collision_between_samples_is_not_stepped_over():
    """A 0.005 obstacle on leg 2's proximal link at t = 0.5: two contacts, each under 0.01 in t,
    far from the two samples (t = 0, 1); the certified bisection still finds the first."""
    bases, prox, dist = (np.asarray(PAPER_DESIGN[k], float) for k in ("bases", "proximal", "distal"))
    e2 = _meet(bases[1], prox[1], np.array([3.5, 9.0]), dist[1], 1)[0]  # mode +-, at t = 0.5
    centre = np.round(0.5 * (bases[1] + e2), 3).tolist()
    design = {**PAPER_DESIGN, "obstacles": [{"type": "circle", "center": centre, "radius": 0.005}]}
    t = np.linspace(0, 1, 100_001)
    sign, _ = free_sign(design, np.stack([np.full_like(t, 3.5), 7.5 + 3 * t], -1), (1, -1))
    edges = t[np.flatnonzero(np.diff((sign == 0).astype(int))) + 1]
    assert len(edges) == 4 and edges[1] - edges[0] < 0.01 and edges[3] - edges[2] < 0.01
    model = build_model(design_from_dict(design), DEPTH)
    r = continuous(model, make_curve({"type": "segment", "start": [3.5, 7.5], "end": [3.5, 10.5]}), samples=2)
    mode = next(m for m in r["modes"] if m["working_mode"] == "+-")
    assert not mode["feasible"] and mode["reason"] == "obstacle" and mode["obstacle"] == 0
    assert abs(mode["fails_at"] - edges[0]) < 2e-5  # the reference's grid step in t


def test_link_boxes_enclose_every_configuration_of_the_cell():
    """The interface method: joint points and the angle at P of sampled configurations lie in
    the boxes (elbows by the tests' own circle intersection)."""
    mech = design_from_dict({**PAPER_DESIGN, **CIRCLE})
    bases, prox, dist = (np.asarray(PAPER_DESIGN[k], float) for k in ("bases", "proximal", "distal"))
    rng = np.random.default_rng(2)
    lo_b, hi_b = mech.workspace_box()
    for size in (1.0, 0.05, 0.002):
        lo = lo_b + rng.random((2000, 2)) * (hi_b - lo_b)
        hi = lo + size
        pts = lo[:, None] + rng.random((2000, 20, 2)) * size
        for w in MODES:
            b = mech.link_boxes(lo, hi, w)
            e = [_meet(bases[j], prox[j], pts, dist[j], -w[j]) for j in range(2)]
            have = e[0][1] & e[1][1]
            for idx, pt in ((1, e[0][0]), (3, e[1][0]), (4, pts)):
                inside = (pt >= b.lo[:, None, idx] - 1e-9) & (pt <= b.hi[:, None, idx] + 1e-9)
                assert inside.all(axis=-1)[have].all(), (w, size, idx)
            u, v = pts - e[0][0], pts - e[1][0]
            ang = np.arctan2(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0], (u * v).sum(-1))
            k = np.round((ang - b.passive_lo) / (2 * np.pi) - 0.5)  # the representative in the interval
            ang = ang - 2 * np.pi * k
            ok = (ang >= b.passive_lo - 1e-9) & (ang <= b.passive_hi + 1e-9)
            assert ok[have].all(), (w, size)


def test_a_wall_is_crossed_where_an_endpoint_passes_over_a_link():
    """Constraints.crosses_wall on features of the link (0, 0)-(1, 0) and one endpoint q (orientation
    q.y, projection q.x): q going from (0.5, 1) to (0.5, -1) or from (0.2, 1) to (0.9, 0) passes over
    the link; going from (2, 1) to (2, -1) passes beyond its end, from (0.5, 1) to (0.7, 2) stays
    above, from (-1, 1) to (3, -1) meets the link's line at x = 1 (the end: touching counts)."""
    from region_engine.mechanisms.constraints import Constraints

    moves = [((0.5, 1), (0.5, -1), True), ((0.2, 1), (0.9, 0), True), ((2, 1), (2, -1), False),
             ((0.5, 1), (0.7, 2), False), ((-1, 1), (3, -1), True), ((-1, 1), (3.5, -1), False)]  # fmt: skip
    q = np.asarray([p for a, b, _ in moves for p in (a, b)], dtype=float)
    features = (q[:, 1:2], q[:, 0:1])
    pairs = np.arange(len(q)).reshape(-1, 2)
    assert Constraints.crosses_wall(features, pairs).tolist() == [want for *_, want in moves]


@pytest.mark.parametrize("features", [1, 48, 70])
def test_wall_crossings_equal_the_rule_on_every_feature(features):
    """Constraints.crosses_wall (packed sign words, then only the pairs with a sign change) against
    the rule written out densely: some feature whose orientation product is <= 0 and whose
    interpolated projection lies in [0, 1]; orientations with zeros and NaNs."""
    from region_engine.mechanisms.constraints import Constraints

    rng = np.random.default_rng(features)
    o = rng.normal(size=(400, features))
    o[rng.random(o.shape) < 0.05] = 0.0
    o[rng.random(o.shape) < 0.02] = np.nan
    lam = rng.normal(0.5, 0.7, size=o.shape)
    pairs = rng.integers(0, len(o), size=(5000, 2))
    o_u, o_v, l_u, l_v = o[pairs[:, 0]], o[pairs[:, 1]], lam[pairs[:, 0]], lam[pairs[:, 1]]
    with np.errstate(invalid="ignore", divide="ignore"):
        at = l_u + np.where(o_u != o_v, o_u / (o_u - o_v), 0.0) * (l_v - l_u)
    want = ((o_u * o_v <= 0) & (at >= 0) & (at <= 1)).any(axis=1)
    assert 0 < want.sum() < len(want)
    assert np.array_equal(Constraints.crosses_wall((o, lam), pairs), want)
