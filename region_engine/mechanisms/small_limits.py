"""`intervals.joint_in_limits` for one joint value, compiled: the limit logic the few-point IK
kernels share (five_bar_small.py, delta_small.py), so that their joints are the vectorised
path's bit for bit (Python's float % is numpy's np.mod: fmod, then the divisor's sign).
"""

from __future__ import annotations

import math

from ..compiled import kernel
from .intervals import LIMIT_TOL, TWO_PI


@kernel
def in_limits(raw: float, lo: float, hi: float, full: bool) -> tuple[float, bool]:
    """(representative, within limits) of a joint value `raw` against [lo, hi] (`full`: a full turn)."""
    if full:  # intervals.wrap_into, within iff finite
        off = (raw - lo) % TWO_PI
        return lo + (0.0 if off >= TWO_PI else off), math.isfinite(raw)
    off = (raw - lo + LIMIT_TOL) % TWO_PI - LIMIT_TOL
    off = -LIMIT_TOL if off >= TWO_PI - LIMIT_TOL else off
    return lo + off, off <= (hi - lo) + LIMIT_TOL
