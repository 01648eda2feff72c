"""The design a request addresses, as one dependency: the default design (the registry's entry
that always exists) for the routes without an id, a registered one under /manipulators/{id}.
A per-design router is built per `Mount`, so each of its routes is written once."""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import dataclass

from fastapi import Path, Request
from fastapi.concurrency import run_in_threadpool

from ..problems import ProblemError
from ..registry.registry import STARTING_RETRY, Registry
from ..registry.service import Service

ID = Path(description="design id (GET /manipulators lists them)", pattern="^[0-9a-f]{16}$")
DEFAULT_CACHE, ID_CACHE = "public, max-age=300", "public, max-age=86400"  # an id names fixed content


@dataclass(frozen=True)
class Design:
    """What a per-design route gets: the design's service, and how long its answers may be cached."""

    service: Service
    cache_control: str


def registry_of(request: Request) -> Registry:
    registry = getattr(request.app.state, "registry", None)
    if registry is None:
        raise ProblemError(503, "the design registry is not started yet", headers={"Retry-After": "1"})
    return registry


async def default_design(request: Request) -> Design:
    registry = getattr(request.app.state, "registry", None)
    if registry is None:
        raise ProblemError(503, "the region model is not loaded yet", headers={"Retry-After": STARTING_RETRY})
    return Design(registry.service(registry.default_id), DEFAULT_CACHE)  # 503 with its build state until loaded


async def registered_design(request: Request, manipulator_id: str = ID) -> Design:
    registry = registry_of(request)
    # a model not in memory is loaded from disk in a thread, never on the event loop
    service = registry.loaded(manipulator_id) or await run_in_threadpool(registry.service, manipulator_id)
    return Design(service, ID_CACHE)


@dataclass(frozen=True)
class Mount:
    """Where a per-design router is mounted, and the dependency that gives its routes their design."""

    prefix: str
    design: Callable[..., Awaitable[Design]]
    registered: bool

    def name(self, name: str) -> str:
        """A route's name under this mount (its OpenAPI summary and operation id): `design_*` under an id."""
        return f"design_{name.removeprefix('feasible_')}" if self.registered else name


MOUNTS = (Mount("", default_design, False), Mount("/manipulators/{manipulator_id}", registered_design, True))
