"""gunicorn settings for several workers sharing one model:

    gunicorn -c python:app.prefork app.main:app --workers 2 --bind 127.0.0.1:8000

The master imports the app and loads (or builds, once) the default design's model before it
forks the workers, then freezes the garbage collector's view of those objects: every worker
inherits the model and the imported code copy-on-write (the arrays are memory-mapped from the
cache besides), so a worker starts in milliseconds and adds only the pages it writes to.
Each worker runs its own event loop, design registry and metrics.
"""

from __future__ import annotations

import gc
from typing import Any

preload_app = True
worker_class = "uvicorn.workers.UvicornWorker"
accesslog = None


def when_ready(server: Any) -> None:
    """In the master, after the app is imported and before any worker exists."""
    from app.main import app as guarded
    from app.registry.service import Service
    from region_engine import warm

    fastapi_app = guarded.app
    service = Service.start(fastapi_app.state.settings, background=False)
    service.model.geometry  # noqa: B018  (shapes computed once, here, not in every worker)
    service.home  # noqa: B018
    warm(service.model)  # the few-point lookup table (7 MB at depth 11) and compiled kernels, shared by the workers
    fastapi_app.state.preloaded = service  # the lifespan hands it to the registry
    gc.collect()
    gc.freeze()  # collections in the workers leave these objects (and their pages) alone
