"""Field types and checks shared by the design schemas of every mechanism (finite numbers,
lengths, actuated-joint limits)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated

from pydantic import Field

from .intervals import FULL_TURN_TOL

MAX_LIMIT = 1000.0  # rad: joint limits beyond this are refused (an angle that large is a units error)
# design lengths and coordinates beyond this are refused: the workspace box stays within the
# queries' coordinate bound (1e6) and its squares far from overflow
MAX_LENGTH = 1e5

Finite = Annotated[float, Field(allow_inf_nan=False)]
Coordinate = Annotated[float, Field(ge=-MAX_LENGTH, le=MAX_LENGTH, allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, le=MAX_LENGTH, allow_inf_nan=False)]


def check_joint_limits(limits: Sequence[Sequence[float]]) -> None:
    """Each leg's angle limits [lo, hi]: not empty, at most a full turn (2 pi wide, within
    FULL_TURN_TOL, is a full-turn joint), within +-MAX_LIMIT (padding stays meaningful)."""
    for j, (lo, hi) in enumerate(limits):
        if not lo < hi:
            raise ValueError(f"leg {j + 1}: empty limits, lower {lo} is not below upper {hi}")
        if hi - lo > 2 * math.pi + FULL_TURN_TOL:
            raise ValueError(f"leg {j + 1}: limits span more than a full turn")
        if max(abs(lo), abs(hi)) > MAX_LIMIT:
            raise ValueError(f"leg {j + 1}: limits must lie within [-{MAX_LIMIT:g}, {MAX_LIMIT:g}] rad")
