"""Clavel's Delta (issue 24) against tests/reference_delta.py, written from the issue's conventions
alone: kinematics in all eight working modes, enclosures and constraint columns sound on random
boxes, connected leaves' parts one piece, aspects / N-regions / volumes against the uniform grid,
no false inside, transitions on the serial singularity, design validation naming the field."""

from __future__ import annotations

import math

import numpy as np
import pytest
import reference_delta as ref
from scipy import ndimage

from region_engine import DesignError, build_model, design_from_dict
from region_engine.mechanisms.mechanism import ALL, NONE, mode_name
from region_engine.paving.labels import INSIDE_NEG, INSIDE_POS, OUTSIDE, connected_signs, is_connected, label_cells
from region_engine.paving.labels import label_sign as sign_of_label

DESIGN = ref.DELTA
FULL = ref.DELTA_FULL_TURN
WIDE = {**ref.DELTA, "joint_limits": [[-1.0, 2.5]] * 3}  # limits that leave transitions in the workspace
DEPTH = 6  # 64^3: the reference's counts are stable from 48^3 to 96^3 on the limited design


@pytest.fixture(scope="module")
def model():
    return build_model(design_from_dict(DESIGN), DEPTH)


@pytest.fixture(scope="module")
def wide_model():
    return build_model(design_from_dict(WIDE), 5)


@pytest.mark.parametrize("design", [DESIGN, FULL, WIDE])
def test_kinematics_agree_with_the_reference(design):
    mech = design_from_dict(design)
    assert [mode_name(m) for m in mech.modes] == list(ref.MODES)
    assert mech.periodic == (False, False, False)
    lo, hi = mech.workspace_box()
    assert np.allclose((lo, hi), ref.box(design))
    pts = lo + np.random.default_rng(0).random((6000, 3)) * (hi - lo)
    for mode in mech.modes:
        name = mode_name(mode)
        theta, ok = ref.inverse_kinematics(design, pts, name)
        ik = mech.inverse_kinematics(pts, mode)
        assert np.array_equal(ik.reach.all(axis=1), ok)
        diff = np.angle(np.exp(1j * (ik.joints[ok] - theta[ok])))
        assert np.abs(diff).max() < 1e-9
        assert (mech.branch_signs(pts[ok], ik.joints[ok]) == np.asarray(mode)).all()
        assert (np.sign(mech.b_diag(pts[ok], ik.joints[ok])) == -np.asarray(mode)).all()
        assert np.abs(mech.constraints(pts[ok], ik.joints[ok])).max() < 1e-12
        assert np.array_equal(mech.valid_sign(pts, mode), ref.exact_sign(design, pts, name))
        iks, dets = mech.all_modes(pts[:50])
        assert np.array_equal(iks[mech.modes.index(mode)].joints, mech.inverse_kinematics(pts[:50], mode).joints,
                              equal_nan=True)  # fmt: skip
        assert dets.shape == (8, 50)


@pytest.mark.parametrize("design", [DESIGN, FULL])
def test_enclosures_and_columns_are_sound(design):
    """Random boxes of three sizes, 16 poses in each: an inside label is the reference's valid
    pose of that det A sign, outside none; a det A sign holds wherever the mode is valid; the
    constraint columns hold every exact margin of a valid pose (of a pose whose leg reaches, for
    the reach columns)."""
    mech = design_from_dict(design)
    rng = np.random.default_rng(1)
    lo, hi = mech.workspace_box()
    for size in (0.2, 0.05, 0.01):
        c = lo + rng.random((600, 3)) * (hi - lo)
        b_lo, b_hi = c - size * rng.random((600, 3)), c + size * rng.random((600, 3))
        pts = b_lo[:, None] + rng.random((600, 16, 3)) * (b_hi - b_lo)[:, None]
        for mode in mech.modes:
            enc = mech.enclose(b_lo, b_hi, mode)
            lab = label_cells(enc)
            sign = ref.exact_sign(design, pts.reshape(-1, 3), mode_name(mode)).reshape(600, 16)
            assert not ((lab == OUTSIDE)[:, None] & (sign != 0)).any()
            inside = (lab == INSIDE_POS) | (lab == INSIDE_NEG)
            assert (sign[inside] == sign_of_label(lab[inside])[:, None]).all()
            claimed = (enc.det_sign != 0)[:, None] & (sign != 0)
            assert (sign[claimed] == np.broadcast_to(enc.det_sign[:, None], sign.shape)[claimed]).all()
            full = (enc.reach == ALL).all(axis=1)
            _, ok = ref.inverse_kinematics(design, pts.reshape(-1, 3), mode_name(mode))
            assert ok.reshape(600, 16)[full].all()
            assert not ok.reshape(600, 16)[(enc.reach == NONE).any(axis=1)].any()
            cb = mech.constraint_boxes(b_lo, b_hi, mode, gradients=True)
            margin, _, _ = mech.constraint_margins(pts.reshape(-1, 3), mode)
            margin = margin.reshape(600, 16, 13)
            valid = (sign != 0)[..., None] & np.isfinite(margin)  # +inf: a full-turn joint's (no limit)
            inside_col = (margin >= cb.value[:, None, :, 0] - 1e-12) & (margin <= cb.value[:, None, :, 1] + 1e-12)
            assert (inside_col | ~valid).all()
            reach_cols = [0, 1, 4, 5, 8, 9]
            assert (inside_col[..., reach_cols] | np.isnan(margin[..., reach_cols])).all()


def test_regions_against_the_grid(model):
    """The limited design: aspects and N-regions over 0.5% of the workspace as many as the grid's
    (2 and 2 at 48^3, 64^3 and 96^3), of the same (mode, sign), volumes within 2%."""
    g = ref.grid(DESIGN, 64)
    maps, comps = ref.components(g)
    total = ref.workspace_volume(g)
    theirs = sorted((c["mode"], c["sign"], c["volume"]) for c in ref.significant(comps, total))
    vols = model.volumes
    assert vols["workspace"]["estimate"] == pytest.approx(total, rel=0.02)
    est = vols["workspace"]["estimate"]
    pairs = zip(model.aspects, vols["aspects"], strict=True)
    mine = sorted((mode_name(a.mode), "+" if a.sign > 0 else "-", v["estimate"]) for a, v in pairs
                  if v["estimate"] > 0.005 * est)  # fmt: skip
    assert [m[:2] for m in mine] == [t[:2] for t in theirs]
    assert np.allclose([m[2] for m in mine], [t[2] for t in theirs], rtol=0.02)
    regions = ref.significant(ref.n_regions(g, maps, comps), total)
    n_vols = [v["estimate"] for v in vols["regions"] if v["estimate"] > 0.005 * est]
    assert len(n_vols) == len(regions)
    assert np.allclose(sorted(n_vols), sorted(r["volume"] for r in regions), rtol=0.02)


def test_no_false_inside(model, wide_model):
    rng = np.random.default_rng(2)
    for m, design in ((model, DESIGN), (wide_model, WIDE)):
        for mode, tree in zip(m.modes, m.trees, strict=True):
            ids = np.flatnonzero(sign_of_label(tree.label) != 0)
            if not len(ids):
                continue
            vol = tree.volume(ids)
            pick = rng.choice(ids, size=4000, p=vol / vol.sum())
            lo, hi = tree.bounds(pick)
            pts = lo + rng.random(lo.shape) * (hi - lo)
            assert (ref.exact_sign(design, pts, mode_name(mode)) == sign_of_label(tree.label[pick])).all()


def test_connected_leaves_parts_are_one_piece(wide_model):
    """Poses on a 7^3 grid of connected leaves: each det A sign's valid poses one 6-connected
    piece by the reference, none in a part the label calls empty."""
    t = np.linspace(0.0, 1.0, 7)
    grid = np.stack(np.meshgrid(t, t, t, indexing="ij"), -1).reshape(-1, 3)
    seen = 0
    for mode, tree in zip(wide_model.modes, wide_model.trees, strict=True):
        ids = np.flatnonzero(is_connected(tree.label))[:60]
        if not len(ids):
            continue
        lo, hi = tree.bounds(ids)
        poses = (lo[:, None, :] + grid[None] * (hi - lo)[:, None, :]).reshape(-1, 3)
        sign = ref.exact_sign(WIDE, poses, mode_name(mode)).reshape((len(ids),) + (7,) * 3)
        pieces = np.array([[ndimage.label(cell == s)[1] for s in (1, -1)] for cell in sign])
        assert (pieces <= 1).all()
        assert not ((pieces > 0) & ~connected_signs(tree.label[ids])).any()
        seen += len(ids)
    assert seen > 50


def test_transitions_are_on_the_serial_singularity(wide_model):
    """Each transition configuration, by the reference's kinematics: the leg's branches meet (|K|
    = rho), both aspects' modes give the same joints there, the other legs reach within limits,
    and det A has the aspects' sign."""
    assert wide_model.transitions
    e, w = ref.frames(WIDE)
    a, b = WIDE["proximal"], WIDE["distal"]
    for tr in wide_model.transitions:
        pa, pb = wide_model.aspects[tr.a], wide_model.aspects[tr.b]
        assert pa.sign == pb.sign
        assert [i for i in range(3) if pa.mode[i] != pb.mode[i]] == [tr.leg]
        p = np.asarray(tr.point)[None]
        d = p[0] + (WIDE["platform_radius"] - WIDE["base_radius"]) * e[tr.leg]
        u, v, h = d @ e[tr.leg], d @ w[tr.leg], d[2]
        k = (u * u + v * v + h * h + a * a - b * b) / (2 * a)
        assert abs(abs(k) - math.hypot(u, h)) < 1e-6
        th_a, _ = ref.inverse_kinematics(WIDE, p, mode_name(pa.mode))
        th_b, _ = ref.inverse_kinematics(WIDE, p, mode_name(pb.mode))
        assert np.abs(np.angle(np.exp(1j * (th_a - th_b)))).max() < 2e-3
        assert np.abs(np.angle(np.exp(1j * (th_a[0] - np.asarray(tr.joints))))).max() < 2e-3
        assert ref.in_limits(WIDE, th_a).all()
        assert np.sign(ref.det_a(WIDE, p, th_a)[0]) == pa.sign


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"proximal": -0.25}, "proximal", "greater than 0"),
        ({"distal": 0}, "distal", "greater than 0"),
        ({"base_radius": -1}, "base_radius", "greater than 0"),
        ({"platform_radius": 0}, "platform_radius", "greater than 0"),
        ({"base_angles": [0, 0, 2]}, "base_angles", "equal modulo 2 pi"),
        ({"base_angles": [0, 2 * math.pi, 2]}, "base_angles", "equal modulo 2 pi"),
        ({"joint_limits": [[0, 7], [0, 3], [0, 3]]}, "joint_limits", "full turn"),
        ({"joint_limits": [[3, 0], [0, 3], [0, 3]]}, "joint_limits", "empty limits"),
        ({"joint_limits": [[0, 1e-4], [0, 1e-4], [0, 1e-4]]}, "joint_limits", "no pose is reachable"),
        ({"proximal": 1e9}, "proximal", "less than or equal"),
        ({"distal": [0.6]}, "distal", ""),
        ({"distl": 0.6}, "distl", "did you mean 'distal'"),
    ],
)
def test_bad_designs_name_the_field(change, field, words):
    with pytest.raises(DesignError) as exc:
        design_from_dict({**DESIGN, **change})
    assert exc.value.field.startswith(field)
    assert words in exc.value.reason


def test_base_angles_default_and_describe():
    mech = design_from_dict({k: v for k, v in DESIGN.items() if k != "base_angles"})
    assert np.allclose(mech.describe()["base_angles"], DESIGN["base_angles"])
    assert design_from_dict(mech.describe()).describe() == mech.describe()


def test_a_study_varies_the_delta_s_rod():
    """A design study over `distal` and `base_radius` (studies/): each row's indices are those of
    the design built on its own, and a rod too short to reach is that row's error, not the study's."""
    from region_engine.studies import StudySpec, run_study
    from region_engine.studies.indices import design_indices

    vary = {"distal": {"values": [0.5]}, "base_radius": {"values": [0.2, 0.25]}}
    spec = StudySpec.from_dict({"base": DESIGN, "vary": vary, "depth": 4})
    rows = run_study(spec)
    assert len(rows) == 2 and {r["status"] for r in rows} == {"ok"}
    for r in rows:
        mine = design_indices(build_model(design_from_dict({**DESIGN, "distal": r["distal"],
                                                            "base_radius": r["base_radius"]}), 4))  # fmt: skip
        assert {k: r[k] for k in mine} == mine
    bad = run_study(StudySpec.from_dict({"base": DESIGN, "vary": {"distal": {"values": [0.01]}}, "depth": 4}))
    assert bad[0]["status"] == "error" and bad[0]["error"].startswith("joint_limits")
