"""The ASGI fast lane (app/routes/fast_lane.py) answers small point-to-point tasks as the router would,
and hands everything else to the router unchanged."""

from __future__ import annotations

import asyncio
import importlib
import re
import time

import numpy as np
import orjson
import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.registry.service import Service
from app.routes.fast_lane import ROUTES, FastLane
from app.routes.feasibility import INLINE_POINTS
from app.settings import Settings
from region_engine import build_model, paper_design
from region_engine.tasks import lookup
from region_engine.tasks.point_to_point import point_to_point
from region_engine.tasks.warm import warm, warmed

PROBLEM = "application/problem+json"
p2p = importlib.import_module("region_engine.tasks.point_to_point")  # the package re-exports the function


def _call(lane: FastLane, path: str, chunks: list[bytes], method: str = "POST") -> tuple[dict, list[dict]]:
    scope = {"type": "http", "method": method, "path": path}
    messages = [{"type": "http.request", "body": c, "more_body": i < len(chunks) - 1} for i, c in enumerate(chunks)]
    sent: list[dict] = []

    async def receive() -> dict:
        return messages.pop(0) if messages else {"type": "http.disconnect"}

    async def send(message: dict) -> None:
        sent.append(message)

    asyncio.run(lane(scope, receive, send))
    return scope, sent


def test_lane_answers_or_hands_the_request_over_with_its_body():
    seen: list[tuple[str, bytes]] = []

    async def router(scope: dict, receive, send) -> None:
        body = b""
        while True:
            m = await receive()
            body += m.get("body", b"")
            if not m.get("more_body"):
                break
        seen.append((scope["path"], body))
        await send({"type": "http.response.start", "status": 418, "headers": []})

    def answer(mid: str | None, raw: bytes) -> bytes | None:
        if raw == b"boom":
            raise ValueError("an engine error: the router maps it")
        return None if raw == b"large" else orjson.dumps({"mid": mid, "raw": raw.decode()})

    lane = FastLane(router, answer)
    scope, sent = _call(lane, "/feasible/point-to-point", [b"ab", b"c"])
    assert sent[0]["status"] == 200 and orjson.loads(sent[1]["body"]) == {"mid": None, "raw": "abc"}
    assert dict(sent[0]["headers"]) == {
        b"content-type": b"application/json",
        b"content-length": b"%d" % len(sent[1]["body"]),
    }
    assert scope["route"] is ROUTES[0] and not seen  # labelled as the router would; the router not called
    mid = "0123456789abcdef"
    scope, sent = _call(lane, f"/manipulators/{mid}/feasible/point-to-point", [b"x"])
    assert orjson.loads(sent[1]["body"])["mid"] == mid and scope["route"] is ROUTES[1]
    for path, chunks, method in (
        ("/feasible/point-to-point", [b"la", b"rge"], "POST"),  # answer None: a large task
        ("/feasible/point-to-point", [b"boom"], "POST"),  # answer raised
        ("/manipulators/0123/feasible/point-to-point", [b"x"], "POST"),  # not an id: the router's 422
        ("/manipulators/0123456789ABCDEF/feasible/point-to-point", [b"x"], "POST"),
        ("/feasible/continuous", [b"x"], "POST"),
        ("/feasible/point-to-point", [b""], "GET"),
    ):
        seen.clear()
        scope, sent = _call(lane, path, chunks, method)
        assert seen == [(path, b"".join(chunks))] and sent[0]["status"] == 418 and "route" not in scope


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    app = create_app(Settings(cache_dir=tmp_path_factory.mktemp("cache"), max_points=1000))
    with TestClient(app) as c:
        yield c


def test_lane_answers_are_the_engines(client):
    """The lane on the compiled path (the model warm) against the vectorised engine."""
    model = client.app.app.state.registry.default_service.model
    warm(model)
    default_id = client.app.app.state.registry.default_id
    lo, hi = model.box
    rng = np.random.default_rng(3)
    kinds = set()
    for trial in range(40):
        k = int(rng.integers(1, 12)) if trial % 10 else INLINE_POINTS + 20  # the last: the router's path
        pts = np.round(lo + (hi - lo) * rng.random((k, 2)), 4).tolist()
        path = "/feasible/point-to-point" if trial % 2 else f"/manipulators/{default_id}/feasible/point-to-point"
        r = client.post(path, json={"points": pts})
        assert r.status_code == 200 and r.headers["content-type"] == "application/json"
        assert r.content == orjson.dumps(point_to_point(model, pts))
        assert r.content == orjson.dumps(p2p._point_to_point(model, np.asarray(pts), None))
        assert int(r.headers["content-length"]) == len(r.content) and "server-timing" in r.headers
        kinds.add(r.json()["feasible"])
    assert kinds == {True, False}
    home = client.get("/manipulator").json()["home"]
    r = client.post("/feasible/point-to-point", json={"points": [home["point"]], "start": {"joints": home["joints"]}})
    assert r.content == orjson.dumps(point_to_point(model, [home["point"]], start=home["joints"]))


@pytest.mark.parametrize(
    ("path", "body", "status", "field"),
    [
        ("/feasible/point-to-point", b'{"points": [[1, 2]', 422, "body"),
        ("/feasible/point-to-point", b'{"points": [[1, 2, 3]]}', 422, "points.0"),
        ("/feasible/point-to-point", b'{"points": [[1, 2]], "extra": 1}', 422, "extra"),
        ("/feasible/point-to-point", b'{"points": []}', 422, "points"),
        ("/feasible/point-to-point", b'{"points": [[1, 2]], "start": {"joints": [1]}}', 422, "start.joints"),
        ("/feasible/point-to-point", orjson.dumps({"points": [[1, 2]] * 1001}), 413, "points"),
        ("/manipulators/0123456789abcdef/feasible/point-to-point", b'{"points": [[1, 2]]}', 404, "id"),
        ("/manipulators/0123/feasible/point-to-point", b'{"points": [[1, 2]]}', 422, None),
    ],
)
def test_what_the_lane_cannot_answer_gets_the_routers_problem(client, path, body, status, field):
    r = client.post(path, content=body, headers={"content-type": "application/json"})
    assert r.status_code == status and r.headers["content-type"] == PROBLEM, r.text
    if field is not None:
        assert r.json()["field"] == field, r.json()


def test_metrics_count_the_lanes_answers_under_the_route(client):
    def count() -> float:
        text = client.get("/metrics").text
        line = r'feasibility_requests_total\{method="POST",route="/feasible/point-to-point",status="200"\} (\S+)'
        m = re.search(line, text)
        return float(m.group(1)) if m else 0.0

    before = count()
    for _ in range(3):
        assert client.post("/feasible/point-to-point", json={"points": [[3.5, 8.0]]}).status_code == 200
    assert count() == before + 3


def test_ready_says_when_the_small_task_path_is_compiled(client):
    deadline = time.monotonic() + 60
    while not client.get("/ready").json()["small_tasks_compiled"]:
        assert time.monotonic() < deadline, "the background warm-up never finished"
        time.sleep(0.05)
    model = client.app.app.state.registry.default_service.model
    assert warmed(model) and lookup.table(model) is not None


def test_a_service_warms_at_its_first_query_not_when_created(tmp_path):
    """A registered design's model lands while other requests are served: its table is built
    when it is first queried (in the background), not then."""
    model = build_model(paper_design(), depth=6)
    service = Service(model, Settings(cache_dir=tmp_path), "built", [], 0.0)
    assert not warmed(model) and not service.ready()["small_tasks_compiled"]
    service.warm_soon()
    warm(model)  # waits for the background warm-up
    assert warmed(model) and service.ready()["small_tasks_compiled"]
