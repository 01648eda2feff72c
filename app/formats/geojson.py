"""Region geometry as GeoJSON (RFC 7946): exterior rings counter-clockwise, holes clockwise.

Coordinates are the design's workspace units, not longitude/latitude (RFC 7946 section 4,
prior arrangement).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon, mapping
from shapely.geometry.polygon import orient

from region_engine import RegionModel, mode_name, pose_axes, slice_geometry

KINDS = ("workspace", "n-connected", "t-connected", "obstacle")
# Part of every GeoJSON entity tag: bump it whenever the features a model gives change (properties,
# rounding, orientation), so a client revalidating an older server's body is sent the new one.
GEOJSON_VERSION = 1


DIGITS = 9  # coordinates rounded to 1e-9 workspace units (cells are over 1e-3 wide)


def _oriented(geom: Any) -> Any:
    if isinstance(geom, Polygon):
        return orient(geom, 1.0)
    if isinstance(geom, MultiPolygon):
        return MultiPolygon([orient(p, 1.0) for p in geom.geoms])
    polys = [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon | MultiPolygon)]
    return _oriented(shapely.union_all(polys)) if polys else Polygon()


def _sign(s: int) -> str:
    return "+" if s > 0 else "-"


def features(model: RegionModel, kind: str | None, bound: str, phi: float | None = None) -> list[dict[str, Any]]:
    """The regions' features; for a 3-DOF design the slice at orientation `phi`, or (phi None)
    the projection on (x, y), each with the region's own volumes (units^2 x rad)."""
    three = model.mechanism.dim == 3
    geom = model.geometry if phi is None else slice_geometry(model, phi)
    vols = model.volumes if three else None
    cut = {"view": "slice", pose_axes(model.mechanism)[-1]: phi}  # phi: the slice's third coordinate (phi or z)
    view = ({"view": "projection"} if phi is None else cut) if three else {}
    out = []

    def volumes(fid: str) -> dict[str, float]:
        if vols is None:
            return {}
        if fid == "W":
            v = vols["workspace"]
        elif fid.startswith("N"):
            v = vols["regions"][next(i for i, r in enumerate(model.regions) if r.id == fid)]
        else:
            v = vols["aspects"][model.aspect_index(fid)]
        return {"volume": v["estimate"], "volume_inner": v["inner"], "volume_outer": v["outer"]}

    def add(fid: str, shape: Any, props: dict[str, Any]) -> None:
        areas = shape.areas
        out.append(
            {
                "type": "Feature",
                "id": fid,
                "geometry": mapping(_oriented(shapely.transform(shape.get(bound), lambda c: np.round(c, DIGITS)))),
                "properties": {
                    **props,
                    "area": areas["estimate"],
                    "area_inner": areas["inner"],
                    "area_outer": areas["outer"],
                    "bound": bound,
                    **view,
                    **volumes(fid),
                },
            }
        )

    if kind in (None, "workspace"):
        add("W", geom.workspace, {"kind": "workspace"})
    if kind in (None, "n-connected"):
        for r, shape in zip(model.regions, geom.regions, strict=True):
            aspects = [model.aspects[i].id for i in r.aspects]
            add(r.id, shape, {"kind": "n-connected", "det_a_sign": _sign(r.sign), "aspects": aspects})
    if kind in (None, "t-connected"):
        for a, shape in zip(model.aspects, geom.aspects, strict=True):
            props = {
                "kind": "t-connected",
                "det_a_sign": _sign(a.sign),
                "working_mode": mode_name(a.mode),
                "region": a.region,
            }
            add(a.id, shape, props)
    if kind in (None, "obstacle"):
        out += obstacle_features(model)
    return out


def obstacle_features(model: RegionModel) -> list[dict[str, Any]]:
    """The design's obstacles (ids O1..): circles as 256-gons with their centre and radius."""
    free = getattr(model.mechanism, "free_constraints", None)
    if free is None:
        return []
    out = []
    for i, (spec, shape) in enumerate(zip(free.describe().get("obstacles", []), free.obstacle_shapes(), strict=True)):
        geometry = mapping(_oriented(shapely.transform(shape, lambda c: np.round(c, DIGITS))))
        props = {"kind": "obstacle", "index": i, "shape": spec["type"], "area": float(shape.area)}
        if spec["type"] == "circle":
            props.update(center=spec["center"], radius=spec["radius"])
        out.append({"type": "Feature", "id": f"O{i + 1}", "geometry": geometry, "properties": props})
    return out
