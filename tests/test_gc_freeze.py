"""The objects alive at start-up are left out of full garbage collections (app.main.freeze_startup_objects).

Why: a full collection over them takes 60-180 ms here and stalls every request in flight
(benchmarks/registration_latency.py shows the effect); frozen, they are skipped."""

from __future__ import annotations

import gc
import threading
import weakref

from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings
from region_engine import warm


def _tracked(obj: object) -> bool:
    """Whether the collector's generations (not the permanent one) hold `obj`."""
    return any(o is obj for o in gc.get_objects())


def test_startup_objects_are_frozen_while_serving_and_released_at_shutdown(tmp_path):
    earlier = set(threading.enumerate())  # other tests' threads are not this app's
    settings = Settings(cache_dir=tmp_path, resolution=6, wait_for_model=True)
    guarded = create_app(settings)
    with TestClient(guarded) as client:
        assert client.post("/feasible/point-to-point", json={"points": [[3.5, 8.0]]}).status_code == 200
        service = guarded.app.state.registry.default_service
        assert gc.get_freeze_count() > 1000
        assert not _tracked(service) and not _tracked(guarded.app.state.registry)
        created_later = {"a": [1]}  # a new object: collected as before
        assert _tracked(created_later)
    assert gc.get_freeze_count() == 0 and _tracked(service)
    ref = weakref.ref(service.model)
    warm(service.model)  # waits for the background warm-up, which holds the model while it runs
    del service, guarded, client
    for t in threading.enumerate():  # a fresh build is saved to the cache in the background
        # and the last request's AnyIO worker thread holds its frames until it idles out (10 s);
        # the warm-up thread lives on (it holds models weakly)
        if t not in earlier and ("save_and_unlock" in t.name or t.name.startswith("AnyIO worker")):
            t.join(timeout=60)
    gc.collect()
    assert ref() is None  # nothing frozen keeps the model alive once the app is gone
