"""The FastAPI app: `uvicorn app.main:app` serves the design named by FEASIBILITY_MANIPULATOR
(default: the paper's five-bar). The lifespan loads a cached region model before the first
request; a model not in the cache is built in a child process while the server already answers
(/ready 503 with the build's progress until it is loaded; FEASIBILITY_WAIT_FOR_MODEL=1, or no
cache directory, builds it before serving). Routes (app/routes/) only validate, call the engine,
and map its errors to HTTP.
"""

from __future__ import annotations

import gc
from contextlib import asynccontextmanager
from functools import partial

from fastapi import FastAPI
from fastapi.concurrency import run_in_threadpool

from . import problems
from .guard import BodyGuard
from .metrics import MetricsMiddleware
from .registry.registry import Registry
from .registry.service import Service, cache_writable, default_mechanism
from .routes import feasibility, include_routes
from .routes.bodies import declare_bodies
from .routes.fast_lane import FastLane
from .schemas import DesignRegistration, PointToPointRequest
from .settings import Settings, load_settings

VERSION = "0.1.0"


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


def create_app(settings: Settings | None = None) -> BodyGuard:
    """The FastAPI app (as `.app`) behind the body guard."""
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        service = getattr(app.state, "preloaded", None)  # loaded before the fork (app/prefork.py)
        if service is None and not settings.wait_for_model:
            service = await run_in_threadpool(Service.cached, settings)  # in the cache: loaded before serving
        if service is None and (settings.wait_for_model or not cache_writable(settings.cache_dir)):
            service = await run_in_threadpool(Service.start, settings)  # built here, before serving
        if service is not None:
            service.warm_soon()
        mech = default_mechanism(settings) if service is None else None  # else built by the registry, first
        app.state.registry = Registry(settings, service, mech, mech and settings.depth(mech))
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
    include_routes(app)
    declare_bodies(app, [PointToPointRequest, DesignRegistration])
    app.add_middleware(FastLane, answer=partial(feasibility.lane, app.state))
    app.add_middleware(MetricsMiddleware)  # outside the lane: it counts and times the lane's answers too
    return BodyGuard(app, max_bytes=200 * settings.max_points + 65_536)


app = create_app(load_settings())  # `uvicorn app.main:app`; a bad configuration exits with a message
