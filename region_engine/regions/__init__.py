"""Regions: aspects (components of inside cells), transitions across serial
singularities, local refinement, the aspect graph, R_j and N-regions, the immutable
`RegionModel`, and its planar geometry.
"""

from .build import DEFAULT_DEPTH, build_model
from .model import NRegion, RegionModel

__all__ = ["DEFAULT_DEPTH", "NRegion", "RegionModel", "build_model"]
