"""Designs registered over HTTP, end to end with a real uvicorn: register, poll, answers equal
the engine's, the default design unaffected, no stall while building, 401, 429, 409, restart."""

from __future__ import annotations

import threading
import time

import httpx
import numpy as np
import pytest
from conftest import SPLIT_DESIGN
from server import serve, stop

from region_engine import build_model, design_from_dict, paper_design
from region_engine.tasks.point_to_point import point_to_point

KEY = "test-key-0123456789"
AUTH = {"Authorization": f"Bearer {KEY}"}
DEFAULT_DEPTH, SECOND_DEPTH = 8, 8
HEAVY = {**SPLIT_DESIGN, "distal": [2.2, 2.5], "resolution": 11}  # a build that takes seconds


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("registry-cache")


def _env(cache) -> dict[str, str]:
    return {"FEASIBILITY_CACHE_DIR": str(cache), "FEASIBILITY_RESOLUTION": str(DEFAULT_DEPTH),
            "FEASIBILITY_API_KEY": KEY, "FEASIBILITY_BUILD_QUEUE": "0"}  # fmt: skip


@pytest.fixture(scope="module")
def server(cache):
    proc, base = serve(_env(cache))
    yield base
    stop(proc)


def _points(n: int, seed: int) -> list[list[float]]:
    rng = np.random.default_rng(seed)
    return (np.array([3.5, 6.0]) + rng.normal(0, 2.5, size=(n, 2))).tolist()


def _wait(base: str, mid: str, timeout: float = 120.0) -> dict:
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        entry = httpx.get(f"{base}/manipulators/{mid}").json()
        seen.append(entry["status"])
        if entry["status"] in ("ready", "failed"):
            return entry
        assert 0.0 <= entry["progress"] <= 1.0
        time.sleep(0.1)
    raise AssertionError(f"{mid} not built in time: {seen[-5:]}")


def test_post_and_delete_need_the_key(server):
    r = httpx.post(f"{server}/manipulators", json=SPLIT_DESIGN)
    assert r.status_code == 401 and r.json()["field"] == "Authorization"
    assert r.headers["www-authenticate"] == "Bearer"
    r = httpx.post(f"{server}/manipulators", json=SPLIT_DESIGN, headers={"Authorization": "Bearer wrong-key-0000"})
    assert r.status_code == 401
    default = httpx.get(f"{server}/manipulators").json()["manipulators"][0]
    assert httpx.delete(f"{server}/manipulators/{default['id']}").status_code == 401
    assert httpx.delete(f"{server}/manipulators/{default['id']}", headers=AUTH).status_code == 409  # the default
    assert httpx.get(f"{server}/manipulators").status_code == 200  # reads stay open
    unknown = f"{server}/manipulators/0123456789abcdef"
    for almost in (f"Bearer {KEY}\xa0".encode("latin-1"), f"Bearer  {KEY}", f"Bearer {KEY}x", f"Bearer\t{KEY}"):
        assert httpx.delete(unknown, headers={"Authorization": almost}).status_code == 401, almost
    for exact in (f"Bearer {KEY}", f"bearer {KEY}"):
        assert httpx.delete(unknown, headers={"Authorization": exact}).status_code == 404, exact


@pytest.mark.parametrize(
    ("body", "field"),
    [({**SPLIT_DESIGN, "proximal": [8, -1]}, "proximal"), ({**SPLIT_DESIGN, "resolution": 30}, "resolution"),
     ({**SPLIT_DESIGN, "kind": "hexapod"}, "kind"), ({**SPLIT_DESIGN, "resolution": "9"}, "resolution")],
)  # fmt: skip
def test_bad_designs_are_422_naming_the_field(server, body, field):
    r = httpx.post(f"{server}/manipulators", json=body, headers=AUTH)
    assert r.status_code == 422 and r.json()["field"].startswith(field), r.text


def test_register_build_and_answer_while_building(server):
    """While the second design builds, queries on the default design keep being answered (each
    200, with the engine's answer); the build lands with its figures and the design answers as
    the engine does. How much a build slows the queries is a timing claim, measured by
    benchmarks/registration_latency.py (README), not asserted here: a test must hold on a busy
    machine."""
    samples: list[tuple[float, int]] = []
    stop_load = threading.Event()
    body = {"points": _points(10, 1)}

    def load() -> None:
        with httpx.Client(base_url=server, timeout=10) as c:
            for _ in range(20):
                c.post("/feasible/point-to-point", json=body)  # warm
            while not stop_load.is_set():
                r = c.post("/feasible/point-to-point", json=body)
                samples.append((time.perf_counter(), r.status_code))
                time.sleep(0.002)  # a steady load that leaves the build some CPU on 2 cores

    loader = threading.Thread(target=load)
    loader.start()
    time.sleep(2.0)
    t_post = time.perf_counter()
    r = httpx.post(f"{server}/manipulators", json={**SPLIT_DESIGN, "resolution": SECOND_DEPTH}, headers=AUTH)
    assert r.status_code == 202, r.text
    mid = r.json()["id"]
    assert r.headers["location"] == f"/manipulators/{mid}"
    entry = _wait(server, mid)
    t_ready = time.perf_counter()
    stop_load.set()
    loader.join()
    assert entry["status"] == "ready", entry
    assert entry["build"]["aspects"] > 0 and entry["build"]["cells_evaluated"] > 0
    assert any(t_post <= t <= t_ready for t, _ in samples) and {s for _, s in samples} == {200}

    # its answers are the engine's for that design; the default design's are the paper's
    second = build_model(design_from_dict(SPLIT_DESIGN), SECOND_DEPTH)
    default = build_model(paper_design(), DEFAULT_DEPTH)
    differ = 0
    for seed in range(6):
        pts = _points(8, seed)
        got = httpx.post(f"{server}/manipulators/{mid}/feasible/point-to-point", json={"points": pts}).json()
        assert got == point_to_point(second, pts)
        base = httpx.post(f"{server}/feasible/point-to-point", json={"points": pts}).json()
        assert base == point_to_point(default, pts)
        differ += got != base
    assert differ > 0  # two different robots really answered
    again = httpx.post(f"{server}/manipulators", json={**SPLIT_DESIGN, "resolution": SECOND_DEPTH}, headers=AUTH)
    assert again.status_code == 200 and again.json()["id"] == mid  # idempotent
    regions = httpx.get(f"{server}/manipulators/{mid}/regions", params={"kind": "t-connected"}).json()
    assert len(regions["features"]) == len(second.aspects)


def test_queue_bound_conflict_and_delete(server):
    r = httpx.post(f"{server}/manipulators", json=HEAVY, headers=AUTH)
    assert r.status_code == 202, r.text
    mid = r.json()["id"]
    busy = httpx.post(f"{server}/manipulators", json={**HEAVY, "resolution": 10}, headers=AUTH)
    assert busy.status_code == 429 and int(busy.headers["retry-after"]) > 0, busy.text
    early = httpx.post(f"{server}/manipulators/{mid}/feasible/point-to-point", json={"points": [[3, 6]]})
    assert early.status_code == 409 and "retry-after" in early.headers
    assert early.headers["content-type"] == "application/problem+json"
    assert httpx.delete(f"{server}/manipulators/{mid}", headers=AUTH).status_code == 204
    assert httpx.get(f"{server}/manipulators/{mid}").status_code == 404
    assert mid not in [e["id"] for e in httpx.get(f"{server}/manipulators").json()["manipulators"]]


def test_metrics_count_requests_and_builds(server):
    text = httpx.get(f"{server}/metrics").text
    assert 'feasibility_requests_total{method="POST",route="/feasible/point-to-point",status="200"}' in text
    assert 'feasibility_builds_total{status="ready"} 1.0' in text
    assert "feasibility_models_in_memory" in text


def test_registered_designs_survive_a_restart(server, cache):
    listed = httpx.get(f"{server}/manipulators").json()["manipulators"]
    mine = [e for e in listed if not e["default"]]
    assert len(mine) == 1
    proc, base = serve(_env(cache))
    try:
        after = {e["id"]: e for e in httpx.get(f"{base}/manipulators").json()["manipulators"]}
        assert after[mine[0]["id"]]["status"] == "ready"
        pts = _points(5, 9)
        r = httpx.post(f"{base}/manipulators/{mine[0]['id']}/feasible/point-to-point", json={"points": pts})
        assert r.json() == point_to_point(build_model(design_from_dict(SPLIT_DESIGN), SECOND_DEPTH), pts)
    finally:
        stop(proc)
