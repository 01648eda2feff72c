"""Region geometry of a design: GeoJSON collections and features (slices of a 3-DOF design at
an orientation, or its xy projection), the PNG of the paper's figures, VTK exports."""

from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Query, Request
from fastapi.responses import Response

from region_engine import pose_axes

from ..formats.vtu import MEDIA_TYPE as VTU
from ..formats.vtu import region_mesh, vtu_bytes
from ..problems import ProblemError, responses
from ..registry.service import Body, Service
from .designs import Design, Mount

GEOJSON = "application/geo+json"
Kind = Literal["workspace", "n-connected", "t-connected", "obstacle"] | None
Bound = Literal["inner", "estimate", "outer"]
View = Literal["xy"] | None
BoundQ = Annotated[Bound, Query(description="geometry returned: certified inner bound, outer bound, or best estimate")]
KindQ = Annotated[Kind, Query(description="only this kind of region")]
PhiQ = Annotated[
    float | None,
    Query(ge=-1000.0, le=1000.0, allow_inf_nan=False,
          description="planar 3-DOF design only: the slice at this platform angle (rad; modulo 2 pi when periodic)"),
]  # fmt: skip
ZQ = Annotated[
    float | None,
    Query(ge=-1e6, le=1e6, allow_inf_nan=False, description="Delta only: the horizontal slice at this height z"),
]
ViewQ = Annotated[View, Query(description="3-DOF design only: xy = the union over orientations, or over heights z "
                              "for a Delta (the default view)")]

NOT_MODIFIED = {304: {"description": "not modified"}}
COLLECTION = {200: {"content": {GEOJSON: {}}, "description": "GeoJSON FeatureCollection (gzip if accepted; ETag, "
              "304 on If-None-Match)"}, **NOT_MODIFIED, **responses(404, 409, 422, 503)}  # fmt: skip
FEATURE = {200: {"content": {GEOJSON: {}}, "description": "GeoJSON Feature"}, **NOT_MODIFIED,
           **responses(404, 409, 422, 503)}  # fmt: skip
PNG = {200: {"content": {"image/png": {}}, "description": "workspace, N- and T-regions as a grid of panels"},
       **NOT_MODIFIED, **responses(404, 409, 422, 503)}  # fmt: skip
MESH = {200: {"content": {VTU: {}, "application/octet-stream": {}}, "description": "the region's certified inner "
        "cells as a VTK XML unstructured grid (open in ParaView): hexahedra over (x, y, phi) for a 3-DOF design "
        "(x, y, z for a Delta), "
        "quads over (x, y) for a planar one; cell field 'aspect' = k of aspect Tk"},
        **responses(404, 409, 422, 503)}  # fmt: skip


def _unknown(region_id: str) -> ProblemError:
    return ProblemError(404, f"no region {region_id!r} (ids: W, N1.., T1..)", "region_id", "unknown-region")


def orientation(service: Service, phi: float | None, projection: str | None, z: float | None = None) -> float | None:
    """The slice asked for: the third coordinate of a 3-DOF design's slice (phi of a planar one, z
    of a Delta), None for the projection. Each name only where the design has that coordinate."""
    mech = service.model.mechanism
    axes = pose_axes(mech)
    third = axes[2] if mech.dim == 3 else None
    for name, value in (("phi", phi), ("z", z)):
        if value is not None and name != third:
            poses = ", ".join(axes)
            raise ProblemError(422, f"only for a design with poses (x, y, {name}); this one's are ({poses})", name)
    if projection is not None and third is None:
        raise ProblemError(422, "only for a 3-DOF design (poses x, y, phi or x, y, z)", "projection")
    cut = phi if third == "phi" else z
    if cut is not None and projection is not None:
        raise ProblemError(422, f"give {third} (a slice) or projection=xy, not both", "projection")
    if cut is not None and not mech.periodic[2]:
        lo, hi = float(service.model.box[0][2]), float(service.model.box[1][2])
        if not lo <= cut <= hi:  # an empty slice would read as "nothing reachable there"
            what = "orientation limits" if third == "phi" else "pose box's z range"
            raise ProblemError(422, f"outside the design's {what} [{lo!r}, {hi!r}]", third or "phi")
    return cut


def _geojson(request: Request, body: Body, cache_control: str) -> Response:
    """The cached body: 304 when the client holds it, gzipped when the client accepts it."""
    headers = {"ETag": body.etag, "Cache-Control": cache_control, "Vary": "Accept-Encoding"}
    match = request.headers.get("if-none-match")
    if match and (match.strip() == "*" or body.etag in [t.strip().removeprefix("W/") for t in match.split(",")]):
        return Response(status_code=304, headers=headers)
    if "gzip" in request.headers.get("accept-encoding", ""):
        return Response(body.gz, media_type=GEOJSON, headers={**headers, "Content-Encoding": "gzip"})
    return Response(body.raw, media_type=GEOJSON, headers=headers)


def router(mount: Mount) -> APIRouter:
    router = APIRouter(prefix=mount.prefix, tags=["regions"], default_response_class=Response)
    On = Annotated[Design, Depends(mount.design)]

    @router.get("/regions", name=mount.name("regions"), responses=COLLECTION)
    def regions(
        request: Request, design: On, kind: KindQ = None, bound: BoundQ = "estimate", phi: PhiQ = None,
        projection: ViewQ = None, z: ZQ = None,
    ) -> Response:  # fmt: skip
        service = design.service
        body = service.geojson(kind, bound, phi=orientation(service, phi, projection, z))
        assert body is not None
        return _geojson(request, body, design.cache_control)

    # declared before /regions/{region_id}, which would otherwise take "T1.vtu" as an id
    @router.get("/regions/{region_id}.vtu", name=mount.name("region_vtu"), responses=MESH)
    def region_vtu(region_id: str, design: On) -> Response:
        try:
            mesh = region_mesh(design.service.model, region_id)
        except KeyError:
            raise _unknown(region_id) from None
        headers = {"Cache-Control": design.cache_control,
                   "Content-Disposition": f'attachment; filename="{region_id}.vtu"'}  # fmt: skip
        return Response(vtu_bytes(mesh), media_type=VTU, headers=headers)

    @router.get("/regions/{region_id}", name=mount.name("region"), responses=FEATURE)
    def region(
        request: Request, region_id: str, design: On, bound: BoundQ = "estimate", phi: PhiQ = None,
        projection: ViewQ = None, z: ZQ = None,
    ) -> Response:  # fmt: skip
        service = design.service
        body = service.geojson(None, bound, feature_id=region_id, phi=orientation(service, phi, projection, z))
        if body is None:
            raise _unknown(region_id)
        return _geojson(request, body, design.cache_control)

    @router.get("/regions.png", name=mount.name("regions_png"), responses=PNG)
    def regions_png(request: Request, design: On) -> Response:
        service = design.service
        data, tag = service.png(), service.png_etag
        headers = {"ETag": tag, "Cache-Control": design.cache_control}
        if request.headers.get("if-none-match", "").strip() == tag:
            return Response(status_code=304, headers=headers)
        return Response(data, media_type="image/png", headers=headers)

    return router
