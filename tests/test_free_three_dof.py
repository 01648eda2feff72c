"""Free-aspects of the planar 3-DOF robots (issue 26): obstacles and link collisions for the 3-RPR
and the 3-RRR, against the tests' own reference (reference3_free.py: reference3's kinematics, its
own segment / triangle / circle / polygon distances, reference3's grid components)."""

from __future__ import annotations

import numpy as np
import pytest
import reference3 as ref
import reference3_free as rf

from region_engine import DesignError, build_model, design_from_dict
from region_engine.mechanisms.constraints import ALL, NONE
from region_engine.mechanisms.mechanism import mode_name, sign_name
from region_engine.paving.labels import INSIDE_NEG, INSIDE_POS, label_sign
from region_engine.tasks.continuous import continuous
from region_engine.tasks.curves import make_curve

SPLIT = {"type": "circle", "center": [20.0, 5.0], "radius": 3.0}  # cuts the Innocenti 3-RPR's '-' aspect in two
RPR_SPLIT = {**ref.INNOCENTI_3RPR, "obstacles": [SPLIT]}
RPR_ALL = {
    **ref.INNOCENTI_3RPR,
    "obstacles": [SPLIT, {"type": "polygon", "points": [[5.0, 20.0], [9.0, 19.0], [8.0, 21.0], [7.0, 24.0]]}],
    "link_radius": 0.2,
    "link_collisions": True,
}
RRR_ALL = {
    **ref.RRR_SYMMETRIC,
    "obstacles": [
        {"type": "circle", "center": [0.0, -6.0], "radius": 1.5},
        {"type": "polygon", "points": [[4.0, 4.0], [6.0, 4.0], [5.0, 5.0], [5.5, 6.0]]},
    ],
    "link_radius": 0.1,
    "link_collisions": True,
}
DEPTH = 6  # 64 cells per axis


def _sample_poses(mech, rng: np.random.Generator, k: int) -> np.ndarray:
    lo, hi = mech.workspace_box()
    return lo + rng.random((k, 3)) * (hi - lo)


# ------------------------------------------------------------------ design fields
@pytest.mark.parametrize("base", [ref.INNOCENTI_3RPR, ref.RRR_SYMMETRIC], ids=["3-RPR", "3-RRR"])
@pytest.mark.parametrize(
    ("extra", "field"),
    [
        ({"obstacles": [{"type": "polygon", "points": [[0, 5], [1, 5]]}]}, "obstacles.0.polygon.points"),
        ({"obstacles": [{"type": "circle", "center": [3, 5], "radius": -1}]}, "obstacles.0.circle.radius"),
        ({"obstacles": [{"type": "circle", "center": "base 1", "radius": 0.5}]}, "obstacles"),
        ({"link_radius": -0.1}, "link_radius"),
        ({"link_collisions": "sometimes"}, "link_collisions"),
        ({"passive_limits": [-1, 1]}, "passive_limits"),
    ],
)
def test_bad_fields_are_named(base, extra, field):
    if extra.get("obstacles") and extra["obstacles"][0].get("center") == "base 1":
        extra = {"obstacles": [{"type": "circle", "center": base["bases"][0], "radius": 0.5}]}
    with pytest.raises(DesignError) as err:
        design_from_dict({**base, **extra})
    assert err.value.field == field, err.value


@pytest.mark.parametrize("design", [RPR_ALL, RRR_ALL], ids=["3-RPR", "3-RRR"])
def test_design_round_trips_and_names_its_links(design):
    mech = design_from_dict(design)
    d = mech.describe()
    assert d["obstacles"] == design["obstacles"] and d["link_radius"] == design["link_radius"] and d["link_collisions"]
    assert design_from_dict(d).describe() == d
    names = mech.free_constraints.layout.all_names
    if design["kind"] == "3-RPR":
        assert names == ("leg 1", "leg 2", "leg 3", "platform")
    else:
        assert names == (*(f"leg {i} {p}" for i in (1, 2, 3) for p in ("proximal", "distal")), "platform")
    plain = {k: v for k, v in design.items() if k not in ("obstacles", "link_radius", "link_collisions")}
    assert design_from_dict(plain).free_constraints is None


# ------------------------------------------------------------------ exact checks and enclosures
@pytest.mark.parametrize("design", [RPR_ALL, RRR_ALL], ids=["3-RPR", "3-RRR"])
def test_configurations_are_checked_exactly(design):
    """Every mode's validity with det A sign equals the reference's free signs (the IK, all_modes and
    valid_sign alike); each violated constraint the engine names is one the reference finds met."""
    mech = design_from_dict(design)
    pts = _sample_poses(mech, np.random.default_rng(0), 6000)
    iks, dets = mech.all_modes(pts)
    theirs = rf.free_signs(design, pts)
    named = {"obstacle": 0, "link-collision": 0}
    for s, mode in enumerate(mech.modes):
        ik = mech.inverse_kinematics(pts, mode)
        det = mech.det_a(pts, np.nan_to_num(ik.joints))
        mine = np.where(ik.valid & (np.abs(det) > mech.det_tolerance), np.sign(det), 0)
        assert np.array_equal(mine, theirs[mode_name(mode)]), mode
        assert np.array_equal(np.where(iks[s].valid, np.sign(dets[s]), 0), mine)
        assert np.array_equal(mech.valid_sign(pts, mode), mine)
        hits = {(o, n): h for o, n, h in rf.obstacle_hits(design, pts, mode_name(mode))}
        pairs = {frozenset(p): h for p, h in rf.collision_hits(design, pts, mode_name(mode))}
        for row in np.flatnonzero(ik.violated >= 0):
            why = mech.free_constraints.explain(int(ik.violated[row]))
            if why["reason"] == "obstacle":
                assert hits[why["obstacle"], why["link"]][row], why
            else:
                assert why["reason"] == "link-collision" and pairs[frozenset(why["links"])][row], why
            named[why["reason"]] += 1
    assert named["obstacle"] > 50 and named["link-collision"] > 50  # both are exercised


def test_link_points_are_the_configurations_joint_points():
    """The 3-RRR's link_points (read by the neck search's wall test) are the reference IK's A_i,
    E_i, B_i at every valid pose, and lie in the point-box enclosures link_boxes(p, p)."""
    mech = design_from_dict(RRR_ALL)
    pts = _sample_poses(mech, np.random.default_rng(3), 4000)
    for mode in mech.modes:
        valid = mech.valid_sign(pts, mode) != 0
        mine = mech.link_points(pts[valid], mode).lo
        boxes = mech.link_boxes(pts[valid], pts[valid], mode)
        assert ((boxes.lo <= mine) & (mine <= boxes.hi)).all()
        segs, _ = rf.links(RRR_ALL, pts[valid], mode_name(mode))
        for i in range(3):  # leg i: proximal A_i E_i, distal E_i B_i; points A_i, E_i, B_i at 3 i ...
            (_, _, a, e), (_, _, _, b) = segs[2 * i], segs[2 * i + 1]
            assert np.allclose(mine[:, 3 * i : 3 * i + 3], np.stack([a, e, b], axis=1), atol=1e-9)
        assert valid.sum() > 100


@pytest.mark.parametrize("design", [RPR_ALL, RRR_ALL], ids=["3-RPR", "3-RRR"])
def test_free_statuses_over_boxes_are_proofs(design):
    """ALL: every sampled reachable configuration of the box is free; NONE: none is (the reference)."""
    mech = design_from_dict(design)
    rng = np.random.default_rng(1)
    seen = {ALL: 0, NONE: 0}
    lo_b, hi_b = mech.workspace_box()
    for scale in (0.005, 0.02, 0.08):
        c = lo_b + rng.random((2000, 3)) * (hi_b - lo_b)
        w = (hi_b - lo_b) * scale
        lo, hi = c - w / 2, c + w / 2
        for mode in mech.modes[:: 1 if len(mech.modes) == 1 else 3]:
            enc = mech.enclose(lo, hi, mode)
            for status in (ALL, NONE):
                rows = np.flatnonzero(enc.free == status)[:200]
                pts = (lo[rows, None] + rng.random((len(rows), 12, 3)) * (hi - lo)[rows, None]).reshape(-1, 3)
                reach = ref.inverse_kinematics(design, pts, mode_name(mode))["reach"].all(axis=1)
                ok = rf.free(design, pts, mode_name(mode))
                assert (ok[reach] == (status == ALL)).all(), (mode, scale, status)
                seen[status] += int(reach.sum())
    assert seen[ALL] > 1000 and seen[NONE] > 1000


# ------------------------------------------------------------------ regions against the grid
@pytest.fixture(scope="module")
def split_model():
    return build_model(design_from_dict(RPR_SPLIT), DEPTH)


def _classes(comps: list[dict], total: float, fraction: float) -> dict:
    out: dict = {}
    for c in ref.significant(comps, total, fraction):
        out.setdefault((c["mode"], c["sign"]), []).append(c["volume"])
    return {k: sorted(v, reverse=True) for k, v in out.items()}


def test_split_3rpr_matches_the_free_grid(split_model):
    """Free-aspects over 0.5% of the workspace: the same classes and counts as the reference's 64^3
    grid (the circle cuts the '-' aspect in two), volumes within 2%, N-regions (the aspects: no
    serial singularity) as many."""
    model = split_model
    lo, hi = ref.default_box(RPR_SPLIT)
    grid = rf.free_grid(RPR_SPLIT, tuple((hi - lo) / 64))
    total = ref.workspace_volume(grid)
    labels = rf.free_labels(grid)
    theirs = _classes(rf.free_components(grid, labels), total, 0.005)
    vols = model.volumes
    mine: dict = {}
    for a, v in zip(model.aspects, vols["aspects"], strict=True):
        if v["estimate"] >= 0.005 * vols["workspace"]["estimate"]:
            mine.setdefault((mode_name(a.mode), sign_name(a.sign)), []).append(v["estimate"])
    mine = {k: sorted(v, reverse=True) for k, v in mine.items()}
    counts = {k: len(v) for k, v in mine.items()}
    assert counts == {k: len(v) for k, v in theirs.items()} == {("", "+"): 1, ("", "-"): 2}
    for k, v in mine.items():
        assert np.allclose(v, theirs[k], rtol=0.02), (k, v, theirs[k])
    assert vols["workspace"]["estimate"] == pytest.approx(total, rel=0.02)
    big = [r for r, v in zip(model.regions, vols["regions"], strict=True) if v["estimate"] >= 0.005 * total]
    regions = rf.free_regions(grid, labels)
    assert len(big) == len([r for r in regions if r["volume"] >= 0.005 * total]) == 3


def test_link_collisions_3rpr_matches_the_grid_cut_at_walls():
    """Link collisions alone at depth 6 against the 64^3 free grid whose components are cut at walls
    (reference3_free.free_labels): the same free-aspects over 0.5% per class (each of the plain
    aspects in four pieces: leg 1 sweeping over A_3 and others), the workspace within 1%, each
    class's volume within 2% (how a piece's cells split at a wall differs at one cell's resolution),
    and no false inside."""
    design = {**ref.INNOCENTI_3RPR, "link_collisions": True}
    model = build_model(design_from_dict(design), DEPTH)
    lo, hi = ref.default_box(design)
    grid = rf.free_grid(design, tuple((hi - lo) / 64))
    total = ref.workspace_volume(grid)
    theirs = _classes(rf.free_components(grid), total, 0.005)
    vols = model.volumes
    mine: dict = {}
    for a, v in zip(model.aspects, vols["aspects"], strict=True):
        if v["estimate"] >= 0.005 * total:
            mine.setdefault((mode_name(a.mode), sign_name(a.sign)), []).append(v["estimate"])
    assert {k: len(v) for k, v in mine.items()} == {k: len(v) for k, v in theirs.items()}
    assert all(len(v) >= 3 for v in theirs.values())
    for k, v in mine.items():
        assert sum(v) == pytest.approx(sum(theirs[k]), rel=0.02), (k, v, theirs[k])
    assert vols["workspace"]["estimate"] == pytest.approx(total, rel=0.01)
    tree = model.trees[0]
    ids = np.flatnonzero(label_sign(tree.label) != 0)
    pick = np.random.default_rng(6).choice(ids, size=20_000, p=tree.volume(ids) / tree.volume(ids).sum())
    b_lo, b_hi = tree.bounds(pick)
    pts = b_lo + np.random.default_rng(7).random(b_lo.shape) * (b_hi - b_lo)
    assert np.array_equal(rf.free_signs(design, pts)[""], label_sign(tree.label[pick]))


def test_no_false_inside_among_sampled_poses(split_model):
    model = split_model
    rng = np.random.default_rng(2)
    tree = model.trees[0]
    ids = np.flatnonzero(np.isin(tree.label, (INSIDE_POS, INSIDE_NEG)))
    vol = tree.volume(ids)
    pick = rng.choice(ids, size=20_000, p=vol / vol.sum())
    lo, hi = tree.bounds(pick)
    pts = lo + rng.random(lo.shape) * (hi - lo)
    assert np.array_equal(rf.free_signs(RPR_SPLIT, pts)[""], label_sign(tree.label[pick]))


# ------------------------------------------------------------------ first contact along curves
def _segment_case(design: dict, mode: str, reason: str, rng: np.random.Generator, mech) -> tuple:
    """A pose segment valid with one det A sign all along by the plain reference, free at its start,
    whose first failure (by the free reference) is a violated constraint of kind `reason`."""
    for _ in range(4000):
        p0, p1 = _sample_poses(mech, rng, 2)
        p1 = p0 + 0.3 * (p1 - p0)
        ts = np.linspace(0, 1, 801)
        path = lambda t, p0=p0, p1=p1: p0 + np.asarray(t)[:, None] * (p1 - p0)  # noqa: E731
        plain = ref.exact_signs(design, path(ts), (mode,))[mode]
        if plain[0] == 0 or not (plain == plain[0]).all() or not rf.free(design, p0[None], mode)[0]:
            continue
        t_ref = rf.first_contact(design, path, mode)
        if np.isnan(t_ref) or t_ref > 0.98:
            continue
        after = path(np.array([t_ref + 1e-7]))
        kinds = {"obstacle": [h[0] for _, _, h in rf.obstacle_hits(design, after, mode)],
                 "link-collision": [h[0] for _, h in rf.collision_hits(design, after, mode)]}  # fmt: skip
        if any(kinds[reason]) and not any(v for k, hs in kinds.items() if k != reason for v in hs):
            return p0, p1, t_ref, path
    raise AssertionError("no such segment found")


@pytest.mark.parametrize("reason", ["obstacle", "link-collision"])
def test_first_contact_along_a_segment_matches_bisection(reason):
    design = RPR_ALL if reason == "link-collision" else RPR_SPLIT
    mech = design_from_dict(design)
    model = build_model(mech, 4)
    rng = np.random.default_rng(3 if reason == "obstacle" else 4)
    p0, p1, t_ref, path = _segment_case(design, "", reason, rng, mech)
    r = continuous(model, make_curve({"type": "segment", "start": p0.tolist(), "end": p1.tolist()}, dim=3))
    m = r["modes"][0]
    assert m["reason"] == reason, m
    assert abs(m["fails_at"] - t_ref) < 1e-6, (m, t_ref)
    after = path(np.array([t_ref + 1e-7]))
    if reason == "obstacle":
        hit = {(o, n): h[0] for o, n, h in rf.obstacle_hits(design, after, "")}
        assert hit[m["obstacle"], m["link"]], m
    else:
        hit = {frozenset(p): h[0] for p, h in rf.collision_hits(design, after, "")}
        assert hit[frozenset(m["links"])], m


# ------------------------------------------------------------------ the 3-RRR at a small depth
@pytest.fixture(scope="module")
def rrr_model():
    return build_model(design_from_dict(RRR_ALL), 4)


@pytest.mark.slow
def test_rrr_no_false_inside_and_first_contact(rrr_model):
    """The 3-RRR with both obstacles, capsule links and link collisions at depth 4: sampled poses of
    inside cells are free and valid with the cell's sign in every mode; a segment's first obstacle
    contact matches the reference's bisection."""
    model = rrr_model
    rng = np.random.default_rng(5)
    for mode, tree in zip(model.modes, model.trees, strict=True):
        ids = np.flatnonzero(label_sign(tree.label) != 0)
        if len(ids) == 0:
            continue
        pick = rng.choice(ids, size=2000, p=tree.volume(ids) / tree.volume(ids).sum())
        lo, hi = tree.bounds(pick)
        pts = lo + rng.random(lo.shape) * (hi - lo)
        name = mode_name(mode)
        assert np.array_equal(rf.free_signs(RRR_ALL, pts, (name,))[name], label_sign(tree.label[pick])), name
    mode = "+-+"
    p0, p1, t_ref, path = _segment_case(RRR_ALL, mode, "obstacle", rng, model.mechanism)
    curve = make_curve({"type": "segment", "start": p0.tolist(), "end": p1.tolist()}, dim=3)
    r = continuous(model, curve, seconds=300)  # 8 modes, capsules and a polygon: ~15 s here, more under load
    m = next(x for x in r["modes"] if x["working_mode"] == mode)
    assert m["reason"] == "obstacle" and abs(m["fails_at"] - t_ref) < 1e-6, (m, t_ref)
    hit = {(o, n): h[0] for o, n, h in rf.obstacle_hits(RRR_ALL, path(np.array([t_ref + 1e-7])), mode)}
    assert hit[m["obstacle"], m["link"]], m


# ------------------------------------------------------------------ service: features and picture
def test_regions_show_the_obstacles_on_slices_and_projection(split_model):
    from app.formats.geojson import features
    from app.formats.render import render_png

    for phi in (None, 0.7):
        got = [f for f in features(split_model, None, "estimate", phi) if f["properties"]["kind"] == "obstacle"]
        assert [f["id"] for f in got] == ["O1"] and got[0]["properties"]["center"] == SPLIT["center"]
        ring = np.asarray(got[0]["geometry"]["coordinates"][0])
        assert np.allclose(np.hypot(*(ring - SPLIT["center"]).T), SPLIT["radius"], atol=1e-3)
    assert render_png(split_model)[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("design", "depth"), [(RPR_ALL, 6), pytest.param(RRR_ALL, 5, marks=pytest.mark.slow)], ids=["3-RPR", "3-RRR"]
)
def test_trees_skip_the_connectedness_proof_only_where_it_cannot_hold(design, depth):
    """The build asks for the connectedness proof only over boxes whose every configuration is free
    (regions/build.py: the proof covers no other, constraints.free_extra): its trees are those of
    asking it over every boundary box, connected leaves included (the first depths that have some)."""
    from region_engine.paving.labels import CONNECTED_BOTH, CONNECTED_NEG, CONNECTED_POS, connected_label, label_cells
    from region_engine.paving.retraction import connected_parts, corner_codes
    from region_engine.paving.tree import build_trees
    from region_engine.regions.build import _build_sheets

    mech = design_from_dict(design)
    modes = mech.modes

    def classify(a, b, sheet):
        out = np.empty(len(a), dtype=np.int8)
        for s in np.unique(sheet):
            rows = np.flatnonzero(sheet == s)
            out[rows] = label_cells(mech.enclose(a[rows], b[rows], modes[s]))
        return out

    def settle(a, b, sheet):
        status, corner = np.empty((len(a), 2), dtype=np.int8), np.empty((len(a), 2, 3))
        for s in np.unique(sheet):
            rows = np.flatnonzero(sheet == s)
            status[rows], corner[rows] = connected_parts(mech, a[rows], b[rows], modes[s], corners=True)
        return connected_label(status), corner_codes(a, b, corner)

    lo, hi = mech.workspace_box()
    every, _ = build_trees(classify, lo, hi, depth, len(modes), tuple(mech.periodic), None, settle)
    built, _ = _build_sheets(mech, depth)
    assert sum(np.isin(t.label, [CONNECTED_POS, CONNECTED_NEG, CONNECTED_BOTH]).sum() for t in every)
    for a, b in zip(every, built, strict=True):
        for field in ("level", "index", "label", "corner"):
            assert np.array_equal(getattr(a, field), getattr(b, field)), field
