"""The plan's points built from its columns (tasks/plan_points.py) with the collector paused
(region_engine/collector.py): restored after, in one thread or several, and collected when
pauses overlap too long; every dict holds its row's values."""

from __future__ import annotations

import gc
import threading

import numpy as np

from region_engine.collector import paused
from region_engine.tasks.plan_points import point_dicts


def test_paused_restores_the_collector() -> None:
    was = gc.isenabled()
    try:
        gc.enable()
        with paused():
            assert not gc.isenabled()
        assert gc.isenabled()
        gc.disable()  # off before: stays off
        with paused():
            assert not gc.isenabled()
        assert not gc.isenabled()
    finally:
        (gc.enable if was else gc.disable)()


def test_paused_in_two_threads_is_on_only_after_both() -> None:
    was = gc.isenabled()
    gc.enable()
    inside, leave = threading.Event(), threading.Event()
    seen: list[bool] = []

    def other() -> None:
        with paused():
            inside.set()
            leave.wait(5)
        seen.append(gc.isenabled())

    try:
        t = threading.Thread(target=other)
        with paused():
            t.start()
            inside.wait(5)
        assert not gc.isenabled()  # the other thread is still inside
        leave.set()
        t.join(5)
        assert seen == [True] and gc.isenabled()
    finally:
        (gc.enable if was else gc.disable)()


def test_overlapping_pauses_collect_past_max_pause(monkeypatch) -> None:
    """A thread coming in while the collector has been off for more than MAX_PAUSE runs a full
    collection (a cycle made meanwhile is freed) before it goes on."""
    from region_engine import collector

    was = gc.isenabled()
    gc.enable()
    monkeypatch.setattr(collector, "MAX_PAUSE", 0.0)
    try:
        with paused():
            cycle: list = []
            cycle.append(cycle)
            before = gc.get_stats()[2]["collections"]
            del cycle
            with paused():  # the second one in: the pause has lasted more than MAX_PAUSE
                assert gc.get_stats()[2]["collections"] == before + 1 and not gc.isenabled()
        assert gc.isenabled()
    finally:
        (gc.enable if was else gc.disable)()


def test_point_dicts_hold_their_rows() -> None:
    rng = np.random.default_rng(3)
    n = 50
    cols = [rng.normal(size=n), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
            rng.normal(size=(n, 3))]  # fmt: skip
    modes = [("+-", "--")[i % 2] for i in range(n)]
    signs = [("+", "-")[i % 3 == 0] for i in range(n)]
    task = np.where(rng.random(n) < 0.2, rng.integers(0, 5, n), -1)
    got = point_dicts(*cols, modes, signs, task)
    assert len(got) == n
    for i, p in enumerate(got):
        assert p["time_from_start"] == cols[0][i] and type(p["time_from_start"]) is float
        for key, col in zip(("pose", "positions", "velocities", "accelerations"), cols[1:], strict=True):
            assert p[key] == [float(x) for x in col[i]] and type(p[key]) is list
        assert (p["working_mode"], p["det_a_sign"]) == (modes[i], signs[i])
        assert p["task_point"] == (None if task[i] < 0 else int(task[i]))
        assert type(p["task_point"]) in (int, type(None))
