"""The HTTP resources, one router per resource. The per-design ones (the manipulator, its
feasibility queries, its regions) are written once and mounted twice: for the default design
and under /manipulators/{id} (`designs.MOUNTS`)."""

from __future__ import annotations

from fastapi import FastAPI

from . import feasibility, manipulators, regions, service, viewer
from .designs import MOUNTS


def include_routes(app: FastAPI) -> None:
    app.include_router(service.router)
    for mount in MOUNTS:
        app.include_router(service.design_router(mount))
        app.include_router(feasibility.router(mount))
        app.include_router(regions.router(mount))
    app.include_router(manipulators.router)
    viewer.include(app)
