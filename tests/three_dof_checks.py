"""Checks shared by the 3-RPR and 3-RRR tests: the engine against tests/reference3.py (an
independent grid reference with its own kinematics), never against the engine itself."""

from __future__ import annotations

import numpy as np
import reference3 as ref
from fold_paths import held_leg_ok

from region_engine.mechanisms.mechanism import mode_name, sign_name
from region_engine.paving.labels import (
    INSIDE_NEG,
    INSIDE_POS,
    OUTSIDE,
    connected_signs,
    is_connected,
    label_cells,
    label_sign,
)


def enclosure_errors(mech, design: dict, rng: np.random.Generator, k: int = 1500, samples: int = 16) -> int:
    """Boxes of several sizes: an inside(sign) label must hold at every sampled pose (valid, that
    det A sign, by the reference), an outside label at none. Returns the number of violations."""
    lo, hi = mech.workspace_box()
    bad = 0
    for _s, mode in enumerate(mech.modes):
        for scale in (0.01, 0.04, 0.15):
            c = lo + rng.random((k, 3)) * (hi - lo)
            w = (hi - lo) * scale * rng.random((k, 3))
            b_lo, b_hi = c - w / 2, c + w / 2
            lab = label_cells(mech.enclose(b_lo, b_hi, mode))
            pts = b_lo[:, None] + rng.random((k, samples, 3)) * (b_hi - b_lo)[:, None]
            sign = ref.exact_sign(design, pts.reshape(-1, 3), mode_name(mode)).reshape(k, samples)
            want = label_sign(lab)
            inside = (lab == INSIDE_POS) | (lab == INSIDE_NEG)
            bad += int((inside[:, None] & (sign != want[:, None])).any(axis=1).sum())
            bad += int(((lab == OUTSIDE)[:, None] & (sign != 0)).any(axis=1).sum())
    return bad


def kinematics_errors(mech, design: dict, rng: np.random.Generator, k: int = 4000) -> int:
    """IK validity and det A sign per mode agree with the reference; F(X, q) = 0 on them."""
    lo, hi = mech.workspace_box()
    pts = lo + rng.random((k, 3)) * (hi - lo)
    iks, dets = mech.all_modes(pts)
    bad = 0
    for s, mode in enumerate(mech.modes):
        ik = mech.inverse_kinematics(pts, mode)
        det = mech.det_a(pts, np.nan_to_num(ik.joints))
        mine = np.where(ik.valid & (np.abs(det) > mech.det_tolerance), np.sign(det), 0)
        theirs = ref.exact_sign(design, pts, mode_name(mode))
        bad += int((mine != theirs).sum())
        both = np.where(iks[s].valid, np.sign(dets[s]), 0)
        bad += int((both != mine).sum())
        if hasattr(mech, "valid_sign"):  # the fast path gives the IK's answers
            bad += int((mech.valid_sign(pts, mode) != mine).sum())
        res = mech.constraints(pts[ik.valid], ik.joints[ik.valid])
        bad += int((np.abs(res) > 1e-8 * (1 + np.abs(pts).max()) ** 2).sum())
    return bad


def reference_classes(design: dict, n: int, fraction: float = 0.01) -> tuple[dict, float]:
    lo, hi = ref.default_box(design)
    grid = ref.pose_grid(design, tuple((hi - lo) / n))
    total = ref.workspace_volume(grid)
    out: dict[tuple[str, str], list[float]] = {}
    for c in ref.significant(ref.components(grid, samples=False), total, fraction):
        out.setdefault((c["mode"], c["sign"]), []).append(c["volume"])
    return {k: sorted(v, reverse=True) for k, v in out.items()}, total


def engine_classes(model, fraction: float = 0.01) -> dict:
    vols = model.volumes
    total = vols["workspace"]["estimate"]
    out: dict[tuple[str, str], list[float]] = {}
    for a, v in zip(model.aspects, vols["aspects"], strict=True):
        if v["estimate"] >= fraction * total:
            out.setdefault((mode_name(a.mode), sign_name(a.sign)), []).append(v["estimate"])
    return {k: sorted(v, reverse=True) for k, v in out.items()}


def false_inside(model, design: dict, rng: np.random.Generator, k: int = 20_000) -> int:
    """Random poses in random inside cells (by volume): the reference must find each valid in the
    cell's working mode with the cell's det A sign."""
    bad = 0
    for _mode, tree, pick, sign in _sampled_leaves(model, design, rng, k, lambda t: label_sign(t.label) != 0):
        bad += int((sign != label_sign(tree.label[pick])).sum())
    return bad


def _sampled_leaves(model, design: dict, rng: np.random.Generator, k: int, which):
    """Per sheet with leaves `which(tree)` (a mask): (mode, tree, leaves, reference det A sign of
    a random pose in each), k poses in all, leaves drawn by volume."""
    for mode, tree in zip(model.modes, model.trees, strict=True):
        ids = np.flatnonzero(which(tree))
        if len(ids) == 0:
            continue
        vol = tree.volume(ids)
        pick = rng.choice(ids, size=k // len(model.modes), p=vol / vol.sum())
        lo, hi = tree.bounds(pick)
        pts = lo + rng.random(lo.shape) * (hi - lo)
        yield mode, tree, pick, ref.exact_sign(design, pts, mode_name(mode))


def false_connected(model, design: dict, rng: np.random.Generator, k: int = 20_000) -> int:
    """Random poses in random connected leaves (labels.py; by volume): where the reference finds
    one valid with a det A sign, the leaf's label must name a part of that sign (a part it calls
    empty has no valid pose). Returns the number of violations."""
    bad = 0
    for _mode, tree, pick, sign in _sampled_leaves(model, design, rng, k, lambda t: is_connected(t.label)):
        has = connected_signs(tree.label[pick])
        bad += int(((sign > 0) & ~has[:, 0]).sum() + ((sign < 0) & ~has[:, 1]).sum())
    return bad


def assert_transition_holds(model, design: dict, t) -> None:
    """A transition configuration, checked with the reference's kinematics: the leg is stretched
    or folded, both branches give the same elbow, the other legs reach within limits, and det A
    has the sign of both aspects (through B_i = A_i with a_i = b_i: the held leg's elbow is the
    joint's, and the configuration is valid with that sign)."""
    a_len, b_len = np.asarray(design["proximal"]), np.asarray(design["distal"])
    pa, pb = model.aspects[t.a], model.aspects[t.b]
    assert pa.sign == pb.sign
    assert [i for i in range(3) if pa.mode[i] != pb.mode[i]] == [t.leg]
    pose = np.asarray(t.point)[None]
    b_pt = ref.platform_points(design, pose)[0, t.leg]
    r = np.hypot(*(b_pt - np.asarray(design["bases"][t.leg])))
    gap = min(abs(r - (a_len[t.leg] + b_len[t.leg])), abs(r - abs(a_len[t.leg] - b_len[t.leg])))
    assert gap < 1e-6
    ik_a = ref.inverse_kinematics(design, pose, mode_name(pa.mode))
    ik_b = ref.inverse_kinematics(design, pose, mode_name(pb.mode))
    if r < 1e-9:  # B_i = A_i with a_i = b_i: the leg turns freely, its elbow is the joint's
        elbow = np.asarray(design["bases"][t.leg]) + a_len[t.leg] * np.array(
            [np.cos(t.joints[t.leg]), np.sin(t.joints[t.leg])]
        )
        assert abs(np.hypot(*(b_pt - elbow)) - b_len[t.leg]) < 1e-9
        assert held_leg_ok(design, pose, t.leg, t.joints[t.leg], mode_name(pa.mode), pa.sign)[0]
    else:
        assert np.allclose(ik_a["elbows"][0, t.leg], ik_b["elbows"][0, t.leg], atol=1e-3)
        assert np.sign(ref.det_a(design, pose, mode_name(pa.mode), unit=True)[0]) == pa.sign
    others = [i for i in range(3) if i != t.leg]
    assert ik_a["in_limits"][0, others].all()
    assert np.abs(np.angle(np.exp(1j * (np.asarray(t.joints) - ik_a["joints"][0]))))[others].max() < 1e-6
