"""The few-point path's warm-up: a model's lookup table built and the compiled kernels
loaded (from numba's disk cache: about 0.6 s in a fresh process; compiled once per checkout,
about 4 s). Until a model is warm its small tasks take the vectorised path, with the same
answers, so a server warms while it serves and no request waits for numba. Background
warm-ups run one at a time in one thread, and skip a model dropped before its turn (a
server that reloads evicted models must not start a thread per load).
"""

from __future__ import annotations

import logging
import queue
import threading
import weakref

import numpy as np

from ..regions.model import RegionModel
from .lookup import locate_lists, table
from .warmth import WARM as _WARM
from .warmth import Warmth as _Warmth
from .warmth import warmed

__all__ = ["warm", "warmed"]  # warmed: warmth.py's, where locate reads it
LOG = logging.getLogger(__name__)

_LOCK = threading.Lock()
_QUEUE: queue.SimpleQueue[tuple[weakref.ref[RegionModel], _Warmth]] = queue.SimpleQueue()
_worker: threading.Thread | None = None


def warm(model: RegionModel, background: bool = False) -> None:
    """Warm `model` now, or in the background thread; `background=False` returns when it is
    warm (by this call or an earlier one)."""
    global _worker
    with _LOCK:
        state = _WARM.get(model)
        mine = state is None
        if mine:
            state = _WARM[model] = _Warmth()
        if mine and background:
            _QUEUE.put((weakref.ref(model), state))
            if _worker is None or not _worker.is_alive():
                _worker = threading.Thread(target=_serve_queue, name="warm-small-tasks", daemon=True)
                _worker.start()
            return
    if mine:
        _warm(model, state)
    elif not background:
        state.done.wait()


def _serve_queue() -> None:
    while True:
        ref, state = _QUEUE.get()
        model = ref()
        if model is None:  # dropped before its turn
            state.done.set()
            continue
        _warm(model, state)
        del model


def _warm(model: RegionModel, state: _Warmth) -> None:
    from .few_kernels import few_task, shortest_path

    try:
        tab = table(model)  # None when too large: the vectorised path, with the compiled DP
        if tab is not None:  # every kernel of a few-point task, on the argument types of a request
            lo, hi = model.box
            loc = locate_lists(model, np.stack([lo + (hi - lo) * f for f in (0.5, 0.25)]), tab)
            few_task(loc.aspect_array, tab.region_of, len(model.regions), tab.distance)
        if len(model.aspects):
            dist = np.ascontiguousarray(model.distance, dtype=float)
            shortest_path(dist, np.zeros((2, len(model.modes)), dtype=np.int64))
        state.ok = True
    except Exception:  # the vectorised path still answers; say why the compiled one does not
        LOG.exception("warming the few-point path failed; small tasks take the vectorised path")
    finally:
        state.done.set()
