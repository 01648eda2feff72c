"""The HTTP layer serving a 3-DOF design (the Innocenti 3-RPR): poses [x, y, phi] answered as
the engine answers them, wrong pose lengths named, the design described."""

from __future__ import annotations

import json

import meshio
import numpy as np
import pytest
import reference3 as ref
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings
from region_engine.tasks.continuous import continuous
from region_engine.tasks.curves import make_curve
from region_engine.tasks.point_to_point import point_to_point

DEPTH = 6


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    root = tmp_path_factory.mktemp("rpr")
    design = root / "innocenti.json"
    design.write_text(json.dumps(ref.INNOCENTI_3RPR))
    app = create_app(Settings(manipulator=design, resolution=DEPTH, cache_dir=root / "cache"))
    with TestClient(app) as c:
        yield c


@pytest.fixture(scope="module")
def model(client):
    return client.app.app.state.registry.default_service.model


@pytest.fixture(scope="module")
def poses(model):
    """Centres of the largest inside cells of two aspects (reachable poses), and one far outside."""
    import numpy as np

    out = []
    for a in model.aspects[:2]:
        tree = model.trees[a.sheet]
        cells = np.flatnonzero(model.aspect_of[a.sheet] == model.aspects.index(a))
        lo, hi = tree.bounds(cells[np.argmax(tree.volume(cells))][None])
        out.append((0.5 * (lo + hi))[0].tolist())
    return out


def _same(answer, engine):
    assert answer == json.loads(json.dumps(engine))


def test_point_to_point_matches_the_engine(client, model, poses):
    x, y, phi = poses[0]
    tasks = [[poses[0], [x, y, phi + 2 * 3.141592653589793]], poses, [poses[0], [500.0, 500.0, 0.0]]]
    answers = []
    for pts in tasks:
        r = client.post("/feasible/point-to-point", json={"points": pts})
        assert r.status_code == 200
        _same(r.json(), point_to_point(model, pts))
        answers.append(r.json())
    first = answers[0]
    assert first["feasible"] and len(first["witnesses"][0]["joints"]) == 3
    assert first["witnesses"][0]["working_mode"] == ""
    # the same pose a full turn later is the same pose (periodic phi): the same aspect
    assert first["witnesses"][1]["aspect"] == first["witnesses"][0]["aspect"]
    assert answers[2]["feasible"] is False and answers[2]["diagnostics"]["outside_workspace"] == [1]


def test_continuous_matches_the_engine(client, model, poses):
    x, y, phi = poses[0]
    curves = [
        {"type": "segment", "start": [x, y, phi], "end": [x + 0.5, y - 0.5, phi + 0.2]},
        {"type": "polyline", "points": [[x, y, phi], [x + 0.3, y, phi], [x + 0.3, y + 0.3, phi - 0.1]]},
        {"type": "parametric", "x": f"{x} + 0.5*cos(t)", "y": f"{y} + 0.5*sin(t)", "phi": f"{phi} + 0.1*t"},
        {"type": "segment", "start": [x, y, phi], "end": [500.0, 500.0, phi]},
    ]
    for spec in curves:
        r = client.post("/feasible/continuous", json={"curve": spec, "samples": 5})
        assert r.status_code == 200, r.text
        _same(r.json(), continuous(model, make_curve(spec, dim=3), samples=5))
    assert r.json()["feasible"] is False  # the last one leaves the workspace


@pytest.mark.parametrize(
    "path, body, field",
    [
        ("/feasible/point-to-point", {"points": [[1.0, 2.0, 0.0], [1.0, 2.0]]}, "points.1"),
        ("/feasible/point-to-point", {"points": [[1.0, 2.0]]}, "points.0"),
        ("/feasible/continuous", {"curve": {"type": "segment", "start": [1, 2], "end": [1, 2, 0]}}, "curve.start"),
        ("/feasible/continuous", {"curve": {"type": "polyline", "points": [[1, 2, 0], [1, 2, 0, 1]]}},
         "curve.points.1"),
        ("/feasible/continuous", {"curve": {"type": "parametric", "x": "t", "y": "t"}}, "curve.phi"),
    ],
)  # fmt: skip
def test_wrong_pose_lengths_are_422_naming_the_field(client, path, body, field):
    r = client.post(path, json=body)
    assert r.status_code == 422 and r.headers["content-type"] == "application/problem+json"
    assert r.json()["field"] == field


def test_manipulator_describes_the_design(client, model):
    m = client.get("/manipulator").json()
    assert m["design"]["kind"] == "3-RPR" and m["design"]["bases"][1] == [15.91, 0]
    assert [j["name"] for j in m["joints"]] == ["rho1", "rho2", "rho3"]
    assert [j["limits"] for j in m["joints"]] == [[10, 32]] * 3
    assert m["working_modes"] == [""]
    assert m["pose"] == {"dim": 3, "axes": ["x", "y", "phi"], "periodic": [False, False, True]}
    assert len(m["workspace_box"][0]) == 3 and len(m["resolution"]["smallest_cell"]) == 3
    assert {j["unit"] for j in m["joints"]} == {"length (the design's unit)"}  # leg lengths, not angles
    conventions = m["sign_conventions"]  # the 3-RPR's, not the five-bar's elbows
    assert "B_i - A_i" in conventions["det_a_sign"] and "elbow" not in json.dumps(conventions)
    home = m["home"]
    check = client.post(
        "/feasible/point-to-point", json={"points": [home["point"]], "start": {"joints": home["joints"]}}
    )
    assert check.status_code == 200 and check.json()["witnesses"][0]["aspect"] == home["aspect"]


def test_a_model_without_aspects_answers_infeasible_with_the_reason(tmp_path):
    """Collinear bases (allowed) leave this 3-RPR no certified inside cell at depth 4: the
    model has no aspect. Its routes answer (home null, point-to-point infeasible, saying why)
    instead of failing with a 500, on the vectorised path and on the compiled one alike."""
    from region_engine.tasks.point_to_point import NO_ASPECT
    from region_engine.tasks.warm import warm

    design = tmp_path / "flat.json"
    design.write_text(json.dumps({**ref.INNOCENTI_3RPR, "bases": [[0, 0], [1, 0], [2, 0]]}))
    app = create_app(Settings(manipulator=design, resolution=4, cache_dir=tmp_path / "cache"))
    with TestClient(app) as c:
        model = c.app.app.state.registry.default_service.model
        assert len(model.aspects) == 0
        m = c.get("/manipulator")
        assert m.status_code == 200 and m.json()["home"] is None
        pose = [-25.0, -17.0, 0.687]  # a reachable pose: rho within [10, 32] on every leg
        for compiled in (False, True):
            if compiled:
                warm(model, background=False)
            r = c.post("/feasible/point-to-point", json={"points": [pose, pose]})
            assert r.status_code == 200, r.text
            body = r.json()
            assert body["feasible"] is False and body["diagnostics"]["reason"] == NO_ASPECT
            assert body["diagnostics"]["unresolved_configurations"] == [0, 1]


def _features(client, url: str) -> dict[str, dict]:
    r = client.get(url)
    assert r.status_code == 200, r.text
    return {f["id"]: f for f in r.json()["features"]}


def test_slice_is_certified_against_the_reference(client, model):
    """Poses sampled in a slice's inner polygon are valid with the aspect's det A sign (the
    reference's own kinematics), and every aspect's slice lies in its projection."""
    import numpy as np
    import shapely
    from shapely.geometry import shape

    rng = np.random.default_rng(3)
    phi = 0.3
    cut = _features(client, f"/regions?phi={phi}&kind=t-connected&bound=inner")
    proj = _features(client, "/regions?projection=xy&kind=t-connected&bound=outer")
    assert set(cut) == set(proj) == {a.id for a in model.aspects}
    checked = 0
    for fid, f in cut.items():
        assert f["properties"]["view"] == "slice" and f["properties"]["phi"] == phi
        inner = shape(f["geometry"])
        if inner.is_empty:
            continue
        assert shape(proj[fid]["geometry"]).buffer(1e-6).contains(inner)
        lo_x, lo_y, hi_x, hi_y = inner.bounds
        xy = rng.uniform([lo_x, lo_y], [hi_x, hi_y], (4000, 2))
        xy = xy[shapely.contains_xy(inner, xy[:, 0], xy[:, 1])]
        poses = np.column_stack([xy, np.full(len(xy), phi)])
        sign = f["properties"]["det_a_sign"]
        assert ref.exact_valid(ref.INNOCENTI_3RPR, poses, "", sign).all()
        checked += len(poses)
    assert checked > 1000


def test_slices_integrate_to_the_inner_volume(client, model):
    """Summing a region's inner slice area over one slice per finest phi layer gives its inner
    volume: slices and volumes describe the same cells."""
    import numpy as np
    from shapely.geometry import shape

    lo, hi = model.box
    n = 2**DEPTH
    step = (hi[2] - lo[2]) / n
    totals: dict[str, float] = {}
    for k in range(n):
        cut = _features(client, f"/regions?phi={float(lo[2] + (k + 0.5) * step)!r}&bound=inner")
        for fid, f in cut.items():
            totals[fid] = totals.get(fid, 0.0) + shape(f["geometry"]).area * step
    whole = _features(client, "/regions")
    for fid, f in whole.items():
        p = f["properties"]
        assert p["view"] == "projection"
        assert p["volume_inner"] <= p["volume"] <= p["volume_outer"]
        assert np.isclose(totals[fid], p["volume_inner"], rtol=1e-6), fid
    assert whole["W"]["properties"]["volume_inner"] > 0


def test_region_routes_take_phi(client, model):
    import numpy as np

    aspect = model.aspects[0].id
    default_id = client.get("/manipulators").json()["manipulators"][0]["id"]
    one = client.get(f"/regions/{aspect}?phi=0.3").json()
    assert one["id"] == aspect and one["properties"]["phi"] == 0.3
    # a full turn later is the same slice (periodic phi)
    again = client.get(f"/regions/{aspect}?phi={0.3 + 2 * 3.141592653589793!r}").json()
    assert again["geometry"] == one["geometry"] and np.isclose(again["properties"]["phi"], 0.3)
    per_design = client.get(f"/manipulators/{default_id}/regions/{aspect}?phi=0.3").json()
    assert per_design["geometry"] == one["geometry"]
    listed = client.get(f"/manipulators/{default_id}/regions?projection=xy").json()
    assert listed == client.get("/regions").json()
    for url, field in [("/regions?phi=0.3&projection=xy", "projection"), ("/regions?projection=z", "projection"),
                       ("/regions?phi=nan", "phi")]:  # fmt: skip
        r = client.get(url)
        assert r.status_code == 422 and r.json()["field"] == field, (url, r.text)


def _cell_volumes(mesh: meshio.Mesh) -> np.ndarray:
    """Each cell's volume from its corner points in the file (axis-aligned boxes)."""
    pts = mesh.points[mesh.cells[0].data]
    return np.prod(pts.max(axis=1) - pts.min(axis=1), axis=1)


def _inner_leaves(model, aspects: list[int]) -> int:
    """Leaves labelled inside with the aspect's det A sign in its mode's tree, that carry the aspect."""
    from region_engine.paving.labels import INSIDE_NEG, INSIDE_POS

    n = 0
    for a in aspects:
        asp = model.aspects[a]
        tree = model.trees[asp.sheet]
        inside = tree.label == (INSIDE_POS if asp.sign > 0 else INSIDE_NEG)
        n += int(np.count_nonzero(inside & (model.aspect_of[asp.sheet] == a)))
    return n


def test_vtu_export_holds_the_inner_cells(client, model, tmp_path):
    props = {fid: f["properties"] for fid, f in _features(client, "/regions").items()}
    for rid in [model.aspects[0].id, model.regions[-1].id]:
        r = client.get(f"/regions/{rid}.vtu")
        assert r.status_code == 200 and r.headers["content-type"] == "application/vnd.vtk.vtu"
        path = tmp_path / f"{rid}.vtu"
        path.write_bytes(r.content)
        mesh = meshio.read(path)
        assert mesh.cells[0].type == "hexahedron"
        members = [model.aspect_index(rid)] if rid.startswith("T") else list(model.regions[-1].aspects)
        assert len(mesh.cells[0].data) == _inner_leaves(model, members) > 0
        assert np.isclose(_cell_volumes(mesh).sum(), props[rid]["volume_inner"], rtol=1e-9)
        ids = {model.aspects[a].id for a in members}
        assert {f"T{k}" for k in np.unique(mesh.cell_data["aspect"][0])} == ids
    assert client.get("/regions/T99.vtu").status_code == 404
    default_id = client.get("/manipulators").json()["manipulators"][0]["id"]
    assert client.get(f"/manipulators/{default_id}/regions/W.vtu").status_code == 200


def test_cli_export(client, model, tmp_path, monkeypatch):
    from app.cli import main

    settings = client.app.app.state.settings
    monkeypatch.setenv("FEASIBILITY_MANIPULATOR", str(settings.manipulator))
    monkeypatch.setenv("FEASIBILITY_RESOLUTION", str(DEPTH))
    monkeypatch.setenv("FEASIBILITY_CACHE_DIR", str(settings.cache_dir))
    rid = model.aspects[0].id
    out = tmp_path / "t1.vtu"
    main(["export", "--region", rid, "--out", str(out)])
    mesh = meshio.read(out)
    assert len(mesh.cells[0].data) == _inner_leaves(model, [0])
    assert np.isclose(_cell_volumes(mesh).sum(), model.volumes["aspects"][0]["inner"], rtol=1e-9)
    with pytest.raises(SystemExit):
        main(["export", "--region", "T99", "--out", str(tmp_path / "no.vtu")])


def test_slice_outside_orientation_limits_is_refused(tmp_path):
    """With orientation limits (phi not periodic) a slice outside them is a 422 naming phi, not an
    empty collection that would read as "nothing reachable at that orientation"."""
    design = tmp_path / "limited.json"
    design.write_text(json.dumps({**ref.INNOCENTI_3RPR, "orientation_limits": [-0.5, 0.5]}))
    with TestClient(create_app(Settings(manipulator=design, resolution=4))) as c:
        inside = c.get("/regions?phi=0.2")
        assert inside.status_code == 200 and inside.json()["features"]
        for phi in (0.51, -3.0, 0.2 + 2 * 3.141592653589793):
            r = c.get(f"/regions?phi={phi!r}")
            assert r.status_code == 422 and r.json()["field"] == "phi", (phi, r.text)
            assert "orientation limits" in r.json()["detail"]


def test_depth_defaults_per_dimension_and_a_planar_depth_is_refused(tmp_path, monkeypatch):
    """Without FEASIBILITY_RESOLUTION a 3-DOF design gets depth 8 (a planar one 11); a planar depth
    for a 3-DOF design (8^11 cells: a build that never ends) stops start-up naming the setting."""
    from app.settings import load_settings
    from region_engine import default_depth, load_design, paper_design

    design = tmp_path / "innocenti.json"
    design.write_text(json.dumps(ref.INNOCENTI_3RPR))
    monkeypatch.setenv("FEASIBILITY_MANIPULATOR", str(design))
    monkeypatch.delenv("FEASIBILITY_RESOLUTION", raising=False)
    settings = load_settings()
    assert settings.depth(load_design(design)) == 8 and settings.depth(paper_design()) == 11
    assert default_depth(load_design(design)) == 8  # build_model(mech) without a depth uses it too
    monkeypatch.setenv("FEASIBILITY_RESOLUTION", "11")
    with pytest.raises(SystemExit, match="FEASIBILITY_RESOLUTION: at most 8 for a 3-DOF design"):
        load_settings()
    monkeypatch.setenv("FEASIBILITY_RESOLUTION", "8")
    assert load_settings().depth(load_design(design)) == 8


def test_union_of_cells_keeps_a_hole_pinched_at_a_corner():
    """A 2 x 2 hole whose corners touch the outside, under a bar touching the rest at corners only
    (a slice of the Innocenti 3-RPR at depth 6 has one): the polygon's area is the boxes' own,
    not the hole filled in."""
    import numpy as np

    from region_engine.regions.geometry import union_of_cells

    rows = ("1000000", "1000000", "1001100", "1110011", "1110011", "1111111")
    grid = np.array([[c == "1" for c in r] for r in rows])
    cells = np.argwhere(grid)
    shape = union_of_cells(np.concatenate([cells, cells + 1], axis=1), np.zeros(2), np.ones(2))
    assert shape.area == pytest.approx(grid.sum())
