"""The pictures a model carries (`RegionModel.geometry`), by dimension: the planar shapes in the
plane (geometry.py), the xy projection for (x, y, phi) designs (geometry3.py)."""

from __future__ import annotations

from .geometry import RegionGeometry, compute_geometry
from .geometry3 import projection_geometry
from .model import RegionModel


def model_geometry(model: RegionModel) -> RegionGeometry:
    return projection_geometry(model) if model.mechanism.dim == 3 else compute_geometry(model)
