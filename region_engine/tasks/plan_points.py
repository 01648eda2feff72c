"""The plan's points: from its columns (numpy arrays) to the answer's list of dicts.

A plan of 19,111 points (the 3-RPR's workspace-wide 5-point task) is ~115,000 small containers, a
dict and five lists per point. Built with the garbage collector on, they set off ~130 young
collections and a full one over the whole heap, the model's objects with it: ~100 ms of that
plan's ~225 ms of CPU (python benchmarks/plan.py --only 3-RPR). None of them can be part of a
reference cycle (lists of floats, strings, ints), so no collection could free anything among
them: the collector is paused while they are built (`paused`), and the objects allocated
meanwhile are examined by the first collection after it, once.
"""

from __future__ import annotations

import gc
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np

_lock = threading.Lock()
_pausers = 0  # threads inside `paused` now
_resume = False  # whether the collector was on when the first of them came in


@contextmanager
def paused() -> Iterator[None]:
    """The cyclic garbage collector off while the block runs (in any thread: it is process-wide),
    back on when the last thread inside leaves, unless it was off before (reference counting still
    frees everything meanwhile)."""
    global _pausers, _resume
    with _lock:
        if _pausers == 0:
            _resume = gc.isenabled()
            gc.disable()
        _pausers += 1
    try:
        yield
    finally:
        with _lock:
            _pausers -= 1
            if _pausers == 0 and _resume:
                gc.enable()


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
