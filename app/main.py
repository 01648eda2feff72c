"""The FastAPI app: `uvicorn app.main:app` serves the design named by FEASIBILITY_MANIPULATOR
(default: the paper's five-bar). The lifespan builds or loads the region model before the
first request; routes only validate, call the engine, and map its errors to HTTP.
"""

from __future__ import annotations

from contextlib import asynccontextmanager
from functools import partial
from pathlib import Path
from typing import Any, Literal

from fastapi import FastAPI, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, Response
from fastapi.staticfiles import StaticFiles

from region_engine import mode_name
from region_engine.tasks.continuous import continuous
from region_engine.tasks.curves import make_curve
from region_engine.tasks.point_to_point import point_to_point

from . import problems
from .guard import BodyGuard
from .problems import ProblemError
from .schemas import ContinuousRequest, ContinuousResponse, Health, PointToPointRequest, PointToPointResponse, Ready
from .service import Service
from .settings import Settings, load_settings

GEOJSON = "application/geo+json"
STATIC = Path(__file__).parent / "static"
INLINE_POINTS = 64
VERSION = "0.1.0"


def _errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    from .schemas import Problem

    text = {404: "unknown id", 413: "more points than the limit, or a body too large", 415: "body is not JSON",
            422: "invalid request", 503: "model not loaded yet"}  # fmt: skip
    return {c: {"model": Problem, "description": text[c], "content": {problems.PROBLEM: {}}} for c in codes}


SIGN_CONVENTIONS = {
    "branch_sign": "leg j: sign of the z component of (E_j - A_j) x (P - E_j), E_j its elbow, A_j its base; "
    "'+' means the distal link turns counter-clockwise from the proximal one",
    "working_mode": "the branch signs of the legs, leg 1 (first base) first, e.g. '+-'",
    "det_a_sign": "sign of the z component of (P - C) x (P - D), C and D the elbows; det A = 4 times it",
    "b_jj": "B_jj = -2 (E_j - A_j) x (P - E_j): opposite sign to the branch sign; 0 on leg j's serial singularity",
    "coordinates": "workspace units of the design, not longitude/latitude (RFC 7946 prior arrangement)",
}


def _service(request: Request) -> Service:
    service = getattr(request.app.state, "service", None)
    if service is None:
        raise ProblemError(503, "the region model is not loaded yet")
    return service


def create_app(settings: Settings | None = None) -> BodyGuard:
    """The FastAPI app (as `.app`) behind the body guard."""
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        app.state.service = Service.start(settings)
        yield

    app = FastAPI(
        title="Trajectory feasibility of parallel manipulators",
        version=VERSION,
        description="N- and T-connected regions (Chablat & Wenger 1999): is a point-to-point task or a "
        "continuous path feasible, with which joint configurations, and which branch changes?",
        lifespan=lifespan,
    )
    app.state.settings = settings
    problems.install(app)
    max_points = settings.max_points

    @app.get("/health", response_model=Health, tags=["service"])
    async def health() -> dict[str, str]:
        return {"status": "ok"}

    @app.get("/ready", response_model=Ready, responses=_errors(503), tags=["service"])
    def ready(request: Request) -> dict[str, Any]:
        return _service(request).ready()

    @app.get("/manipulator", tags=["service"], responses=_errors(503))
    def manipulator(request: Request) -> dict[str, Any]:
        service = _service(request)
        mech = service.model.mechanism
        lo, hi = service.model.box
        return {
            "design": mech.describe(),
            "joints": [
                {"name": n, "limits": lim.tolist(), "unit": "rad"}
                for n, lim in zip(mech.joint_names, mech.joint_limits, strict=True)
            ],
            "working_modes": [mode_name(m) for m in service.model.modes],
            "workspace_box": [lo.tolist(), hi.tolist()],
            "resolution": {
                "depth": service.model.depth,
                "smallest_cell": ((hi - lo) / 2**service.model.depth).tolist(),
            },
            "sign_conventions": SIGN_CONVENTIONS,
            "home": service.home,
            "limits": {"max_points": max_points},
        }

    @app.post(
        "/feasible/point-to-point",
        response_model=PointToPointResponse,
        responses=_errors(413, 415, 422, 503),
        response_model_by_alias=True,
        tags=["feasibility"],
    )
    async def feasible_point_to_point(body: PointToPointRequest, request: Request) -> dict[str, Any]:
        service = _service(request)
        if len(body.points) > max_points:
            raise ProblemError(413, f"{len(body.points)} points, more than the limit {max_points}", "points")
        start = body.start.joints if body.start else None
        call = partial(point_to_point, service.model, body.points, start=start, max_points=max_points)
        # a small task costs less than a hop to the thread pool; a large one must not block the loop
        return call() if len(body.points) <= INLINE_POINTS else await run_in_threadpool(call)

    @app.post(
        "/feasible/continuous",
        response_model=ContinuousResponse,
        responses=_errors(413, 415, 422),
        tags=["feasibility"],
    )
    def feasible_continuous(body: ContinuousRequest, request: Request) -> dict[str, Any]:
        service = _service(request)
        spec = body.curve.model_dump()
        for name in ("points", "control_points"):
            if name in spec and len(spec[name]) > max_points:
                raise ProblemError(
                    413, f"{len(spec[name])} vertices, more than the limit {max_points}", f"curve.{name}"
                )
        curve = make_curve(spec, dim=service.model.mechanism.dim)
        start = body.start.joints if body.start else None
        return continuous(service.model, curve, samples=body.samples, start=start, seconds=settings.request_seconds)

    bound_q = Query("estimate", description="geometry returned: certified inner bound, outer bound, or best estimate")

    @app.get(
        "/regions",
        responses={200: {"content": {GEOJSON: {}}, "description": "GeoJSON FeatureCollection"}, **_errors(422, 503)},
        response_class=Response,
        tags=["regions"],
    )
    def regions(
        request: Request,
        kind: Literal["workspace", "n-connected", "t-connected", "obstacle"] | None = Query(None),
        bound: Literal["inner", "estimate", "outer"] = bound_q,
    ) -> Response:
        body = _service(request).geojson(kind, bound)
        return Response(body, media_type=GEOJSON)

    @app.get(
        "/regions/{region_id}",
        responses={200: {"content": {GEOJSON: {}}, "description": "GeoJSON Feature"}, **_errors(404, 422, 503)},
        response_class=Response,
        tags=["regions"],
    )
    def region(request: Request, region_id: str, bound: Literal["inner", "estimate", "outer"] = bound_q) -> Response:
        body = _service(request).geojson(None, bound, feature_id=region_id)
        if body is None:
            raise ProblemError(404, f"no region {region_id!r} (ids: W, N1.., T1..)", "region_id", "unknown-region")
        return Response(body, media_type=GEOJSON)

    @app.get(
        "/regions.png",
        responses={
            200: {"content": {"image/png": {}}, "description": "workspace, N- and T-regions as a grid of panels"}
        },
        response_class=Response,
        tags=["regions"],
    )
    def regions_png(request: Request) -> Response:
        return Response(_service(request).png(), media_type="image/png")

    @app.get("/", include_in_schema=False)
    def viewer() -> FileResponse:
        return FileResponse(STATIC / "index.html", media_type="text/html")

    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    return BodyGuard(app, max_bytes=200 * max_points + 65_536)


app = create_app(load_settings())  # `uvicorn app.main:app`; a bad configuration exits with a message
