"""The Delta's compiled few-point IK (mechanisms/delta_small.py) is `Delta.all_modes` bit for bit,
and the few-point path on a Delta model answers as the vectorised one."""

from __future__ import annotations

import importlib
import math

import numpy as np
import orjson
import pytest
import reference_delta as ref

from region_engine import design_from_dict, locate
from region_engine.tasks import few_kernels, lookup
from region_engine.tasks.warm import warm

p2p = importlib.import_module("region_engine.tasks.point_to_point")  # the package re-exports the function

MIXED = {**ref.DELTA, "joint_limits": [[-1.0, 2.5], [0.0, 2 * math.pi], [2.0, 4.5]],
         "base_angles": [0.3, 2.0, 4.4], "platform_radius": 0.3}  # fmt: skip
FOLDED = {**ref.DELTA, "proximal": 0.4, "distal": 0.4}  # a = b: no hole about A_i
DESIGNS = [ref.DELTA, ref.DELTA_FULL_TURN, {**ref.DELTA, "joint_limits": [[-1.0, 2.5]] * 3}, MIXED, FOLDED]


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)


def _edge_poses(design: dict, rng: np.random.Generator, k: int) -> np.ndarray:
    """Poses where rounding decides: on an arm's axis (rho = 0), on a leg's serial singularity
    (arm and rod's in-plane part aligned), with a joint on a limit, on cell corners, on the
    base plane and the z axis, far outside."""
    e, w = ref.frames(design)
    a, b, big_r, r = (design[n] for n in ("proximal", "distal", "base_radius", "platform_radius"))
    out = []
    for _ in range(k):
        j, kind = int(rng.integers(3)), int(rng.integers(6))
        foot = (big_r - r) * e[j]  # P of D = 0
        if kind == 0:  # on leg j's arm axis
            p = foot + rng.uniform(-1, 1) * w[j]
        elif kind in (1, 2):  # leg j folded out or in: |K| = rho
            t, v = rng.uniform(-math.pi, math.pi), rng.uniform(-0.9, 0.9) * b
            reach = a + math.sqrt(b * b - v * v) if kind == 1 else a - math.sqrt(b * b - v * v)
            p = foot + reach * (math.cos(t) * e[j] - math.sin(t) * np.array([0, 0, 1.0])) + v * w[j]
        elif kind == 3:  # leg j's joint exactly on a limit
            t = design["joint_limits"][j][int(rng.integers(2))]
            elbow = big_r * e[j] + a * (math.cos(t) * e[j] - math.sin(t) * np.array([0, 0, 1.0]))
            d = rng.normal(size=3)
            p = elbow + b * d / np.linalg.norm(d) - r * e[j]
        elif kind == 4:  # a corner of a 2^n grid over the box
            lo, hi = ref.box(design)
            n = 2 ** int(rng.integers(1, 9))
            p = lo + (hi - lo) * rng.integers(0, n + 1, 3) / n
        else:  # base plane, z axis, far away
            p = rng.choice([np.array([*rng.uniform(-1, 1, 2), 0.0]), np.array([0, 0, rng.uniform(-1, 0)]),
                            rng.uniform(-50, 50, 3)])  # fmt: skip
        out.append(p)
    return np.array(out)


@pytest.mark.parametrize("design", DESIGNS)
def test_compiled_all_modes_is_all_modes_bit_for_bit(design):
    """Batches of 1 to 300 poses (numpy's SIMD loops treat short arrays and tails apart), random
    and on the edges where the vectorised path's rounding decides reach, limits and det A."""
    rng = np.random.default_rng(7)
    mech = design_from_dict(design)
    lo, hi = mech.workspace_box()
    reached = 0
    for k in (1, 2, 3, 7, 10, 16, 300):
        for _ in range(6):
            uniform = rng.uniform(lo - 0.1, hi + 0.1, (k, 3))
            pts = np.where(rng.random((k, 1)) < 0.5, uniform, _edge_poses(design, rng, k))
            valid, joints, det = mech.all_modes_small(pts)
            iks, ref_det = mech.all_modes(pts)
            assert _same(valid, np.stack([ik.valid for ik in iks], axis=1))
            assert _same(joints, np.stack([ik.joints for ik in iks], axis=1))
            assert _same(det, np.asarray(ref_det).T)
            reached += int(valid.sum())
    assert reached > 100  # the comparison saw configurations within limits, not only NaNs


def test_few_point_location_and_answers_on_a_delta(wide_delta, monkeypatch):
    """Location by the table and the compiled IK equals `locate`; the task's answer is the
    vectorised path's, byte for byte (feasible, infeasible, outside the workspace), with each
    point's N-regions read from bits and, as for models with more N-regions than an int64 has
    bits, from the candidates' regions."""
    model = wide_delta
    tab = lookup.table(model)
    assert tab is not None
    warm(model)
    rng = np.random.default_rng(8)
    lo, hi = model.box
    cand = lo + (hi - lo) * rng.random((2000, 3))
    loc = locate(model, cand)
    pool = cand[(np.where(loc.aspect >= 0, model.region_of[np.maximum(loc.aspect, 0)], -1) == 0).any(axis=1)]
    feasible = 0
    for trial in range(40):
        k = int(rng.integers(1, 12))
        pts = pool[rng.integers(0, len(pool), k)] if trial % 2 else _edge_poses(ref.DELTA, rng, k)
        few, full = lookup.locate_few(model, pts, tab), locate(model, pts)
        for name in ("valid", "joints", "det_sign", "aspect", "certified"):
            assert _same(getattr(few, name), getattr(full, name)), name
        monkeypatch.setattr(few_kernels, "MASK_REGIONS", 62 if trial % 3 else 0)
        fast = orjson.dumps(p2p._point_to_point_few(model, tab, pts, None))
        assert fast == orjson.dumps(p2p._point_to_point(model, pts, None))
        feasible += fast.startswith(b'{"feasible":true')
    assert 5 <= feasible < 40
