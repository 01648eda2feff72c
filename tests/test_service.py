"""In-process tests of the HTTP layer (FastAPI TestClient): contract, GeoJSON, errors."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema_rs
import numpy as np
import pytest
import shapely
from conftest import SPLIT_DESIGN
from fastapi.testclient import TestClient
from shapely.geometry import shape

from app.cli import openapi_document
from app.main import create_app
from app.settings import Settings
from region_engine import PAPER_DESIGN
from region_engine.tasks.continuous import continuous
from region_engine.tasks.curves import make_curve
from region_engine.tasks.point_to_point import point_to_point

ROOT = Path(__file__).resolve().parent.parent
PROBLEM = "application/problem+json"


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    app = create_app(Settings(cache_dir=tmp_path_factory.mktemp("cache"), max_points=10_000))
    with TestClient(app) as c:
        yield c


@pytest.fixture(scope="module")
def model(client):
    return client.app.app.state.registry.default_service.model


def test_health_ready_manipulator(client):
    assert client.get("/health").json() == {"status": "ok"}
    ready = client.get("/ready").json()
    assert ready["status"] == "ready" and ready["aspects"] == 9 and ready["regions"] == 2
    assert ready["cells_evaluated"] > 0 and ready["leaves"] > 0
    m = client.get("/manipulator").json()
    assert m["design"]["proximal"] == [8, 8] and m["working_modes"] == ["++", "+-", "-+", "--"]
    assert "longitude" in m["sign_conventions"]["coordinates"]
    assert m["joints"][0]["name"] == "theta1" and m["limits"]["max_points"] == 10_000
    home = m["home"]
    assert home["aspect"] == "T7"  # the largest aspect
    check = client.post(
        "/feasible/point-to-point", json={"points": [home["point"]], "start": {"joints": home["joints"]}}
    )
    assert check.status_code == 200 and check.json()["witnesses"][0]["aspect"] == "T7"


def test_ready_is_503_without_a_model():
    app = create_app(Settings(cache_dir=None))
    c = TestClient(app)  # no lifespan: the model is never loaded
    r = c.get("/ready")
    assert r.status_code == 503 and r.headers["content-type"] == PROBLEM
    assert r.json()["status"] == 503


def test_point_to_point_matches_the_engine(client, model):
    pts = [[3.5, 8.0], [1.0, 10.0], [8.0, 3.0], [5.0, 2.0]]
    r = client.post("/feasible/point-to-point", json={"points": pts})
    assert r.status_code == 200
    assert r.json() == json.loads(json.dumps(point_to_point(model, pts)))
    body = r.json()
    assert set(body) == {"feasible", "region", "witnesses", "branch_changes", "total_branch_changes", "diagnostics"}
    for pair in body["branch_changes"]:
        for ch in pair["changes"]:
            assert set(ch) == {"leg", "from", "to", "via"}


def test_point_to_point_with_start(client, model):
    pts = [[3.5, 8.0], [1.0, 10.0]]
    first = client.post("/feasible/point-to-point", json={"points": pts}).json()
    joints = first["witnesses"][0]["joints"]
    r = client.post("/feasible/point-to-point", json={"points": pts, "start": {"joints": joints}})
    assert r.status_code == 200 and np.allclose(r.json()["witnesses"][0]["joints"], joints)
    bad = client.post("/feasible/point-to-point", json={"points": pts, "start": {"joints": [3.0, 0.1]}})
    assert bad.status_code == 422 and bad.json()["field"] == "start.joints"


def test_infeasible_is_a_normal_answer(client):
    r = client.post("/feasible/point-to-point", json={"points": [[3.5, 8.0], [100.0, 100.0]]})
    assert r.status_code == 200
    assert r.json()["feasible"] is False and r.json()["diagnostics"]["outside_workspace"] == [1]


RPR = {"kind": "3-RPR", "bases": [[0, 0], [15.91, 0], [0, 10]], "platform": [[0, 0], [17.04, 0], [13.2364, 16.0967]],
       "leg_limits": [[10, 32], [10, 32], [10, 32]]}  # fmt: skip


@pytest.mark.parametrize(
    ("schema", "body", "valid"),
    [("PointToPointRequest", {"points": [[0.0]]}, False), ("PointToPointRequest", {"points": [[3.5, 8.0]]}, True),
     ("PointToPointRequest", {"points": [[3.5, 8.0, 0.0, 1.0]]}, False),
     ("PointToPointRequest", {"points": [[3.5, 8.0]], "start": {"joints": [1.0]}}, False),
     ("DesignRegistration", {}, False), ("DesignRegistration", {**PAPER_DESIGN, "resolution": 9}, True),
     ("DesignRegistration", {**PAPER_DESIGN, "resolution": 13}, False), ("DesignRegistration", RPR, True),
     ("DesignRegistration", {**RPR, "resolution": 9}, False),  # a 3-DOF tree: at most depth 8
     ("DesignRegistration", {k: v for k, v in RPR.items() if k != "kind"}, False),  # a five-bar without kind
     ("DesignRegistration", {**PAPER_DESIGN, "proximl": [8, 8]}, False)],
)  # fmt: skip
def test_the_openapi_document_refuses_what_the_server_refuses(schema, body, valid):
    """A generated client must not send what the server refuses: the schema says so first
    (checked with jsonschema-rs, schemathesis' validator)."""
    doc = openapi_document(create_app(Settings(cache_dir=None)))
    root = {"$schema": "https://json-schema.org/draft/2020-12/schema", "components": doc["components"],
            "$ref": f"#/components/schemas/{schema}"}  # fmt: skip
    assert jsonschema_rs.validator_for(root).is_valid(body) == valid


@pytest.mark.parametrize(
    "curve",
    [
        {"type": "segment", "start": [3.5, 8], "end": [1, 10]},
        {"type": "polyline", "points": [[3.5, 8], [4, 9], [2, 10]]},
        {"type": "arc", "center": [3.5, 6], "radius": 3, "start_angle": 0, "end_angle": 3},
        {"type": "bezier", "control_points": [[2, 8], [4, 11], [6, 6]]},
        {"type": "parametric", "x": "3.5 + 2*cos(2*pi*t)", "y": "9 + sin(2*pi*t)"},
    ],
)
def test_continuous_matches_the_engine(client, model, curve):
    r = client.post("/feasible/continuous", json={"curve": curve, "samples": 5})
    assert r.status_code == 200
    assert r.json() == json.loads(json.dumps(continuous(model, make_curve(curve), samples=5)))
    assert len(r.json()["witnesses"]) == 5


def _features(client, **params):
    r = client.get("/regions", params=params)
    assert r.status_code == 200 and r.headers["content-type"] == "application/geo+json"
    body = r.json()
    assert body["type"] == "FeatureCollection"
    return body["features"]


def test_geojson_geometry_is_valid_wound_and_measured(client, model):
    feats = _features(client)
    ids = [f["id"] for f in feats]
    assert ids == ["W", "N1", "N2"] + [f"T{i}" for i in range(1, 10)]
    for f in feats:
        geom = shape(f["geometry"])
        assert geom.geom_type in ("Polygon", "MultiPolygon") and geom.is_valid
        for poly in getattr(geom, "geoms", [geom]):
            assert poly.exterior.is_ccw
            assert all(not ring.is_ccw for ring in poly.interiors)
        p = f["properties"]
        assert abs(geom.area - p["area"]) <= 1e-8 * p["area"]
        assert p["area_inner"] <= p["area"] <= p["area_outer"]
    by_id = {f["id"]: f for f in feats}
    for n in ("N1", "N2"):
        union = shapely.union_all([shape(by_id[t]["geometry"]) for t in by_id[n]["properties"]["aspects"]])
        assert union.symmetric_difference(shape(by_id[n]["geometry"])).area < 1e-6
        for t in by_id[n]["properties"]["aspects"]:
            assert by_id[t]["properties"]["region"] == n
            assert by_id[t]["properties"]["det_a_sign"] == by_id[n]["properties"]["det_a_sign"]


def test_geojson_kinds_bounds_and_single_features(client):
    assert [f["id"] for f in _features(client, kind="workspace")] == ["W"]
    assert [f["properties"]["kind"] for f in _features(client, kind="n-connected")] == ["n-connected"] * 2
    inner = {f["id"]: shape(f["geometry"]).area for f in _features(client, bound="inner")}
    outer = {f["id"]: shape(f["geometry"]).area for f in _features(client, bound="outer")}
    assert all(inner[k] < outer[k] for k in inner)
    r = client.get("/regions/T2", params={"bound": "outer"})
    assert r.status_code == 200 and r.json()["id"] == "T2"
    assert abs(shape(r.json()["geometry"]).area - r.json()["properties"]["area_outer"]) < 1e-8
    missing = client.get("/regions/T99")
    assert missing.status_code == 404 and missing.headers["content-type"] == PROBLEM
    assert client.get("/regions", params={"kind": "planet"}).status_code == 422


CASES = [
    ("post", "/feasible/point-to-point", {"points": []}, 422, "points"),
    ("post", "/feasible/point-to-point", {"points": [[1, 2, 3]]}, 422, "points.0"),
    ("post", "/feasible/point-to-point", {"points": [[1, "x"]]}, 422, "points.0.1"),
    ("post", "/feasible/point-to-point", {"points": "many"}, 422, "points"),
    ("post", "/feasible/point-to-point", {"pts": [[1, 2]]}, 422, "points"),
    ("post", "/feasible/point-to-point", {"points": [[1, 2]], "start": {"joints": [1]}}, 422, "start.joints"),
    ("post", "/feasible/continuous", {"curve": {"type": "spiral"}}, 422, "curve"),
    ("post", "/feasible/continuous", {"curve": {"type": "segment", "start": [1, 1], "end": [1, 1]}}, 422, "curve.end"),
    (
        "post",
        "/feasible/continuous",
        {"curve": {"type": "arc", "center": [0, 0], "radius": 0, "start_angle": 0, "end_angle": 1}},
        422,
        "curve.radius",
    ),
    (
        "post",
        "/feasible/continuous",
        {"curve": {"type": "parametric", "x": "__import__('os')", "y": "t"}},
        422,
        "curve.x",
    ),
    ("post", "/feasible/continuous", {"curve": {"type": "parametric", "x": "t", "y": "1/0"}}, 422, "curve.y"),
    ("post", "/feasible/continuous", {"curve": {"type": "parametric", "x": "t", "y": "t" * 2000}}, 422, "curve.y"),
    (
        "post",
        "/feasible/continuous",
        {"curve": {"type": "segment", "start": [0, 0], "end": [1, 1]}, "samples": 0},
        422,
        "samples",
    ),
]


@pytest.mark.parametrize(("method", "url", "body", "status", "field"), CASES)
def test_documented_errors_are_problem_details(client, method, url, body, status, field):
    r = getattr(client, method)(url, json=body)
    assert r.status_code == status and r.headers["content-type"] == PROBLEM
    p = r.json()
    assert p["status"] == status and p["title"] and p["detail"] and p["type"].startswith("https://")
    assert p["field"] == field
    ok = client.post("/feasible/point-to-point", json={"points": [[3.5, 8.0]]})
    assert ok.status_code == 200 and ok.json()["feasible"]


@pytest.mark.parametrize(
    ("content", "field"),
    [
        (b'{"points": [[1, NaN]]}', "points.0.1"),
        (b'{"points": [[1, Infinity]]}', "points.0.1"),
        (b'{"points": [[1', "body"),
        (b"[" * 5000 + b"]" * 5000, "body"),
        (b"", "body"),
    ],
)
def test_malformed_bodies(client, content, field):
    r = client.post("/feasible/point-to-point", content=content, headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM and r.json()["field"] == field


def test_too_many_points_is_413(tmp_path):
    with TestClient(create_app(Settings(cache_dir=tmp_path, max_points=50, resolution=8))) as c:
        r = c.post("/feasible/point-to-point", json={"points": [[3.5, 8.0]] * 51})
        assert r.status_code == 413 and r.json()["field"] == "points"
        poly = {"type": "polyline", "points": [[3.5, 8.0 + i * 1e-3] for i in range(51)]}
        r = c.post("/feasible/continuous", json={"curve": poly})
        assert r.status_code == 413 and r.json()["field"] == "curve.points"
        r = c.post("/feasible/point-to-point", content=b" " * 20_000_000, headers={"content-type": "application/json"})
        assert r.status_code == 413 and r.headers["content-type"] == PROBLEM
        assert c.post("/feasible/point-to-point", json={"points": [[3.5, 8.0]] * 50}).status_code == 200


def test_custom_design_serves_its_own_regions(tmp_path):
    design = tmp_path / "split.json"
    design.write_text(json.dumps(SPLIT_DESIGN))
    with TestClient(create_app(Settings(manipulator=design, cache_dir=tmp_path, resolution=10))) as c:
        assert c.get("/manipulator").json()["design"]["distal"] == [2, 2.5]
        feats = _features(c, kind="n-connected")
        assert len(feats) == 4
        assert c.get("/ready").json()["regions"] == 4


def test_committed_openapi_matches_the_app():
    committed = json.loads((ROOT / "openapi" / "openapi.json").read_text())
    assert openapi_document(create_app(Settings(cache_dir=None))) == committed, (
        "run: python -m app openapi --out openapi/openapi.json"
    )
    for path in ("/feasible/point-to-point", "/feasible/continuous"):
        responses = committed["paths"][path]["post"]["responses"]
        assert {"200", "413", "422"} <= set(responses)


@pytest.mark.parametrize(
    "path, body, field",
    [
        ("/feasible/point-to-point", {"points": [[3.5, 8.0], [3.5, 8.0, 0.0]]}, "points.1"),
        ("/feasible/continuous", {"curve": {"type": "parametric", "x": "t", "y": "t", "phi": "t"}}, "curve.phi"),
        ("/feasible/continuous", {"curve": {"type": "bezier", "control_points": [[1, 2], [1, 2, 3]]}},
         "curve.control_points.1"),
    ],
)  # fmt: skip
def test_three_coordinate_poses_on_the_five_bar_are_422(client, path, body, field):
    r = client.post(path, json=body)
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM and r.json()["field"] == field


@pytest.mark.parametrize(("url", "field"), [("/regions?phi=0.5", "phi"), ("/regions/W?projection=xy", "projection")])
def test_orientation_views_are_refused_for_the_five_bar(client, url, field):
    r = client.get(url)
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM and r.json()["field"] == field


def test_vtu_export_of_the_five_bar_is_quads(client, model, tmp_path):
    import meshio

    aspect = client.get("/regions/T7?bound=inner").json()
    r = client.get("/regions/T7.vtu")
    assert r.status_code == 200 and r.headers["content-type"] == "application/vnd.vtk.vtu"
    (tmp_path / "t7.vtu").write_bytes(r.content)
    mesh = meshio.read(tmp_path / "t7.vtu")
    assert mesh.cells[0].type == "quad" and np.all(mesh.points[:, 2] == 0)
    pts = mesh.points[mesh.cells[0].data][:, :, :2]
    areas = np.prod(pts.max(axis=1) - pts.min(axis=1), axis=1)
    assert len(areas) == int(np.count_nonzero(model.aspect_of[model.aspects[model.aspect_index("T7")].sheet] == 6))
    assert np.isclose(areas.sum(), aspect["properties"]["area_inner"], rtol=1e-6)
    assert set(mesh.cell_data["aspect"][0].tolist()) == {7}
