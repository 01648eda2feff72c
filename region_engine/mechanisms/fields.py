"""Field types and checks shared by the design schemas of every mechanism (finite numbers,
lengths, actuated-joint limits, obstacles)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any, Literal

import shapely
from pydantic import BaseModel, ConfigDict, Field, field_validator

from .constraints import distance_to, obstacle_from_field
from .intervals import FULL_TURN_TOL

MAX_LIMIT = 1000.0  # rad: joint limits beyond this are refused (an angle that large is a units error)
# design lengths and coordinates beyond this are refused: the workspace box stays within the
# queries' coordinate bound (1e6) and its squares far from overflow
MAX_LENGTH = 1e5

Finite = Annotated[float, Field(allow_inf_nan=False)]
Coordinate = Annotated[float, Field(ge=-MAX_LENGTH, le=MAX_LENGTH, allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, le=MAX_LENGTH, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, le=MAX_LENGTH, allow_inf_nan=False)]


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


class CircleObstacle(BaseModel):
    model_config = ConfigDict(extra="forbid")
    type: Literal["circle"]
    center: tuple[Coordinate, Coordinate]
    radius: NonNegative


class PolygonObstacle(BaseModel):
    """A simple polygon (either orientation), at least 3 points, no self-intersection."""

    model_config = ConfigDict(extra="forbid")
    type: Literal["polygon"]
    points: list[tuple[Coordinate, Coordinate]]

    @field_validator("points")
    @classmethod
    def _simple(cls, v: list[tuple[float, float]]) -> list[tuple[float, float]]:
        if len(v) < 3:
            raise ValueError(f"a polygon needs at least 3 points, got {len(v)}")
        ring = shapely.LinearRing(v)
        if not ring.is_simple or not shapely.Polygon(v).is_valid or shapely.Polygon(v).area <= 0:
            raise ValueError("the polygon is not simple (its edges cross or it has no area)")
        return v


ObstacleField = Annotated[CircleObstacle | PolygonObstacle, Field(discriminator="type")]


def check_obstacles(obstacles: list[Any], bases: Any, radius: float | None) -> list[Any]:
    """Obstacles clear of every base by more than the link radius: a link always holds its base,
    so an obstacle covering one leaves no free configuration (ValueError naming it)."""
    for i, o in enumerate(obstacles):
        obstacle = obstacle_from_field(o.model_dump())
        for j, b in enumerate(bases or ()):
            if distance_to(obstacle, b) <= (radius or 0.0):
                raise ValueError(f"obstacle {i} covers the base of leg {j + 1} at {list(b)}")
    return obstacles
