"""The HTTP layer serving a Delta (examples/delta.json): poses [x, y, z] answered as the engine
answers them, wrong pose lengths named, pose axes x, y, z, horizontal slices (?z=) certified against
tests/reference_delta.py, volumes on features, phi refused on a Delta and z on a planar design,
parametric curves in x, y, z, hexahedra in the .vtu export."""

from __future__ import annotations

import io
import json
from pathlib import Path

import meshio
import numpy as np
import pytest
import reference_delta as ref
import shapely
from fastapi.testclient import TestClient
from shapely.geometry import shape

from app.main import create_app
from app.settings import Settings
from region_engine.tasks.continuous import continuous
from region_engine.tasks.curves import make_curve
from region_engine.tasks.point_to_point import point_to_point

DEPTH = 5
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "delta.json"
DESIGN = json.loads(EXAMPLE.read_text())


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    root = tmp_path_factory.mktemp("delta")
    app = create_app(Settings(manipulator=EXAMPLE, resolution=DEPTH, cache_dir=root / "cache"))
    with TestClient(app) as c:
        yield c


@pytest.fixture(scope="module")
def model(client):
    return client.app.app.state.registry.default_service.model


@pytest.fixture(scope="module")
def poses(model):
    """Centres of the largest inside cells of the two aspects."""
    out = []
    for a in model.aspects[:2]:
        tree = model.trees[a.sheet]
        cells = np.flatnonzero(model.aspect_of[a.sheet] == model.aspects.index(a))
        lo, hi = tree.bounds(cells[np.argmax(tree.volume(cells))][None])
        out.append((0.5 * (lo + hi))[0].tolist())
    return out


def test_example_is_the_issue_s_design():
    assert DESIGN == ref.DELTA


def test_point_to_point_matches_the_engine(client, model, poses):
    x, y, z = poses[0]
    for pts in ([poses[0], [x + 0.01, y, z - 0.01]], poses, [poses[0], [5.0, 5.0, 5.0]]):
        r = client.post("/feasible/point-to-point", json={"points": pts})
        assert r.status_code == 200, r.text
        assert r.json() == json.loads(json.dumps(point_to_point(model, pts)))
    first = client.post("/feasible/point-to-point", json={"points": [poses[0], poses[0]]}).json()
    assert first["feasible"] and len(first["witnesses"][0]["joints"]) == 3
    w = first["witnesses"][0]
    sign = ref.exact_sign(DESIGN, np.asarray([w["point"]]), w["working_mode"])[0]
    assert sign == (1 if w["det_a_sign"] == "+" else -1)


def test_continuous_matches_the_engine(client, model, poses):
    x, y, z = poses[0]
    curves = [
        {"type": "segment", "start": [x, y, z], "end": [x + 0.05, y - 0.05, z + 0.05]},
        {"type": "parametric", "x": f"{x} + 0.05*cos(t)", "y": f"{y} + 0.05*sin(t)", "z": f"{z} - 0.05*t"},
        {"type": "segment", "start": [x, y, z], "end": [x, y, 0.0]},
    ]
    for spec in curves:
        r = client.post("/feasible/continuous", json={"curve": spec, "samples": 5})
        assert r.status_code == 200, r.text
        engine = continuous(model, make_curve(spec, dim=3, axes=("x", "y", "z")), samples=5)
        assert r.json() == json.loads(json.dumps(engine))


@pytest.mark.parametrize(
    "path, body, field",
    [
        ("/feasible/point-to-point", {"points": [[0.0, 0.0, -0.4], [0.0, 0.0]]}, "points.1"),
        ("/feasible/point-to-point", {"points": [[0.0, 0.0]]}, "points.0"),
        ("/feasible/continuous", {"curve": {"type": "segment", "start": [0, 0], "end": [0, 0, -0.4]}}, "curve.start"),
        ("/feasible/continuous", {"curve": {"type": "parametric", "x": "t", "y": "t"}}, "curve.z"),
        ("/feasible/continuous", {"curve": {"type": "parametric", "x": "t", "y": "t", "phi": "t"}}, "curve.phi"),
    ],
)  # fmt: skip
def test_wrong_poses_are_422_naming_the_field(client, path, body, field):
    r = client.post(path, json=body)
    assert r.status_code == 422 and r.headers["content-type"] == "application/problem+json"
    assert r.json()["field"] == field
    if field.startswith("points"):
        assert "[x, y, z]" in r.json()["detail"]


def test_manipulator_describes_the_design(client):
    m = client.get("/manipulator").json()
    assert m["design"] == {**DESIGN, "base_angles": DESIGN["base_angles"]}
    assert m["pose"] == {"dim": 3, "axes": ["x", "y", "z"], "periodic": [False, False, False]}
    assert [j["name"] for j in m["joints"]] == ["theta1", "theta2", "theta3"]
    assert {j["unit"] for j in m["joints"]} == {"rad"}
    assert len(m["working_modes"]) == 8 and m["working_modes"][0] == "+++"


def test_slice_is_certified_and_features_carry_volumes(client, model):
    """Poses sampled in a z slice's inner polygons are valid with the aspect's det A sign by the
    reference; every feature has its volumes; the slice lies in the projection."""
    rng = np.random.default_rng(3)
    z = -0.45
    r = client.get(f"/regions?z={z}&kind=t-connected&bound=inner")
    assert r.status_code == 200
    cut = {f["id"]: f for f in r.json()["features"]}
    proj = {f["id"]: f for f in client.get("/regions?projection=xy&kind=t-connected&bound=outer").json()["features"]}
    assert set(cut) == set(proj) == {a.id for a in model.aspects}
    checked = 0
    for fid, f in cut.items():
        p = f["properties"]
        assert p["view"] == "slice" and p["z"] == z and "phi" not in p
        assert p["volume_inner"] <= p["volume"] <= p["volume_outer"]
        inner = shape(f["geometry"])
        if inner.is_empty:
            continue
        assert shape(proj[fid]["geometry"]).buffer(1e-6).contains(inner)
        lo_x, lo_y, hi_x, hi_y = inner.bounds
        xy = rng.uniform([lo_x, lo_y], [hi_x, hi_y], (3000, 2))
        xy = xy[shapely.contains_xy(inner, xy[:, 0], xy[:, 1])]
        pts = np.column_stack([xy, np.full(len(xy), z)])
        want = 1 if p["det_a_sign"] == "+" else -1
        assert (ref.exact_sign(DESIGN, pts, p["working_mode"]) == want).all()
        checked += len(pts)
    assert checked > 500
    whole = client.get("/regions").json()["features"]
    assert {f["properties"]["view"] for f in whole} == {"projection"}
    w = next(f for f in whole if f["id"] == "W")["properties"]
    assert w["volume"] == pytest.approx(model.volumes["workspace"]["estimate"])


@pytest.mark.parametrize(
    "query, field",
    [("phi=0.1", "phi"), ("z=5", "z"), ("z=-0.4&projection=xy", "projection")],
)
def test_bad_slices_are_422(client, query, field):
    r = client.get(f"/regions?{query}")
    assert r.status_code == 422 and r.json()["field"] == field


def test_z_on_a_planar_design_is_422(tmp_path):
    app = create_app(Settings(resolution=5, cache_dir=tmp_path / "cache"))  # the paper's five-bar
    with TestClient(app) as c:
        r = c.get("/regions?z=0.1")
        assert r.status_code == 422 and r.json()["field"] == "z"


def test_vtu_holds_hexahedra_of_the_inner_cells(client, model):
    a = model.aspects[0]
    r = client.get(f"/regions/{a.id}.vtu")
    assert r.status_code == 200
    path = Path(client.app.app.state.registry.default_service.settings.cache_dir) / "t.vtu"
    path.write_bytes(r.content)
    mesh = meshio.read(path)
    hexes = [c for c in mesh.cells if c.type == "hexahedron"]
    assert hexes and mesh.points.shape[1] == 3
    n = sum(len(c.data) for c in hexes)
    inside = int((model.aspect_of[a.sheet] == model.aspects.index(a)).sum())
    assert n == inside
    lo, hi = model.box
    assert (mesh.points >= lo - 1e-9).all() and (mesh.points <= hi + 1e-9).all()


def test_png_renders(client):
    r = client.get("/regions.png")
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    assert io.BytesIO(r.content).read(8) == b"\x89PNG\r\n\x1a\n"


def test_a_registered_delta_answers_under_its_id(tmp_path):
    """POST /manipulators with a Delta design (a resolution of its own): built in the registry's
    child process, described with its axes, and its answers those of the model built here."""
    import time

    from region_engine import build_model, design_from_dict

    app = create_app(Settings(cache_dir=tmp_path, resolution=5))  # the default five-bar beside it
    spec = {**DESIGN, "distal": 0.55}
    with TestClient(app) as c:
        r = c.post("/manipulators", json={**spec, "resolution": 4})
        assert r.status_code in (201, 202), r.text
        mid = r.json()["id"]
        deadline = time.monotonic() + 120
        while (entry := c.get(f"/manipulators/{mid}").json())["status"] not in ("ready", "failed"):
            assert time.monotonic() < deadline
            time.sleep(0.1)
        assert entry["status"] == "ready", entry
        m = c.get(f"/manipulators/{mid}/manipulator").json()
        assert m["pose"]["axes"] == ["x", "y", "z"] and m["design"]["distal"] == 0.55
        pts = [[0.0, 0.0, -0.45], [0.05, 0.0, -0.5]]
        got = c.post(f"/manipulators/{mid}/feasible/point-to-point", json={"points": pts}).json()
        assert got == json.loads(json.dumps(point_to_point(build_model(design_from_dict(spec), 4), pts)))
        bad = c.post(f"/manipulators/{mid}/feasible/point-to-point", json={"points": [[0.0, 0.0]]})
        assert bad.status_code == 422 and bad.json()["field"] == "points.0"
