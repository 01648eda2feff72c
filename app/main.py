"""The FastAPI app: `uvicorn app.main:app` serves the design named by FEASIBILITY_MANIPULATOR
(default: the paper's five-bar). The lifespan loads a cached region model before the first
request; a model not in the cache is built in a child process while the server already answers
(/ready 503 with the build's progress until it is loaded; FEASIBILITY_WAIT_FOR_MODEL=1, or no
cache directory, builds it before serving). Routes only validate, call the engine, and map its
errors to HTTP.
"""

from __future__ import annotations

import gc
import hmac
import json
from contextlib import asynccontextmanager
from functools import partial
from pathlib import Path as FilePath
from typing import Any, Literal

import orjson
from fastapi import Body, FastAPI, Path, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, Response
from fastapi.staticfiles import StaticFiles

from region_engine import mode_name
from region_engine.mechanisms.five_bar import PAPER_DESIGN
from region_engine.mechanisms.mechanism import angular_joints
from region_engine.tasks.continuous import continuous
from region_engine.tasks.curves import make_curve
from region_engine.tasks.point_to_point import point_to_point

from . import metrics, problems
from .bodies import body_schema, declare_bodies, parse_body
from .fast_lane import FastLane
from .guard import BodyGuard
from .metrics import MetricsMiddleware
from .poses import check_curve, check_poses
from .problems import ProblemError
from .registry import Registry
from .schemas import (
    ContinuousRequest,
    ContinuousResponse,
    DesignList,
    DesignStatus,
    Health,
    NotReady,
    PointToPointRequest,
    PointToPointResponse,
    Ready,
)
from .service import Body as CachedBody
from .service import Service, cache_writable, default_mechanism
from .settings import Settings, load_settings
from .vtu import MEDIA_TYPE as VTU
from .vtu import region_mesh, vtu_bytes

GEOJSON = "application/geo+json"
STATIC = FilePath(__file__).parent / "static"
INLINE_POINTS = 64
VERSION = "0.1.0"
Kind = Literal["workspace", "n-connected", "t-connected", "obstacle"] | None
Bound = Literal["inner", "estimate", "outer"]
Phi = float | None
View = Literal["xy"] | None


def _errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    from .schemas import Problem

    text = {401: "missing or wrong Bearer key (FEASIBILITY_API_KEY)", 404: "unknown id",
            409: "the design is still building, failed, or is the default one", 413: "more points than the limit, "
            "or a body too large", 415: "body is not JSON", 422: "invalid request",
            429: "build queue full (Retry-After)", 503: "model not loaded yet"}  # fmt: skip
    return {c: {"model": Problem, "description": text[c], "content": {problems.PROBLEM: {}}} for c in codes}


COORDINATES = "workspace units of the design, not longitude/latitude (RFC 7946 prior arrangement)"


STARTING_RETRY = "2"  # seconds: Retry-After while the default model is being built at start-up


def _service(request: Request) -> Service:
    service = getattr(request.app.state, "service", None)
    if service is None:
        state = _starting(request)
        if state is None:
            raise ProblemError(503, "the region model is not loaded yet", headers={"Retry-After": STARTING_RETRY})
        detail, kind, headers, _ = state
        raise ProblemError(503, detail, None, kind, headers)
    return service


def _starting(request: Request) -> tuple[str, str, dict[str, str] | None, dict[str, Any]] | None:
    """While the default design's model is being built at start-up: (detail, problem kind,
    headers, extra problem members: state, progress, phase)."""
    registry = getattr(request.app.state, "registry", None)
    if registry is None:
        return None
    entry = registry.default
    extra = {"state": entry.status, "progress": round(entry.progress, 4), "phase": entry.phase}
    if entry.status == "failed":
        return f"the default design's model failed to build: {entry.reason}", "build-failed", None, extra
    phase = f", {entry.phase}" if entry.phase else ""
    detail = f"the default design's model is {entry.status} ({entry.progress:.0%}{phase}); retry after a few seconds"
    return detail, "building", {"Retry-After": STARTING_RETRY}, extra


def _registry(request: Request) -> Registry:
    registry = getattr(request.app.state, "registry", None)
    if registry is None:
        raise ProblemError(503, "the design registry is not started yet", headers={"Retry-After": "1"})
    return registry


def _design(request: Request, manipulator_id: str) -> Service:
    """The service of a registered design (the default one too, by its id)."""
    registry = _registry(request)
    if manipulator_id == registry.default_id:
        return _service(request)
    return registry.service(manipulator_id)


def _authorised(request: Request, key: str | None) -> None:
    """POST and DELETE /manipulators need `Authorization: Bearer <key>` when a key is set."""
    if key is None:
        return
    scheme, _, given = request.headers.get("authorization", "").partition(" ")
    if scheme.lower() != "bearer" or not hmac.compare_digest(given.strip().encode(), key.encode()):
        raise ProblemError(401, "send Authorization: Bearer <FEASIBILITY_API_KEY>", "Authorization",
                           "unauthorized", headers={"WWW-Authenticate": "Bearer"})  # fmt: skip


def _geojson(request: Request, body: CachedBody, cache_control: str) -> Response:
    """The cached body: 304 when the client holds it, gzipped when the client accepts it."""
    headers = {"ETag": body.etag, "Cache-Control": cache_control, "Vary": "Accept-Encoding"}
    match = request.headers.get("if-none-match")
    if match and (match.strip() == "*" or body.etag in [t.strip().removeprefix("W/") for t in match.split(",")]):
        return Response(status_code=304, headers=headers)
    if "gzip" in request.headers.get("accept-encoding", ""):
        return Response(body.gz, media_type=GEOJSON, headers={**headers, "Content-Encoding": "gzip"})
    return Response(body.raw, media_type=GEOJSON, headers=headers)


def freeze_startup_objects() -> None:
    """Leave the objects that live as long as the server (imported code, the default model) out of
    the garbage collector's full collections: with them a full collection takes 60-180 ms on this
    machine (about 100,000 objects, mostly modules and functions), and under load one comes every
    few tens of seconds, stalling every request in flight. Called once, before serving (the model
    of a start-up build that ends later is left to the collector: a handful of objects). Frozen
    objects are still freed by reference counting (a model holds no reference cycle), objects
    created later are collected as before; shutdown unfreezes them."""
    gc.collect()
    gc.freeze()


def _json(data: Any, status: int = 200, headers: dict[str, str] | None = None) -> Response:
    return Response(json.dumps(data, separators=(",", ":")), status, headers, media_type="application/json")


def create_app(settings: Settings | None = None) -> BodyGuard:
    """The FastAPI app (as `.app`) behind the body guard."""
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        service = getattr(app.state, "service", None)  # set: loaded before the fork (app/prefork.py)
        if service is None and not settings.wait_for_model:
            service = await run_in_threadpool(Service.cached, settings)  # in the cache: loaded before serving
        if service is None and (settings.wait_for_model or not cache_writable(settings.cache_dir)):
            service = await run_in_threadpool(Service.start, settings)  # built here, before serving
        app.state.service = service
        if service is not None:
            service.warm_soon()

        def loaded(built: Service) -> None:  # the start-up build's model, once the child has saved it
            built.warm_soon()
            app.state.service = built  # not frozen: a collection now would stall the requests in flight

        mech = default_mechanism(settings) if service is None else None
        app.state.registry = Registry(settings, service, mech, mech and settings.depth(mech), on_ready=loaded)
        freeze_startup_objects()
        yield
        app.state.registry.close()
        gc.unfreeze()

    app = FastAPI(
        title="Trajectory feasibility of parallel manipulators",
        version=VERSION,
        description="N- and T-connected regions (Chablat & Wenger 1999): is a point-to-point task or a "
        "continuous path feasible, with which joint configurations, and which branch changes? "
        "The routes without /manipulators/{id} serve the default design (FEASIBILITY_MANIPULATOR); "
        "POST /manipulators registers more.",
        lifespan=lifespan,
    )
    app.state.settings = settings
    problems.install(app)
    max_points = settings.max_points
    mid = Path(description="design id (GET /manipulators lists them)", pattern="^[0-9a-f]{16}$")

    @app.get("/health", response_model=Health, tags=["service"])
    async def health() -> dict[str, str]:
        return {"status": "ok"}

    @app.get(
        "/ready",
        response_model=Ready,
        responses={503: {"model": NotReady, "description": "the model is not loaded yet: building at start-up "
                         "(state, progress 0..1, phase; Retry-After), or its build failed", "content":
                         {problems.PROBLEM: {}}}},
        tags=["service"],
    )  # fmt: skip
    def ready(request: Request) -> Any:
        service = getattr(request.app.state, "service", None)
        if service is not None:
            return service.ready()
        state = _starting(request)
        if state is None:
            return problems.problem(503, "the region model is not loaded yet", headers={"Retry-After": STARTING_RETRY})
        detail, kind, headers, extra = state
        return problems.problem(503, detail, None, kind, headers, **extra)

    @app.get(
        "/metrics",
        tags=["service"],
        response_class=Response,
        responses={200: {"content": {"text/plain": {}}, "description": "Prometheus text format"}},
    )
    def metrics_route() -> Response:
        data, media = metrics.exposition()
        return Response(data, media_type=media)

    def describe(service: Service) -> dict[str, Any]:
        mech = service.model.mechanism
        lo, hi = service.model.box
        return {
            "design": mech.describe(),
            "joints": [
                {"name": n, "limits": lim.tolist(), "unit": "rad" if angular else "length (the design's unit)"}
                for n, lim, angular in zip(mech.joint_names, mech.joint_limits, angular_joints(mech), strict=True)
            ],
            "working_modes": [mode_name(m) for m in service.model.modes],
            "pose": {"dim": mech.dim, "axes": ["x", "y", "phi"][: mech.dim], "periodic": list(mech.periodic)},
            "workspace_box": [lo.tolist(), hi.tolist()],
            "resolution": {
                "depth": service.model.depth,
                "smallest_cell": ((hi - lo) / 2**service.model.depth).tolist(),
            },
            "sign_conventions": {**mech.sign_conventions, "coordinates": COORDINATES},
            "home": service.home,
            "limits": {"max_points": max_points},
        }

    @app.get("/manipulator", tags=["service"], responses=_errors(503))
    def manipulator(request: Request) -> dict[str, Any]:
        return describe(_service(request))

    @app.get("/manipulators/{manipulator_id}/manipulator", tags=["manipulators"], responses=_errors(404, 409, 422, 503))
    def design_manipulator(request: Request, manipulator_id: str = mid) -> dict[str, Any]:
        """As GET /manipulator, for a registered design (the viewer switches to it)."""
        return describe(_design(request, manipulator_id))

    # ------------------------------------------------------------------ designs as resources
    @app.post(
        "/manipulators",
        response_model=DesignStatus,
        status_code=202,
        responses={
            200: {"model": DesignStatus, "description": "already registered and ready"},
            **_errors(401, 413, 415, 422, 429, 503),
        },
        tags=["manipulators"],
    )
    def register(
        request: Request,
        design: dict[str, Any] = Body(  # noqa: B008
            description="a design file's JSON (as for FEASIBILITY_MANIPULATOR), with an optional integer "
            "'resolution' (tree depth; default FEASIBILITY_RESOLUTION)",
            examples=[{**PAPER_DESIGN, "resolution": 9}],
        ),
    ) -> Response:
        _authorised(request, settings.api_key)
        entry, _created = _registry(request).register(design)
        ready = entry.status == "ready"
        return _json(entry.public(), 200 if ready else 202, {"Location": f"/manipulators/{entry.id}"})

    @app.get("/manipulators", response_model=DesignList, responses=_errors(503), tags=["manipulators"])
    def list_designs(request: Request) -> dict[str, Any]:
        return {"manipulators": [e.public() for e in _registry(request).list()]}

    @app.get("/manipulators/{manipulator_id}", response_model=DesignStatus, responses=_errors(404, 422, 503),
             tags=["manipulators"])  # fmt: skip
    def get_design(request: Request, manipulator_id: str = mid) -> dict[str, Any]:
        entry = _registry(request).get(manipulator_id)
        if entry is None:
            raise ProblemError(404, f"no design {manipulator_id!r}", "id", "unknown-design")
        return entry.public()

    @app.delete(
        "/manipulators/{manipulator_id}",
        status_code=204,
        response_class=Response,
        responses=_errors(401, 404, 409, 422, 503),
        tags=["manipulators"],
    )
    def delete_design(request: Request, manipulator_id: str = mid) -> Response:
        _authorised(request, settings.api_key)
        if not _registry(request).delete(manipulator_id):
            raise ProblemError(404, f"no design {manipulator_id!r}", "id", "unknown-design")
        return Response(status_code=204)

    # ------------------------------------------------------------------ queries, per design
    # Point-to-point is the hot path: its body is parsed by pydantic-core straight from the bytes and
    # the engine's answer (already the response contract, tests/test_service.py checks) serialised by
    # orjson, skipping FastAPI's generic parse, re-validation and jsonable_encoder (about half the
    # request's time for a 10-point task). The request schema is declared for OpenAPI below.
    def p2p(service: Service, body: PointToPointRequest) -> Any:
        service.warm_soon()
        if len(body.points) > max_points:
            raise ProblemError(413, f"{len(body.points)} points, more than the limit {max_points}", "points")
        check_poses(body.points, service.model.mechanism.dim, "points")
        start = body.start.joints if body.start else None
        return partial(point_to_point, service.model, body.points, start=start, max_points=max_points)

    def p2p_lane(manipulator_id: str | None, raw: bytes) -> bytes | None:
        """The fast lane's answer (app/fast_lane.py): a small task on a model in memory, else None."""
        state = app.state
        service = getattr(state, "service", None)
        if manipulator_id is not None:
            registry = getattr(state, "registry", None)
            if registry is None:
                return None
            service = service if manipulator_id == registry.default_id else registry.loaded(manipulator_id)
        if service is None:
            return None
        body = parse_body(PointToPointRequest, raw)
        if len(body.points) > INLINE_POINTS:
            return None
        return orjson.dumps(p2p(service, body)())

    async def run_p2p(service: Service, request: Request) -> Response:
        body = parse_body(PointToPointRequest, await request.body())
        call = p2p(service, body)
        # a small task costs less than a hop to the thread pool; a large one must not block the loop
        result = call() if len(body.points) <= INLINE_POINTS else await run_in_threadpool(call)
        return Response(orjson.dumps(result), media_type="application/json")

    p2p_doc = {
        "response_model": PointToPointResponse,
        "responses": _errors(404, 409, 413, 415, 422, 503),
        "tags": ["feasibility"],
        "openapi_extra": body_schema(PointToPointRequest),
    }

    @app.post("/feasible/point-to-point", **p2p_doc)
    async def feasible_point_to_point(request: Request) -> Response:
        return await run_p2p(_service(request), request)

    @app.post("/manipulators/{manipulator_id}/feasible/point-to-point", **p2p_doc)
    async def design_point_to_point(request: Request, manipulator_id: str = mid) -> Response:
        registry = _registry(request)
        if manipulator_id == registry.default_id:
            service = _service(request)
        else:  # a model not in memory is loaded from disk in a thread, never on the event loop
            service = registry.loaded(manipulator_id) or await run_in_threadpool(registry.service, manipulator_id)
        return await run_p2p(service, request)

    def cont(service: Service, body: ContinuousRequest) -> dict[str, Any]:
        spec = body.curve.model_dump(exclude_none=True)
        check_curve(spec, service.model.mechanism.dim)
        for name in ("points", "control_points"):
            if name in spec and len(spec[name]) > max_points:
                raise ProblemError(
                    413, f"{len(spec[name])} vertices, more than the limit {max_points}", f"curve.{name}"
                )
        curve = make_curve(spec, dim=service.model.mechanism.dim)
        start = body.start.joints if body.start else None
        result = continuous(service.model, curve, samples=body.samples, start=start, seconds=settings.request_seconds)
        return result

    cont_doc = {"response_model": ContinuousResponse, "responses": _errors(404, 409, 413, 415, 422, 503),
                "tags": ["feasibility"]}  # fmt: skip

    @app.post("/feasible/continuous", **cont_doc)
    def feasible_continuous(body: ContinuousRequest, request: Request) -> dict[str, Any]:
        return cont(_service(request), body)

    @app.post("/manipulators/{manipulator_id}/feasible/continuous", **cont_doc)
    def design_continuous(body: ContinuousRequest, request: Request, manipulator_id: str = mid) -> dict[str, Any]:
        return cont(_design(request, manipulator_id), body)

    # ------------------------------------------------------------------ regions, per design
    bound_q = Query("estimate", description="geometry returned: certified inner bound, outer bound, or best estimate")
    kind_q = Query(None, description="only this kind of region")
    phi_q = Query(
        None,
        ge=-1000.0,
        le=1000.0,
        allow_inf_nan=False,
        description="3-DOF design only: the slice at this platform angle (rad; modulo 2 pi when periodic)",
    )
    view_q = Query(None, description="3-DOF design only: xy = the union over orientations (the default view)")
    collection_doc = {
        "responses": {200: {"content": {GEOJSON: {}}, "description": "GeoJSON FeatureCollection (gzip if accepted; "
                            "ETag, 304 on If-None-Match)"}, 304: {"description": "not modified"},
                      **_errors(404, 409, 422, 503)},
        "response_class": Response,
        "tags": ["regions"],
    }  # fmt: skip
    feature_doc = {
        "responses": {200: {"content": {GEOJSON: {}}, "description": "GeoJSON Feature"},
                      304: {"description": "not modified"}, **_errors(404, 409, 422, 503)},
        "response_class": Response,
        "tags": ["regions"],
    }  # fmt: skip
    png_doc = {
        "responses": {200: {"content": {"image/png": {}}, "description": "workspace, N- and T-regions as a grid "
                            "of panels"}, 304: {"description": "not modified"}, **_errors(404, 409, 422, 503)},
        "response_class": Response,
        "tags": ["regions"],
    }  # fmt: skip
    DEFAULT_CACHE, ID_CACHE = "public, max-age=300", "public, max-age=86400"

    def orientation(service: Service, phi: float | None, projection: str | None) -> float | None:
        """The slice asked for: phi for a 3-DOF design's slice, None for the projection."""
        if service.model.mechanism.dim != 3:
            if phi is not None:
                raise ProblemError(422, "only for a 3-DOF design (poses x, y, phi)", "phi")
            if projection is not None:
                raise ProblemError(422, "only for a 3-DOF design (poses x, y, phi)", "projection")
        if phi is not None and projection is not None:
            raise ProblemError(422, "give phi (a slice) or projection=xy, not both", "projection")
        if phi is not None and not service.model.mechanism.periodic[2]:
            lo, hi = float(service.model.box[0][2]), float(service.model.box[1][2])
            if not lo <= phi <= hi:  # an empty slice would read as "nothing reachable at phi"
                raise ProblemError(422, f"outside the design's orientation limits [{lo!r}, {hi!r}]", "phi")
        return phi

    def collection(
        request: Request, service: Service, kind: Kind, bound: Bound, cache: str, phi: float | None = None,
        projection: str | None = None,
    ) -> Response:  # fmt: skip
        body = service.geojson(kind, bound, phi=orientation(service, phi, projection))
        assert body is not None
        return _geojson(request, body, cache)

    def feature(
        request: Request, service: Service, region_id: str, bound: Bound, cache: str, phi: float | None = None,
        projection: str | None = None,
    ) -> Response:  # fmt: skip
        body = service.geojson(None, bound, feature_id=region_id, phi=orientation(service, phi, projection))
        if body is None:
            raise ProblemError(404, f"no region {region_id!r} (ids: W, N1.., T1..)", "region_id", "unknown-region")
        return _geojson(request, body, cache)

    def picture(request: Request, service: Service, cache: str) -> Response:
        data = service.png()
        tag = service.png_etag
        headers = {"ETag": tag, "Cache-Control": cache}
        if request.headers.get("if-none-match", "").strip() == tag:
            return Response(status_code=304, headers=headers)
        return Response(data, media_type="image/png", headers=headers)

    @app.get("/regions", **collection_doc)
    def regions(
        request: Request, kind: Kind = kind_q, bound: Bound = bound_q, phi: Phi = phi_q, projection: View = view_q
    ) -> Response:
        return collection(request, _service(request), kind, bound, DEFAULT_CACHE, phi, projection)

    @app.get("/manipulators/{manipulator_id}/regions", **collection_doc)
    def design_regions(
        request: Request, manipulator_id: str = mid, kind: Kind = kind_q, bound: Bound = bound_q, phi: Phi = phi_q,
        projection: View = view_q,
    ) -> Response:  # fmt: skip
        return collection(request, _design(request, manipulator_id), kind, bound, ID_CACHE, phi, projection)

    vtu_doc = {
        "responses": {200: {"content": {VTU: {}, "application/octet-stream": {}}, "description": "the region's "
                            "certified inner cells as a VTK XML unstructured grid (open in ParaView): hexahedra "
                            "over (x, y, phi) for a 3-DOF design, quads over (x, y) for a planar one; cell field "
                            "'aspect' = k of aspect Tk"}, **_errors(404, 409, 422, 503)},
        "response_class": Response,
        "tags": ["regions"],
    }  # fmt: skip

    def vtu(service: Service, region_id: str, cache: str) -> Response:
        try:
            mesh = region_mesh(service.model, region_id)
        except KeyError:
            raise ProblemError(404, f"no region {region_id!r} (ids: W, N1.., T1..)", "region_id",
                               "unknown-region") from None  # fmt: skip
        headers = {"Cache-Control": cache, "Content-Disposition": f'attachment; filename="{region_id}.vtu"'}
        return Response(vtu_bytes(mesh), media_type=VTU, headers=headers)

    # declared before /regions/{region_id}, which would otherwise take "T1.vtu" as an id
    @app.get("/regions/{region_id}.vtu", **vtu_doc)
    def region_vtu(region_id: str, request: Request) -> Response:
        return vtu(_service(request), region_id, DEFAULT_CACHE)

    @app.get("/manipulators/{manipulator_id}/regions/{region_id}.vtu", **vtu_doc)
    def design_region_vtu(region_id: str, request: Request, manipulator_id: str = mid) -> Response:
        return vtu(_design(request, manipulator_id), region_id, ID_CACHE)

    @app.get("/regions/{region_id}", **feature_doc)
    def region(
        request: Request, region_id: str, bound: Bound = bound_q, phi: Phi = phi_q, projection: View = view_q
    ) -> Response:
        return feature(request, _service(request), region_id, bound, DEFAULT_CACHE, phi, projection)

    @app.get("/manipulators/{manipulator_id}/regions/{region_id}", **feature_doc)
    def design_region(
        request: Request, region_id: str, manipulator_id: str = mid, bound: Bound = bound_q, phi: Phi = phi_q,
        projection: View = view_q,
    ) -> Response:  # fmt: skip
        return feature(request, _design(request, manipulator_id), region_id, bound, ID_CACHE, phi, projection)

    @app.get("/regions.png", **png_doc)
    def regions_png(request: Request) -> Response:
        return picture(request, _service(request), DEFAULT_CACHE)

    @app.get("/manipulators/{manipulator_id}/regions.png", **png_doc)
    def design_regions_png(request: Request, manipulator_id: str = mid) -> Response:
        return picture(request, _design(request, manipulator_id), ID_CACHE)

    @app.get("/", include_in_schema=False)
    def viewer() -> FileResponse:
        return FileResponse(STATIC / "index.html", media_type="text/html")

    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    declare_bodies(app, [PointToPointRequest])
    app.add_middleware(FastLane, answer=p2p_lane, routes=app.router.routes)
    app.add_middleware(MetricsMiddleware)  # outside the lane: it counts and times the lane's answers too
    return BodyGuard(app, max_bytes=200 * max_points + 65_536)


app = create_app(load_settings())  # `uvicorn app.main:app`; a bad configuration exits with a message
