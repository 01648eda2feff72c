"""Feasibility queries of a design: point-to-point tasks and continuous paths.

Point-to-point is the hot path: its body is parsed by pydantic-core straight from the bytes and
the engine's answer (already the response contract, tests/test_service.py checks) serialised by
orjson, skipping FastAPI's generic parse, re-validation and jsonable_encoder (about half the
request's time for a 10-point task); a small task on a model in memory is answered before the
router by the fast lane (`fast_lane.py`, `lane`). The request schema is declared for OpenAPI.
"""

from collections.abc import Callable
from functools import partial
from typing import Annotated, Any

import orjson
from fastapi import APIRouter, Depends, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response
from starlette.datastructures import State

from region_engine import collector_paused, continuous, make_curve, point_to_point, pose_axes

from ..problems import ProblemError, responses
from ..registry.service import Service
from ..schemas import ContinuousRequest, ContinuousResponse, PointToPointRequest, PointToPointResponse
from .bodies import body_schema, parse_body
from .designs import Design, Mount
from .poses import check_curve, check_poses

INLINE_POINTS = 64  # a task this small costs less than a hop to the thread pool


def _point_to_point(service: Service, body: PointToPointRequest) -> Callable[[], dict[str, Any]]:
    """The validated task, as a call of the engine."""
    service.warm_soon()
    max_points = service.settings.max_points
    if len(body.points) > max_points:
        raise ProblemError(413, f"{len(body.points)} points, more than the limit {max_points}", "points")
    mech = service.model.mechanism
    check_poses(body.points, mech.dim, "points", pose_axes(mech))
    start = body.start.joints if body.start else None
    return partial(point_to_point, service.model, body.points, start=start, max_points=max_points, plan=_plan(body),
                   plan_seconds=service.settings.request_seconds)  # fmt: skip


def _plan(body: PointToPointRequest | ContinuousRequest) -> dict[str, Any] | None:
    """The request's plan limits for the engine (None: no plan asked for; the engine checks the
    count per joint and names the field)."""
    return None if body.plan is None else body.plan.model_dump(exclude_none=True)


def lane(state: State, manipulator_id: str | None, raw: bytes) -> bytes | None:
    """The fast lane's answer: a small task on a model in memory (`manipulator_id` None: the
    default design), else None and the router answers."""
    registry = getattr(state, "registry", None)
    if registry is None:
        return None
    service = registry.loaded(manipulator_id or registry.default_id)
    if service is None:
        return None
    body = parse_body(PointToPointRequest, raw)
    if len(body.points) > INLINE_POINTS or body.plan is not None:  # a plan is not a small task
        return None
    return orjson.dumps(_point_to_point(service, body)())


def _written(call: Callable[[], dict[str, Any]]) -> bytes:
    """The engine's answer as JSON, the garbage collector paused until it is written and freed: a
    plan's points are thousands of small containers without cycles (region_engine.collector), whose
    collections were ~1 ms of a five-bar plan's ~10 ms of server CPU."""
    with collector_paused():
        return orjson.dumps(call())


def _continuous(service: Service, body: ContinuousRequest) -> dict[str, Any]:
    spec = body.curve.model_dump(exclude_none=True)
    dim, settings = service.model.mechanism.dim, service.settings
    axes = pose_axes(service.model.mechanism)
    check_curve(spec, dim, axes)
    for name in ("points", "control_points"):
        if name in spec and len(spec[name]) > settings.max_points:
            raise ProblemError(
                413, f"{len(spec[name])} vertices, more than the limit {settings.max_points}", f"curve.{name}"
            )
    start = body.start.joints if body.start else None
    return continuous(service.model, make_curve(spec, dim=dim, axes=axes), samples=body.samples, start=start,
                      seconds=settings.request_seconds, plan=_plan(body))  # fmt: skip


def router(mount: Mount) -> APIRouter:
    router = APIRouter(prefix=mount.prefix, tags=["feasibility"])
    On = Annotated[Design, Depends(mount.design)]

    @router.post(
        "/feasible/point-to-point",
        name=mount.name("feasible_point_to_point"),
        response_model=PointToPointResponse,
        responses=responses(404, 409, 413, 415, 422, 503),
        openapi_extra=body_schema(PointToPointRequest),
    )
    async def feasible_point_to_point(request: Request, design: On) -> Response:
        body = parse_body(PointToPointRequest, await request.body())
        call = _point_to_point(design.service, body)
        # a small task costs less than a hop to the thread pool; a large one (or a plan) must not block the loop
        inline = len(body.points) <= INLINE_POINTS and body.plan is None
        written = orjson.dumps(call()) if inline else await run_in_threadpool(_written, call)
        return Response(written, media_type="application/json")

    @router.post(
        "/feasible/continuous",
        name=mount.name("feasible_continuous"),
        response_model=ContinuousResponse,
        response_model_exclude_unset=True,  # `plan` only when asked for: the answer's keys are the engine's
        responses=responses(404, 409, 413, 415, 422, 503),
    )
    def feasible_continuous(body: ContinuousRequest, design: On) -> dict[str, Any]:
        return _continuous(design.service, body)

    return router
