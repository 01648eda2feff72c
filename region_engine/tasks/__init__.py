"""Tasks: point location, point-to-point and continuous feasibility, the curves a
continuous task follows and the expression parser of parametric curves.
"""

from .continuous import continuous
from .curves import make_curve
from .locate import Location, locate, region_of, resolution
from .point_to_point import point_to_point
from .warm import warm, warmed

__all__ = [
    "Location",
    "continuous",
    "locate",
    "make_curve",
    "point_to_point",
    "region_of",
    "resolution",
    "warm",
    "warmed",
]
