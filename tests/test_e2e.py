"""End to end: the real uvicorn server on a free loopback port, used as a client would."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import httpx
import pytest
from server import free_port, start, stop, wait_ready
from shapely.geometry import shape


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    port = free_port()
    proc = start({"FEASIBILITY_CACHE_DIR": str(cache)}, port)
    base = f"http://127.0.0.1:{port}"
    t0 = time.monotonic()
    ready = wait_ready(proc, base)
    yield base, ready, time.monotonic() - t0, cache
    assert stop(proc)


def test_every_endpoint_over_http(server):
    base, ready, _, _ = server
    assert ready["status"] == "ready" and ready["source"] == "built" and ready["aspects"] == 9
    with httpx.Client(base_url=base, timeout=30) as c:
        assert c.get("/health").json() == {"status": "ok"}
        assert c.get("/manipulator").json()["design"]["kind"] == "five-bar"
        r = c.post("/feasible/point-to-point", json={"points": [[3.5, 8], [1, 10], [8, 3]]})
        assert r.status_code == 200 and r.json()["feasible"] and r.json()["total_branch_changes"] == 1
        r = c.post("/feasible/continuous", json={"curve": {"type": "segment", "start": [3.5, 8], "end": [1, 10]}})
        assert r.status_code == 200 and r.json()["feasible"] and r.json()["aspect"] == "T1"
        r = c.get("/regions")
        assert r.status_code == 200 and r.headers["content-type"] == "application/geo+json"
        feats = r.json()["features"]
        assert len(feats) == 12 and all(shape(f["geometry"]).is_valid for f in feats)
        r = c.get("/regions/N2", params={"bound": "inner"})
        assert r.status_code == 200 and r.json()["properties"]["det_a_sign"] == "-"
        r = c.get("/regions/X1")
        assert r.status_code == 404 and r.headers["content-type"] == "application/problem+json"
        r = c.post("/feasible/point-to-point", content=b"not json", headers={"content-type": "application/json"})
        assert r.status_code == 422 and r.json()["field"] == "body"
        assert c.get("/ready").json()["geometry_ready"]


def test_restart_loads_the_cached_model(server):
    _, _, _, cache = server
    deadline = time.monotonic() + 60
    while not list(Path(cache).glob("model-*/meta.json")) and time.monotonic() < deadline:
        time.sleep(0.1)  # the first server saves in the background
    port = free_port()
    proc = start({"FEASIBILITY_CACHE_DIR": str(cache)}, port)
    try:
        ready = wait_ready(proc, f"http://127.0.0.1:{port}")
        assert ready["source"] == "cache" and ready["geometry_ready"]
        assert ready["startup_seconds"] < 1.0
    finally:
        assert stop(proc)


def test_bad_design_file_stops_start_up_with_a_message(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"kind": "five-bar", "bases": [[0, 0], [7, 0]], "proximal": [8, 8], "distal": [5, -5],
                               "joint_limits": [[0, 3], [0, 3]]}))  # fmt: skip
    proc = start({"FEASIBILITY_MANIPULATOR": str(bad), "FEASIBILITY_CACHE_DIR": str(tmp_path)}, free_port())
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0
    assert "distal.1" in err and "greater than 0" in err and "Traceback" not in err


def test_custom_design_over_http(tmp_path):
    design = tmp_path / "d.json"
    d = {"kind": "five-bar", "bases": [[0, 0], [6, 0]], "proximal": [7, 7], "distal": [4, 4],
         "joint_limits": [[0, 3.141592653589793], [0, 3.141592653589793]]}  # fmt: skip
    design.write_text(json.dumps(d))
    port = free_port()
    proc = start({"FEASIBILITY_MANIPULATOR": str(design), "FEASIBILITY_CACHE_DIR": str(tmp_path),
                  "FEASIBILITY_RESOLUTION": "9"}, port)  # fmt: skip
    try:
        wait_ready(proc, f"http://127.0.0.1:{port}")
        m = httpx.get(f"http://127.0.0.1:{port}/manipulator").json()
        assert m["design"]["bases"] == [[0, 0], [6, 0]] and m["resolution"]["depth"] == 9
    finally:
        assert stop(proc)


def test_sigterm_drains_in_flight_requests(tmp_path):
    """SIGTERM while a slow request runs: the request completes correctly, then a clean exit."""
    import threading

    from region_engine import build_model, paper_design
    from region_engine.tasks.point_to_point import point_to_point

    port = free_port()
    proc = start({"FEASIBILITY_CACHE_DIR": str(tmp_path), "FEASIBILITY_RESOLUTION": "10"}, port)
    base = f"http://127.0.0.1:{port}"
    wait_ready(proc, base)
    rng = __import__("numpy").random.default_rng(1)
    pts = rng.uniform([-6, -5], [13, 13], size=(10_000, 2)).tolist()
    answers: list[tuple[float, float, httpx.Response]] = []
    started: list[float] = []
    second = threading.Event()

    def slow() -> None:
        with httpx.Client(timeout=60) as client:
            for _ in range(500):  # back-to-back heavy requests until the drain: one is in flight at the signal
                t0 = time.monotonic()
                started.append(t0)
                if len(started) == 2:
                    second.set()
                try:
                    r = client.post(f"{base}/feasible/point-to-point", json={"points": pts})
                except httpx.TransportError:
                    return  # after the drain the server accepts nothing more
                answers.append((t0, time.monotonic(), r))

    t = threading.Thread(target=slow)
    t.start()
    # the signal a third of the way into the second request (the first one's duration tells how
    # long one takes here): not before the server has read it, whatever the machine's load
    assert second.wait(timeout=60)
    first_took = answers[0][1] - answers[0][0]
    time.sleep(max(0.0, started[1] + first_took / 3 - time.monotonic()))
    signalled = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    t.join(timeout=60)
    _, err = proc.communicate(timeout=30)
    straddling = [r for t0, t1, r in answers if t0 < signalled < t1]
    assert straddling, (
        f"no request was in flight at the signal: {[(a - signalled, b - signalled) for a, b, _ in answers]}"
    )
    r = straddling[0]
    assert r.status_code == 200
    expected = point_to_point(build_model(paper_design(), depth=10), pts)
    assert r.json()["feasible"] == expected["feasible"]
    assert r.json()["diagnostics"]["outside_workspace"] == expected["diagnostics"]["outside_workspace"]
    assert "Finished server process" in err and proc.returncode in (0, -signal.SIGTERM)
