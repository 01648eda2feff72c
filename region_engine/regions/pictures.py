"""The pictures a model carries (`RegionModel.geometry`), by dimension: the planar shapes in the
plane (geometry.py), the xy projection for (x, y, phi) designs (geometry3.py); and the
orientations a picture of a 3-DOF model slices it at."""

from __future__ import annotations

from collections.abc import Callable

from .geometry import RegionGeometry, compute_geometry
from .geometry3 import projection_geometry, slice_geometry
from .model import RegionModel

SLICES = 4  # orientations drawn beside the projection


def model_geometry(model: RegionModel, progress: Callable[[float], None] | None = None) -> RegionGeometry:
    """The model's shapes; `progress(fraction)` while the planar ones are built (the projection
    of a 3-DOF model takes a fraction of a second: reported at its end only)."""
    if model.mechanism.dim == 3:
        out = projection_geometry(model)
        if progress is not None:
            progress(1.0)
        return out
    return compute_geometry(model, progress)


def slice_orientations(model: RegionModel, count: int = SLICES) -> tuple[float, ...]:
    """`count` orientations spread evenly over the phi range of a 3-DOF model (none for a planar
    one): over a full turn from its start (-pi, -pi/2, 0, pi/2 for four), over a limited range the
    centres of `count` equal parts (so no slice lies on a limit, where the regions thin out)."""
    if model.mechanism.dim != 3:
        return ()
    lo, hi = float(model.box[0][2]), float(model.box[1][2])
    offset = 0.0 if model.trees[0].periodic[2] else 0.5
    return tuple(lo + (k + offset) * (hi - lo) / count for k in range(count))


def model_slices(model: RegionModel, count: int = SLICES) -> list[tuple[float, RegionGeometry]]:
    """(phi, the regions cut at phi) at `slice_orientations`."""
    return [(phi, slice_geometry(model, phi)) for phi in slice_orientations(model, count)]


__all__ = ["SLICES", "model_geometry", "model_slices", "slice_orientations"]
