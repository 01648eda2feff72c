"""The 3-RPR's compiled IK (mechanisms/three_rpr_small.py) is `ThreeRPR.all_modes` bit for bit,
on random poses and on the poses where rounding decides: a leg on its limits or its base (rho =
0), the orientation on its limits, cell corners; and with free constraints it steps aside."""

from __future__ import annotations

import numpy as np
from reference3 import DESIGNS3

from region_engine import design_from_dict

LIMITED = {**DESIGNS3["innocenti"], "orientation_limits": [-1.0, 1.2]}


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)


def _edge_poses(mech, rng: np.random.Generator, k: int) -> np.ndarray:
    """Poses with leg j's length exactly on a limit (or 0: B_j on A_j), phi on an orientation limit
    or the seam, on corners of 2^n grids over the box."""
    lo, hi = mech.workspace_box()
    out = []
    for _ in range(k):
        kind, j = int(rng.integers(4)), int(rng.integers(3))
        phi = rng.uniform(lo[2], hi[2])
        if kind < 3:
            length = [*mech.joint_limits[j], 0.0][kind]
            t = rng.uniform(-np.pi, np.pi)
            b = mech.bases[j] + length * np.array([np.cos(t), np.sin(t)])  # B_j
            c, s = np.cos(phi), np.sin(phi)
            cx, cy = mech.platform[j]
            r = np.array([c * cx - s * cy, s * cx + c * cy])
            out.append([*(b - r), phi])
        else:
            n = 2 ** int(rng.integers(1, 9))
            out.append(lo + (hi - lo) * rng.integers(0, n + 1, 3) / n)
        if rng.random() < 0.3:
            out[-1][2] = [lo[2], hi[2], np.pi, -np.pi, 1.2, -1.0][int(rng.integers(6))]
    return np.array(out, dtype=float)


def test_compiled_all_modes_is_all_modes_bit_for_bit() -> None:
    rng = np.random.default_rng(11)
    for design in (DESIGNS3["innocenti"], LIMITED):
        mech = design_from_dict(design)
        lo, hi = mech.workspace_box()
        edges = _edge_poses(mech, rng, 3000)
        for poses in (lo + (hi - lo) * rng.random((5000, 3)), edges, np.zeros((0, 3)), 0.5 * (lo + hi)[None]):
            valid, joints, det = mech.all_modes_small(poses)
            iks, dets = mech.all_modes(poses)
            assert _same(valid, iks[0].valid[:, None]) and _same(joints, iks[0].joints[:, None])
            assert _same(det, dets.T)
            if len(poses) > 100:  # both answers met, and (on the edges) legs on their bases
                assert valid.any() and (~valid).any()
        assert np.isnan(mech.all_modes_small(edges)[1]).any()


def test_with_free_constraints_the_compiled_ik_steps_aside() -> None:
    mech = design_from_dict({**DESIGNS3["innocenti"], "link_collisions": True})
    assert mech.all_modes_small(np.zeros((3, 3))) is None
