"""A default design whose start-up build failed (here: its build process killed) is built again
when its JSON is POSTed to /manipulators (202, in its one entry), and the default routes serve
the model once it is ready; no restart, no second entry."""

from __future__ import annotations

import time

from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings
from region_engine import build_model, paper_design
from region_engine.tasks.point_to_point import point_to_point

DEPTH = 6
POINTS = [[3.0, 6.0], [4.0, 5.0], [8.0, 3.0], [-2.0, 9.0], [0.5, 10.0]]


def _until(check, timeout: float = 90.0, what: str = "in time"):
    deadline = time.monotonic() + timeout
    while (got := check()) is None:
        assert time.monotonic() < deadline, what
        time.sleep(0.02)
    return got


def test_a_failed_start_up_build_of_the_default_is_retried_by_posting_it(tmp_path):
    app = create_app(Settings(cache_dir=tmp_path, resolution=DEPTH, wait_for_model=False))
    with TestClient(app) as c:
        registry = app.app.state.registry
        mid = registry.default_id
        # the start-up build's process killed (the OOM killer, an operator): the build fails
        _, proc = _until(lambda: registry._procs.get(mid), what="no start-up build process")
        proc.kill()
        failed = _until(lambda: r if (r := c.get("/ready")).json().get("state") == "failed" else None)
        assert failed.status_code == 503 and "exited (-9)" in failed.json()["detail"], failed.text
        q = c.post("/feasible/point-to-point", json={"points": POINTS})
        assert q.status_code == 503 and q.json()["type"].endswith("/build-failed"), q.text

        design = {**paper_design().describe(), "resolution": DEPTH}
        r = c.post("/manipulators", json=design)
        assert r.status_code == 202 and r.headers["location"] == f"/manipulators/{mid}", r.text
        body = r.json()
        assert body["id"] == mid and body["default"] and body["status"] in ("queued", "building"), body
        assert body["reason"] is None
        again = c.post("/manipulators", json=design)  # while it builds: the same build, not another
        assert again.status_code == 202 and again.json()["id"] == mid and again.json()["status"] != "failed"

        ready = _until(lambda: r if (r := c.get("/ready")).status_code == 200 else None)
        assert ready.json()["source"] == "built", ready.text
        expected = point_to_point(build_model(paper_design(), DEPTH), POINTS)
        assert c.post("/feasible/point-to-point", json={"points": POINTS}).json() == expected
        assert c.post(f"/manipulators/{mid}/feasible/point-to-point", json={"points": POINTS}).json() == expected
        listed = c.get("/manipulators").json()["manipulators"]
        assert [e["id"] for e in listed].count(mid) == 1 and listed[0]["id"] == mid and listed[0]["default"]
        assert listed[0]["status"] == "ready" and registry.get(mid) is registry.default
        done = c.post("/manipulators", json=design)
        assert done.status_code == 200 and done.json()["status"] == "ready"  # ready: nothing to rebuild
        assert c.delete(f"/manipulators/{mid}").status_code == 409  # still the default design
