"""The HTTP layer serving a 3-DOF design (the Innocenti 3-RPR): poses [x, y, phi] answered as
the engine answers them, wrong pose lengths named, the design described."""

from __future__ import annotations

import json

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
    return client.app.app.state.service.model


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
    home = m["home"]
    check = client.post(
        "/feasible/point-to-point", json={"points": [home["point"]], "start": {"joints": home["joints"]}}
    )
    assert check.status_code == 200 and check.json()["witnesses"][0]["aspect"] == home["aspect"]
