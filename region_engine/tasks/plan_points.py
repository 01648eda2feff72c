"""The plan's points: from its columns (numpy arrays) to the answer's list of dicts, built with
the garbage collector paused (region_engine.collector: a 19,111-point plan is ~115,000 small
containers, and their collections cost ~100 ms of its ~225 ms; none of them can be in a cycle).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..collector import paused


def point_dicts(
    times: np.ndarray,
    pose: np.ndarray,
    joints: np.ndarray,
    vel: np.ndarray,
    acc: np.ndarray,
    modes: Sequence[str],
    signs: Sequence[str],
    task: np.ndarray,
) -> list[dict[str, Any]]:
    """One dict per point (`modes[i]`, `signs[i]`: point i's working mode and det A sign names;
    `task[i]` its task point, -1 for none), with the collector paused."""
    with paused():
        return [
            {
                "time_from_start": t,
                "pose": x,
                "positions": y,
                "velocities": v,
                "accelerations": a,
                "working_mode": m,
                "det_a_sign": g,
                "task_point": None if k < 0 else k,
            }
            for t, x, y, v, a, m, g, k in zip(
                times.tolist(), pose.tolist(), joints.tolist(), vel.tolist(), acc.tolist(), modes, signs, task.tolist(),
                strict=True,
            )
        ]
