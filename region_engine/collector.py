"""The cyclic garbage collector paused while large structures without reference cycles are built
and used (a plan's points: a dict and five lists each), so that no collection traces them.

A collection is set off by the count of container objects allocated since the last one, less
those freed: objects made and freed within a pause cost no collection at all. A plan of 19,111
points built with the collector on set off ~130 young collections and a full one over the whole
heap (~100 ms of its ~225 ms); in the service, where the plan's points live until the answer is
written, a five-bar plan's 856 points still cost ~1 ms of deferred collection unless the pause
lasts until they are freed (app/routes/feasibility.py). Pauses are process-wide (the collector
has one switch): the collector comes back on when the last thread inside leaves, and a thread
coming in while pauses have overlapped for more than MAX_PAUSE runs a full collection first,
so that overlapping pauses under load cannot keep it off for long. One long pause still keeps it
off while it lasts: in the service, a request whose plan builds an aspect's graph first (seconds,
within the request's budget) runs with the collector off, cyclic garbage made meanwhile freed
after it (reference counting frees the rest at once).
"""

from __future__ import annotations

import gc
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

MAX_PAUSE = 1.0  # seconds the collector may stay off under overlapping pauses before a collection

_lock = threading.Lock()
_pausers = 0  # threads inside `paused` now
_resume = False  # whether the collector was on when the first of them came in
_since = 0.0  # when the collector went off


@contextmanager
def paused() -> Iterator[None]:
    """The collector off while the block runs, back on when the last thread inside leaves (unless
    it was off before); reference counting still frees everything meanwhile."""
    global _pausers, _resume, _since
    with _lock:
        if _pausers == 0:
            _resume, _since = gc.isenabled(), time.monotonic()
            gc.disable()
        overdue = _resume and time.monotonic() - _since > MAX_PAUSE
        if overdue:
            _since = time.monotonic()
        _pausers += 1
    if overdue:  # outside the lock: a finalizer the collection runs may itself pause
        gc.collect()
    try:
        yield
    finally:
        with _lock:
            _pausers -= 1
            if _pausers == 0 and _resume:
                gc.enable()
