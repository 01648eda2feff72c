"""The registry in process (TestClient): build budgets and limits, LRU of models, ETag / gzip."""

from __future__ import annotations

import gzip
import json
import time

import pytest
from conftest import SPLIT_DESIGN
from fastapi.testclient import TestClient

from app.main import create_app
from app.registry.entry import design_id
from app.settings import Settings
from region_engine import build_model, design_from_dict
from region_engine.persistence import model_dir
from region_engine.tasks.point_to_point import point_to_point

SMALL = [{**SPLIT_DESIGN, "distal": [2.0 + 0.1 * i, 2.5], "resolution": 6} for i in range(3)]


def _wait(c: TestClient, mid: str, timeout: float = 90.0) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        entry = c.get(f"/manipulators/{mid}").json()
        if entry["status"] in ("ready", "failed"):
            return entry
        time.sleep(0.05)
    raise AssertionError("not built in time")


def test_id_is_a_content_hash_of_the_normalised_design():
    mech = design_from_dict(SPLIT_DESIGN)
    shuffled = dict(reversed(list(SPLIT_DESIGN.items())))
    same = design_from_dict({**shuffled, "proximal": [8.0, 8.0]})  # ints or floats, any key order
    assert design_id(mech.describe(), 9) == design_id(same.describe(), 9) != design_id(mech.describe(), 10)


@pytest.mark.parametrize(
    ("settings", "reason"),
    [({"max_cells": 1000}, "more than 1000 cells"), ({"build_seconds": 0.05}, "took more than 0.05 s")],
)
def test_builds_past_their_budget_fail_with_the_reason(tmp_path, settings, reason):
    app = create_app(Settings(cache_dir=tmp_path, resolution=6, **settings))
    with TestClient(app) as c:
        r = c.post("/manipulators", json=SMALL[0])
        assert r.status_code == 202
        entry = _wait(c, r.json()["id"])
        assert entry["status"] == "failed" and reason in entry["reason"], entry
        q = c.post(f"/manipulators/{entry['id']}/feasible/point-to-point", json={"points": [[3, 6]]})
        assert q.status_code == 409 and reason in q.json()["detail"]


@pytest.mark.slow
@pytest.mark.parametrize("max_models", [1, 2])
def test_least_recently_used_models_leave_memory_and_come_back(tmp_path, max_models):
    """FEASIBILITY_MAX_MODELS counts the default model (kept, never evicted): 2 leaves room for
    one registered model, 1 for none (each query then maps its model from the cache)."""
    app = create_app(Settings(cache_dir=tmp_path, resolution=6, max_models=max_models, build_queue=4))
    pts = [[3.0, 6.0], [4.0, 5.0], [2.5, 7.5]]
    with TestClient(app) as c:
        ids = [c.post("/manipulators", json=d).json()["id"] for d in SMALL[:2]]
        for mid in ids:
            assert _wait(c, mid)["status"] == "ready"
        registry = app.app.state.registry
        for _ in range(2):
            for mid, design in zip(ids, SMALL, strict=False):
                got = c.post(f"/manipulators/{mid}/feasible/point-to-point", json={"points": pts}).json()
                spec = {k: v for k, v in design.items() if k != "resolution"}
                assert got == point_to_point(build_model(design_from_dict(spec), 6), pts)
                assert registry.default_id in registry._models and len(registry._models) == max_models
                held = [k for k in registry._models if k != registry.default_id]
                assert held == [mid][: max_models - 1]  # the one just used, if there is room
        assert f"feasibility_models_in_memory {max_models}.0" in c.get("/metrics").text


@pytest.mark.slow
def test_a_failed_design_is_retried_when_posted_again(tmp_path):
    """A failed build stays failed until the design is POSTed again: that retries it (202)."""
    app = create_app(Settings(cache_dir=tmp_path, resolution=6, max_cells=1000))
    with TestClient(app) as c:
        mid = c.post("/manipulators", json=SMALL[0]).json()["id"]
        assert _wait(c, mid)["status"] == "failed"
        assert (tmp_path / "designs" / f"{mid}.failed.json").exists()
        app.app.state.settings.max_cells = 3_000_000  # the cause removed (as a restart with a new limit would)
        r = c.post("/manipulators", json=SMALL[0])
        assert r.status_code == 202 and r.json()["status"] in ("queued", "building"), r.text
        entry = _wait(c, mid)
        assert entry["status"] == "ready" and entry["reason"] is None, entry
        assert not (tmp_path / "designs" / f"{mid}.failed.json").exists()
        pts = [[3.0, 6.0], [4.0, 5.0]]
        got = c.post(f"/manipulators/{mid}/feasible/point-to-point", json={"points": pts}).json()
        spec = {k: v for k, v in SMALL[0].items() if k != "resolution"}
        assert got == point_to_point(build_model(design_from_dict(spec), 6), pts)


@pytest.mark.slow
def test_a_cancelled_build_leaves_the_re_registered_model_alone(tmp_path):
    """Deleted while building, registered again, the new build done: when the old build's thread
    then finishes its cancellation, it must not remove the model the new registration uses."""
    app = create_app(Settings(cache_dir=tmp_path, resolution=6, build_workers=2))
    with TestClient(app) as c:
        registry = app.app.state.registry
        mid = c.post("/manipulators", json=SMALL[1]).json()["id"]
        old = registry.get(mid)
        assert c.delete(f"/manipulators/{mid}").status_code == 204 and old.cancelled
        r = c.post("/manipulators", json=SMALL[1])
        assert r.status_code == 202 and r.json()["id"] == mid
        assert _wait(c, mid)["status"] == "ready"
        registry._finish(old, "cancelled", None)  # what the old build's thread does last, in the worst order
        q = c.post(f"/manipulators/{mid}/feasible/point-to-point", json={"points": [[3.0, 6.0]]})
        assert q.status_code == 200, q.text
        assert (registry.cache / "designs" / f"{mid}.json").exists()
        new = registry.get(mid)
        assert new is not old and new.generation > old.generation and new.status == "ready"
        # a cancelled build with no registration after it removes what it may have published
        folder = model_dir(registry.cache, new.mech, new.resolution)
        assert folder.exists()
        with registry._lock:
            registry._entries.pop(mid)  # as delete does, the model left in place
        new.cancelled = True
        registry._finish(new, "cancelled", None)
        assert not folder.exists()


def test_geojson_is_gzipped_tagged_and_revalidated(tmp_path):
    app = create_app(Settings(cache_dir=tmp_path, resolution=7))
    with TestClient(app) as c:
        plain = c.get("/regions", headers={"Accept-Encoding": "identity"})
        assert plain.status_code == 200 and "content-encoding" not in plain.headers
        zipped = c.get("/regions", headers={"Accept-Encoding": "gzip"})
        assert zipped.headers["content-encoding"] == "gzip" and zipped.headers["vary"] == "Accept-Encoding"
        assert json.loads(zipped.content) == plain.json()  # the client decoded it
        assert len(gzip.compress(plain.content)) < len(plain.content)
        tag = plain.headers["etag"]
        assert tag == zipped.headers["etag"].removesuffix("-gz") or tag == zipped.headers["etag"]
        assert "max-age" in plain.headers["cache-control"]
        again = c.get("/regions", headers={"If-None-Match": tag})
        assert again.status_code == 304 and again.content == b""
        other = c.get("/regions", params={"kind": "workspace"}, headers={"If-None-Match": tag})
        assert other.status_code == 200 and other.headers["etag"] != tag  # another representation
        png = c.get("/regions.png")
        assert png.status_code == 200 and png.content[:4] == b"\x89PNG"
        folder = next(tmp_path.glob("model-*/meta.json")).parent
        assert (folder / "regions.png").read_bytes() == png.content  # drawn once, kept beside the model
        assert c.get("/regions.png", headers={"If-None-Match": png.headers["etag"]}).status_code == 304


def test_the_default_design_is_not_registered_again_after_its_build_failed(tmp_path):
    """POSTing the default design whose start-up build failed retries it in its one entry (202;
    tests/test_default_retry.py end to end): a second entry (not default, with the registry's cell
    and time limits) would be "ready" while every default route stays 503, and could then be
    deleted with the default's model."""
    from region_engine import paper_design

    app = create_app(Settings(cache_dir=tmp_path, resolution=6))
    with TestClient(app) as c:
        registry = app.app.state.registry
        default = registry.default
        default.status, default.reason = "failed", "no memory left"  # as a failed start-up build leaves it
        r = c.post("/manipulators", json={**paper_design().describe(), "resolution": 6})
        assert r.status_code == 202 and r.json()["id"] == default.id and r.json()["default"], r.text
        assert registry.get(default.id) is default and default.default and default.reason is None
        assert [e.id for e in registry.list()].count(default.id) == 1
        for _ in range(200):  # let the start-up's background save finish before the process may exit
            if list(tmp_path.glob("model-*/meta.json")):
                break
            time.sleep(0.05)


def test_a_model_loads_once_and_outside_the_registry_lock(tmp_path, monkeypatch):
    """An evicted design requested by four threads at once is loaded from disk once; while it
    loads, another design in memory is served at once (the load holds no registry-wide lock)."""
    import threading

    import app.registry.registry as reg

    app = create_app(Settings(cache_dir=tmp_path, resolution=6, max_models=2))  # the default + one
    with TestClient(app) as c:
        registry = app.app.state.registry
        a, b = (c.post("/manipulators", json=d).json()["id"] for d in SMALL[:2])
        assert _wait(c, a)["status"] == _wait(c, b)["status"] == "ready"
        registry.service(a)
        registry.service(b)  # a is evicted now
        assert registry.loaded(a) is None and registry.loaded(b) is not None
        calls, real_load = [], reg.load

        def slow_load(*args, **kwargs):
            calls.append(1)
            time.sleep(0.5)
            return real_load(*args, **kwargs)

        monkeypatch.setattr(reg, "load", slow_load)
        got: list = []
        threads = [threading.Thread(target=lambda: got.append(registry.service(a))) for _ in range(4)]
        for t in threads:
            t.start()
        time.sleep(0.1)  # the load is under way
        free = registry._lock.acquire(timeout=0.2)  # held for the whole load before
        if free:
            registry._lock.release()
        other = c.post(f"/manipulators/{b}/feasible/point-to-point", json={"points": [[3.0, 6.0]]})
        still_loading = any(t.is_alive() for t in threads)
        for t in threads:
            t.join()
        assert free and other.status_code == 200 and still_loading
        assert len(calls) == 1 and len(got) == 4 and all(s is got[0] for s in got)


def test_geojson_tags_change_with_the_geojson_version(tmp_path, monkeypatch):
    """After an upgrade that changes the features (GEOJSON_VERSION bumped), a client revalidating
    the older server's body with its tag gets the new body, not 304; the same version still 304s."""
    import app.registry.service as service_module

    with TestClient(create_app(Settings(cache_dir=tmp_path, resolution=7))) as c:
        old = c.get("/regions").headers["etag"]
    monkeypatch.setattr(service_module, "GEOJSON_VERSION", service_module.GEOJSON_VERSION + 1)
    with TestClient(create_app(Settings(cache_dir=tmp_path, resolution=7))) as c:
        r = c.get("/regions", headers={"If-None-Match": old})
        assert r.status_code == 200 and r.headers["etag"] != old
        assert c.get("/regions", headers={"If-None-Match": r.headers["etag"]}).status_code == 304


def test_a_registered_design_s_regions_are_drawn_with_its_model(tmp_path, monkeypatch):
    """Its build writes the GeoJSON collections and the picture beside the model: the server's
    first GET of them reads files (drawing or serialising in the server would fail here)."""
    import app.formats.render as render
    import app.registry.service as service_module

    with TestClient(create_app(Settings(cache_dir=tmp_path, resolution=6))) as c:
        mid = c.post("/manipulators", json=SMALL[0]).json()["id"]
        assert _wait(c, mid)["status"] == "ready"
        design = {k: v for k, v in SMALL[0].items() if k != "resolution"}
        folder = model_dir(tmp_path, design_from_dict(design), 6)
        stored = sorted(p.name for p in folder.glob("regions*"))
        assert "regions.png" in stored and len(stored) == 1 + 5 * 3, stored

        def refuse(*_a, **_k):
            raise AssertionError("drawn in the server")

        monkeypatch.setattr(render, "render_png", refuse)
        monkeypatch.setattr(service_module, "features", refuse)
        png = c.get(f"/manipulators/{mid}/regions.png")
        assert png.status_code == 200 and png.content == (folder / "regions.png").read_bytes()
        for kind in (None, "n-connected", "t-connected"):
            r = c.get(f"/manipulators/{mid}/regions", params={"kind": kind} if kind else {})
            assert r.status_code == 200 and len(r.json()["features"]) > 0
        monkeypatch.undo()
        model = build_model(design_from_dict(design), 6)
        assert {f["id"] for f in c.get(f"/manipulators/{mid}/regions").json()["features"]} >= {
            "W",
            *[a.id for a in model.aspects],
            *[n.id for n in model.regions],
        }
