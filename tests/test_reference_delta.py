"""tests/reference_delta.py's parallel-rods walls (issue 24, the full-turn Delta): on the spheres
`parallel_spheres` gives, det A vanishes with rank 1 and keeps its sign on both sides (a sign test
cannot see it); `walls` cuts a segment only where two rods coincide on it (det A = 0), and every
segment near the spheres along which det A vanishes unseen by a sign test is one it cuts."""

from __future__ import annotations

import numpy as np
import reference_delta as ref

FULL = ref.DELTA_FULL_TURN


def _sphere_poses(n: int, seed: int) -> list[tuple[float, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    lo, hi = ref.box(FULL)
    out = []
    for theta, c in ref.parallel_spheres(FULL):
        u = rng.normal(size=(n, 3))
        u /= np.linalg.norm(u, axis=1)[:, None]
        p = c + FULL["distal"] * u
        keep = ((p > lo) & (p < hi)).all(1)
        out.append((theta, p[keep], u[keep]))
    return out


def _rods(p: np.ndarray, theta: np.ndarray) -> np.ndarray:
    e, _ = ref.frames(FULL)
    return p[:, None, :] + FULL["platform_radius"] * e[None] - ref.elbows(FULL, theta)


def test_parallel_rods_are_a_double_zero_of_det_a():
    """In every mode, a patch of each sphere where the mode's configuration (the reference's IK)
    is theta* for all three legs: det A = 0 there with two singular values zero, and a pose 1e-3
    either side along the normal is valid with one det A sign on both sides (nearly everywhere)."""
    for theta, p, u in _sphere_poses(3000, 0):
        for mode in ref.MODES:
            th, ok = ref.inverse_kinematics(FULL, p, mode)
            on = ok & (np.abs(np.angle(np.exp(1j * (th - theta)))) < 1e-7).all(1)
            assert on.sum() > 100
            sv = np.linalg.svd(_rods(p[on], th[on]), compute_uv=False)
            assert sv[:, 0].min() > 0.5 and sv[:, 1:].max() < 1e-6
            assert np.abs(ref.det_a(FULL, p[on], th[on])).max() < 1e-12
            sides = [ref.exact_sign(FULL, p[on] + s * 1e-3 * u[on], mode) for s in (1, -1)]
            both = (sides[0] != 0) & (sides[1] != 0)
            assert both.mean() > 0.6 and (sides[0][both] == sides[1][both]).mean() > 0.99


def _samples(p: np.ndarray, q: np.ndarray, mode: str, m: int) -> tuple[np.ndarray, np.ndarray]:
    """(valid sign (n, m + 1), |det A| (n, m + 1)) at m + 1 points from p to q."""
    t = np.linspace(0.0, 1.0, m + 1)
    x = (p[:, None, :] + t[None, :, None] * (q - p)[:, None, :]).reshape(-1, 3)
    th, _ = ref.inverse_kinematics(FULL, x, mode)
    det = np.abs(ref.det_a(FULL, x, th)).reshape(len(p), m + 1)
    return ref.exact_sign(FULL, x, mode).reshape(len(p), m + 1), det


def _coinciding_rods(p: np.ndarray, q: np.ndarray, mode: str) -> np.ndarray:
    """(n,) bool: where the segment crosses a sphere (257 samples of |x - C| - b, bisected), the
    reference's IK of the mode has two rods equal."""
    out = np.zeros(len(p), bool)
    t = np.linspace(0.0, 1.0, 257)
    for _, c in ref.parallel_spheres(FULL):
        f = np.linalg.norm(p[:, None] + t[None, :, None] * (q - p)[:, None] - c, axis=-1) - FULL["distal"]
        seg, j = np.nonzero(np.sign(f[:, :-1]) != np.sign(f[:, 1:]))
        lo, hi, side0 = t[j], t[j + 1], np.sign(f[seg, j])
        for _ in range(50):
            mid = (lo + hi) / 2
            side = np.linalg.norm(p[seg] + mid[:, None] * (q - p)[seg] - c, axis=1) - FULL["distal"]
            keep = np.sign(side) == side0
            lo, hi = np.where(keep, mid, lo), np.where(keep, hi, mid)
        x = p[seg] + lo[:, None] * (q - p)[seg]
        th, ok = ref.inverse_kinematics(FULL, x, mode)
        rods = _rods(x, th)
        gap = np.min([np.linalg.norm(rods[:, k] - rods[:, m], axis=1) for k, m in ((0, 1), (0, 2), (1, 2))], 0)
        np.logical_or.at(out, seg, ok & (gap < 1e-6))
    return out


def test_walls_cut_exactly_the_segments_where_rods_coincide():
    """Short segments through the spheres and random ones. A cut segment crosses a sphere where
    two rods of the mode's configuration (the reference's IK) are equal, so det A = 0 there; a
    segment valid at 65 samples with one det A sign at its ends is cut where det A shows the other
    sign at a sample (a sliver) or dips to 1e-3 of its larger end's at an inner sample (a double
    zero c (t - t0)^2 is at most c / 128^2 at the nearest sample, its larger end c / 4 or more):
    near the spheres, these are the zeros a sign test misses."""
    rng = np.random.default_rng(3)
    lo, hi = ref.box(FULL)
    through = [p - 0.02 * rng.random((len(p), 1)) * u for _, p, u in _sphere_poses(300, 1)]
    p = np.concatenate([*through, lo + rng.random((300, 3)) * (hi - lo)])
    d = rng.normal(size=p.shape)
    q = p + 0.03 * d / np.linalg.norm(d, axis=1)[:, None]
    cuts = ref.walls(FULL, p, q)
    seen = seen_hidden = 0
    for mode in ref.MODES:
        cut = cuts[mode]
        assert _coinciding_rods(p[cut], q[cut], mode).all()
        sign, det = _samples(p, q, mode, 64)
        valid = (sign != 0).all(1) & (sign[:, 0] == sign[:, -1])
        dip = det.min(1) < 1e-3 * np.maximum(det[:, 0], det[:, -1])
        inner = dip & (det.argmin(1) > 0) & (det.argmin(1) < det.shape[1] - 1)
        hidden = valid & (inner | (sign != sign[:, :1]).any(1))
        assert cut[hidden].all()
        seen += int(cut.sum())
        seen_hidden += int(hidden.sum())
    assert seen > 100 and seen_hidden > 50
