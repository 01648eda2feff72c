"""The service itself (health, readiness, metrics) and, per design, the manipulator it serves."""

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request
from fastapi.responses import Response

from region_engine import angular_joints, mode_name, pose_axes

from .. import metrics, problems
from ..problems import responses
from ..registry.registry import STARTING_RETRY
from ..registry.service import Service
from ..schemas import Health, NotReady, Ready
from .designs import Design, Mount

COORDINATES = "workspace units of the design, not longitude/latitude (RFC 7946 prior arrangement)"
NOT_READY = {
    503: {"model": NotReady, "description": "the model is not loaded yet: building at start-up (state, progress "
          "0..1, phase; Retry-After), or its build failed", "content": {problems.PROBLEM: {}}}
}  # fmt: skip

router = APIRouter(tags=["service"])


@router.get("/health", response_model=Health)
async def health() -> dict[str, str]:
    return {"status": "ok"}


@router.get("/ready", response_model=Ready, responses=NOT_READY)
def ready(request: Request) -> Any:
    registry = getattr(request.app.state, "registry", None)
    if registry is None:
        return problems.problem(503, "the region model is not loaded yet", headers={"Retry-After": STARTING_RETRY})
    service = registry.default_service
    if service is not None:
        return service.ready()
    detail, kind, headers, extra = registry.starting()
    return problems.problem(503, detail, None, kind, headers, **extra)


@router.get(
    "/metrics",
    response_class=Response,
    responses={200: {"content": {"text/plain": {}}, "description": "Prometheus text format"}},
)
def metrics_route() -> Response:
    data, media = metrics.exposition()
    return Response(data, media_type=media)


def describe(service: Service) -> dict[str, Any]:
    """The design, joint names and limits, working modes, pose axes, box, resolution, conventions."""
    model = service.model
    mech = model.mechanism
    lo, hi = model.box
    return {
        "design": mech.describe(),
        "joints": [
            {"name": n, "limits": lim.tolist(), "unit": "rad" if angular else "length (the design's unit)"}
            for n, lim, angular in zip(mech.joint_names, mech.joint_limits, angular_joints(mech), strict=True)
        ],
        "working_modes": [mode_name(m) for m in model.modes],
        "pose": {"dim": mech.dim, "axes": list(pose_axes(mech)), "periodic": list(mech.periodic)},
        "workspace_box": [lo.tolist(), hi.tolist()],
        "resolution": {"depth": model.depth, "smallest_cell": ((hi - lo) / 2**model.depth).tolist()},
        "sign_conventions": {**mech.sign_conventions, "coordinates": COORDINATES},
        "home": service.home,
        "limits": {"max_points": service.settings.max_points},
    }


def design_router(mount: Mount) -> APIRouter:
    """GET /manipulator (under an id: for a registered design, which the viewer switches to)."""
    router = APIRouter(prefix=mount.prefix)

    @router.get(
        "/manipulator",
        name=mount.name("manipulator"),
        description="As GET /manipulator, for a registered design (the viewer switches to it)."
        if mount.registered else None,
        tags=["manipulators" if mount.registered else "service"],
        responses=responses(404, 409, 422, 503) if mount.registered else responses(503),
    )  # fmt: skip
    def manipulator(design: Annotated[Design, Depends(mount.design)]) -> dict[str, Any]:
        return describe(design.service)

    return router
