"""One design's build, run in a child process (`build_process.build_child`) and watched from a
thread of the registry's pool: its progress, its time budget, cancellation, and how it ended."""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..settings import Settings
from .build_process import build_child
from .entry import Entry

POLL_SECONDS = 0.5  # a build's thread wakes this often (cancel, budget): each wake contends for the GIL


def run_build(
    entry: Entry, cache: Path, settings: Settings, stopping: Callable[[], bool], started: Callable[[Any], None]
) -> tuple[str, Any]:
    """Build `entry` in a child process: ("done", figures), ("failed", reason) or ("cancelled",
    None). `started(process)` is told the child once it runs; `stopping()` asked at every wake.
    The default design's build has no cell limit and no time budget."""
    # This thread keeps the normal priority: at idle priority any busy process on the machine can
    # preempt it while it holds the GIL, and the event loop would wait for it. The child lowers
    # its own priority first thing.
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    max_cells = None if entry.default else settings.max_cells
    # a registered design's pictures are drawn with its model; the default design's on demand, so its
    # start-up (/ready) is not delayed by the drawing
    derived = not entry.default
    args = (entry.mech.describe(), entry.resolution, str(cache), max_cells, child, settings.build_priority, derived)
    proc = ctx.Process(target=build_child, args=args, daemon=True)
    proc.start()
    child.close()
    started(proc)
    deadline = time.monotonic() + (float("inf") if entry.default else settings.build_seconds)
    outcome: tuple[str, Any] | None = None
    try:
        while outcome is None:
            if entry.cancelled or stopping():
                outcome = ("cancelled", None)
            elif time.monotonic() > deadline:
                outcome = ("failed", f"build took more than {settings.build_seconds:g} s (FEASIBILITY_BUILD_SECONDS)")
            elif parent.poll(POLL_SECONDS):
                try:
                    kind, value, *phase = parent.recv()
                except EOFError:
                    proc.join(timeout=1)  # its exit code (a kill: -9), not None before it is reaped
                    outcome = ("failed", f"build process exited ({proc.exitcode})")
                    continue
                if kind == "progress":
                    entry.progress = max(entry.progress, float(value))
                    entry.phase = phase[0] if phase else entry.phase
                else:
                    outcome = (kind, value)
            elif not proc.is_alive() and not parent.poll():
                outcome = ("failed", f"build process exited ({proc.exitcode})")
    finally:
        if proc.is_alive():
            proc.terminate()
        proc.join(timeout=5)
        parent.close()
    return outcome
