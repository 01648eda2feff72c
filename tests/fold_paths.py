"""Paths through a folded 3-RRR leg, with tests/reference3.py's kinematics only (no engine code):
hold leg i's joint (its elbow E_i fixed) and turn B_i about E_i; check the other legs and det A."""

from __future__ import annotations

import numpy as np
import reference3 as ref


def elbow(design: dict, leg: int, theta: float) -> np.ndarray:
    return np.asarray(design["bases"][leg]) + design["proximal"][leg] * np.array([np.cos(theta), np.sin(theta)])


def fold_path(design: dict, pose: np.ndarray, leg: int, theta: float, taus: np.ndarray) -> np.ndarray:
    """Poses with leg `leg` held at theta and B_leg turned by tau about its elbow from `pose`
    (the platform translated, phi fixed)."""
    e = elbow(design, leg, theta)
    w = ref.platform_points(design, pose[None])[0, leg] - e
    assert abs(np.hypot(*w) - design["distal"][leg]) < 1e-9
    ang = np.arctan2(w[1], w[0]) + taus
    moved = np.hypot(*w) * np.stack([np.cos(ang), np.sin(ang)], axis=1) - w
    return np.concatenate([pose[:2] + moved, np.full((len(taus), 1), pose[2])], axis=1)


def held_leg_ok(design: dict, poses: np.ndarray, leg: int, theta: float, mode: str, sign: int) -> np.ndarray:
    """Leg `leg` held at theta reaches each pose (|B - E| = b), the other legs reach in `mode`
    within limits, and det A (unit rows, leg's row from its held elbow) has strict sign `sign`."""
    poses = np.asarray(poses, float).reshape(-1, 3)
    ik = ref.inverse_kinematics(design, poses, mode)
    others = [i for i in range(3) if i != leg]
    ok = ik["reach"][:, others].all(axis=1) & ik["in_limits"][:, others].all(axis=1)
    u = ik["u"].copy()
    u[:, leg] = ik["platform"][:, leg] - elbow(design, leg, theta)
    ok &= np.abs(np.linalg.norm(u[:, leg], axis=-1) - design["distal"][leg]) < 1e-9
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    det = ref._det_rows(ik["platform"], poses[:, :2], u)
    return ok & (np.sign(det) == sign) & (np.abs(det) > 1e-9)
