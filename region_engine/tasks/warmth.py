"""Which models are warm (warm.py: lookup table built, compiled kernels loaded): read by every path
that may call a compiled kernel (locate's IK, the few-point path), so that no request waits for
numba. A leaf of the tasks layer: locate reads it, warm.py (above lookup and locate) writes it.
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass, field

from ..regions.model import RegionModel


@dataclass
class Warmth:
    done: threading.Event = field(default_factory=threading.Event)
    ok: bool = False


WARM: weakref.WeakKeyDictionary[RegionModel, Warmth] = weakref.WeakKeyDictionary()


def warmed(model: RegionModel) -> bool:
    """Whether `model`'s compiled paths are loaded (small tasks and locate's IK take them)."""
    state = WARM.get(model)
    return state is not None and state.ok
