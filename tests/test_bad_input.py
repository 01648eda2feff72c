"""The bad-input catalogue over HTTP: each gets its documented 4xx with problem details,
and the next valid request is still answered correctly."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings
from region_engine.tasks.point_to_point import point_to_point

PROBLEM = "application/problem+json"
VALID = {"points": [[3.5, 8.0], [8.0, 3.0]]}
JSON = {"content-type": "application/json"}


def curve(**c):
    return json.dumps({"curve": c}).encode()


CATALOGUE = [
    ("malformed JSON", "/feasible/point-to-point", b'{"points": [[1, 2]', JSON, 422, "body"),
    ("trailing garbage", "/feasible/point-to-point", b'{"points": [[1, 2]]} x', JSON, 422, "body"),
    ("wrong content type", "/feasible/point-to-point", json.dumps(VALID).encode(), {"content-type": "text/plain"}, 415,
     "body"),
    ("no content type", "/feasible/point-to-point", json.dumps(VALID).encode(), {}, 415, "body"),
    ("10 MB body", "/feasible/point-to-point", b'{"points": [' + b"[1.0, 2.0], " * 900_000 + b"[1, 2]]}", JSON, 413,
     "body"),
    ("deeply nested", "/feasible/point-to-point", b'{"points": ' + b"[" * 100_000 + b"]" * 100_000 + b"}", JSON, 422,
     "body"),
    ("NaN literal", "/feasible/point-to-point", b'{"points": [[NaN, 1]]}', JSON, 422, "points.0.0"),
    ("Infinity literal", "/feasible/point-to-point", b'{"points": [[1, -Infinity]]}', JSON, 422, "points.0.1"),
    ("string for a number", "/feasible/point-to-point", b'{"points": [["one", 2]]}', JSON, 422, "points.0.0"),
    ("3-D points", "/feasible/point-to-point", b'{"points": [[1, 2, 3]]}', JSON, 422, "points.0"),
    ("10,001 points", "/feasible/point-to-point", json.dumps({"points": [[3.5, 8.0]] * 10_001}).encode(), JSON, 413,
     "points"),
    ("not UTF-8", "/feasible/point-to-point", b'{"points": "\xff\xfe"}', JSON, 422, "body"),
    ("__class__", "/feasible/continuous", curve(type="parametric", x="t.__class__", y="t"), JSON, 422, "curve.x"),
    ("import", "/feasible/continuous", curve(type="parametric", x="import os", y="t"), JSON, 422, "curve.x"),
    ("__import__", "/feasible/continuous", curve(type="parametric", x="t", y="__import__('os')"), JSON, 422,
     "curve.y"),
    ("exp(exp(exp(t)))", "/feasible/continuous", curve(type="parametric", x="exp(exp(exp(t)))", y="t"), JSON, 422,
     "curve.x"),
    ("1/0", "/feasible/continuous", curve(type="parametric", x="t", y="1/0"), JSON, 422, "curve.y"),
    ("200 nested parentheses", "/feasible/continuous", curve(type="parametric", x="(" * 200 + "t" + ")" * 200,
     y="t"), JSON, 422, "curve.x"),
    ("200 nested signs", "/feasible/continuous", curve(type="parametric", x="t", y="-(" * 200 + "t" + ")" * 200),
     JSON, 422, "curve.y"),
    ("900 signs", "/feasible/continuous", curve(type="parametric", x="-" * 900 + "t", y="t"), JSON, 422, "curve.x"),
    ("brackets in a string", "/feasible/continuous", curve(type="parametric", x="[" * 40 + "t", y="t"), JSON, 422,
     "curve.x"),
    ("sqrt(-1)", "/feasible/continuous", curve(type="parametric", x="sqrt(-1)", y="t"), JSON, 422, "curve.x"),
    ("zero radius", "/feasible/continuous", curve(type="arc", center=[3, 8], radius=0, start_angle=0, end_angle=1),
     JSON,
     422, "curve.radius"),
    ("repeated vertices only", "/feasible/continuous", curve(type="polyline", points=[[3, 8], [3, 8], [3, 8]]), JSON,
     422, "curve.points"),
    ("huge coordinate", "/feasible/continuous", curve(type="segment", start=[0, 0], end=[1e300, 0]), JSON, 422,
     "curve.end.0"),
    ("unknown curve type", "/feasible/continuous", curve(type="clothoid"), JSON, 422, "curve"),
    ("extra field", "/feasible/point-to-point", b'{"points": [[1, 2]], "speed": 3}', JSON, 422, "speed"),
]  # fmt: skip


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with TestClient(create_app(Settings(cache_dir=tmp_path_factory.mktemp("cache")))) as c:
        yield c


@pytest.mark.parametrize(
    ("name", "url", "body", "headers", "status", "field"), CATALOGUE, ids=[c[0] for c in CATALOGUE]
)
def test_bad_input(client, name, url, body, headers, status, field):
    r = client.post(url, content=body, headers=headers)
    assert r.status_code == status, r.text[:300]
    assert r.headers["content-type"] == PROBLEM
    p = r.json()
    assert p["status"] == status and p["field"] == field and p["detail"] and p["title"] and p["type"]
    after = client.post("/feasible/point-to-point", json=VALID)
    model = client.app.app.state.registry.default_service.model
    assert after.status_code == 200 and after.json() == json.loads(json.dumps(point_to_point(model, VALID["points"])))


def test_repeated_vertices_among_others_are_harmless(client):
    a = client.post(
        "/feasible/continuous", json={"curve": {"type": "polyline", "points": [[3.5, 8], [3.5, 8], [1, 10]]}}
    )
    b = client.post("/feasible/continuous", json={"curve": {"type": "segment", "start": [3.5, 8], "end": [1, 10]}})
    assert a.status_code == b.status_code == 200
    assert a.json()["feasible"] == b.json()["feasible"] and a.json()["aspect"] == b.json()["aspect"]


@pytest.mark.parametrize(("url", "status"), [("/regions", 405), ("/health", 405), ("/no/such/route", 404)])
def test_a_post_where_no_route_takes_one_is_the_routers_answer(client, url, status):
    """Without a JSON content type, a POST to a GET-only route is 405 and to no route 404 (the
    router's problem documents), not 415: the media type matters only where a body is read."""
    r = client.post(url, content=b"x", headers={"content-type": "text/plain"})
    assert r.status_code == status and r.headers["content-type"] == PROBLEM
    assert client.post("/feasible/point-to-point", content=b"x").status_code == 415


@pytest.mark.parametrize(
    ("method", "url", "allow"),
    [("TRACE", "/health", "GET"), ("DELETE", "/regions", "GET"), ("GET", "/feasible/point-to-point", "POST"),
     ("PUT", "/manipulators", "GET, POST"), ("PATCH", "/manipulators/0123456789abcdef", "GET, DELETE"),
     ("POST", "/manipulators/0123456789abcdef/regions/T1.vtu", "GET")],
)  # fmt: skip
def test_a_405_lists_every_method_of_the_resource(client, method, url, allow):
    """RFC 9110: a 405 carries Allow with the methods the target resource supports (a path
    served by one route per method lists them all)."""
    r = client.request(method, url, headers={"content-type": "text/plain"})
    assert r.status_code == 405 and r.headers["content-type"] == PROBLEM
    assert r.headers["allow"] == allow
