"""Motion plans over HTTP (issue 25): the optional `plan` field of both feasibility routes and
their /manipulators/{id} twins; without it the answers are unchanged (no `plan` key); with it, the
engine's plan, which passes the six rules (tests/plan_checker.py); bad limits are 422s naming the field."""

from __future__ import annotations

import orjson
import pytest
from fastapi.testclient import TestClient
from plan_checker import check_plan

from app.main import create_app
from app.routes.feasibility import lane
from app.settings import Settings
from region_engine import PAPER_DESIGN
from region_engine.tasks import continuous, make_curve, point_to_point

TASK = {"points": [[3.5, 8.0], [8.0, 3.0]]}
CURVE = {"type": "segment", "start": [3.0, 9.0], "end": [5.0, 10.0]}


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(Settings(cache_dir=None, resolution=9))) as c:
        yield c


@pytest.fixture(scope="module")
def model(client):
    return client.app.app.state.registry.default_service.model


def test_plans_on_both_routes_and_their_twins(client, model):
    mid = client.get("/manipulators").json()["manipulators"][0]["id"]
    limits = {"joint_velocity": [0.5, 0.8]}
    for prefix in ("", f"/manipulators/{mid}"):
        r = client.post(prefix + "/feasible/point-to-point", json={**TASK, "plan": limits})
        assert r.status_code == 200
        assert r.json() == orjson.loads(orjson.dumps(point_to_point(model, TASK["points"], plan=limits)))
        assert check_plan(PAPER_DESIGN, r.json(), limits)["mode_changes"] == 1
        r = client.post(prefix + "/feasible/continuous", json={"curve": CURVE, "plan": {}})
        assert r.status_code == 200
        engine = continuous(model, make_curve(CURVE), plan={})
        assert r.json()["plan"] == orjson.loads(orjson.dumps(engine["plan"]))
        assert check_plan(PAPER_DESIGN, r.json(), curve=[CURVE["start"], CURVE["end"]])["points"] > 2


def test_without_the_field_nothing_changes(client, model):
    a = client.post("/feasible/point-to-point", json=TASK)
    assert a.content == orjson.dumps(point_to_point(model, TASK["points"]))
    b = client.post("/feasible/continuous", json={"curve": CURVE}).json()
    assert "plan" not in b and "plan_unavailable" not in b["diagnostics"]
    infeasible = client.post("/feasible/continuous", json={"curve": {**CURVE, "end": [8.0, 3.0]}, "plan": {}}).json()
    assert infeasible["feasible"] is False and infeasible["plan"] is None


def test_the_fast_lane_leaves_plans_to_the_router(client):
    state = client.app.app.state
    assert lane(state, None, orjson.dumps(TASK)) is not None  # a small task: the lane answers
    assert lane(state, None, orjson.dumps({**TASK, "plan": {}})) is None  # with a plan: the route does


@pytest.mark.parametrize(
    ("plan", "field"),
    [
        ({"joint_velocity": [1.0]}, "plan.joint_velocity"),
        ({"joint_velocity": [1.0, 1.0, 1.0]}, "plan.joint_velocity"),
        ({"joint_acceleration": [1.0, 0.0]}, "plan.joint_acceleration.1"),
        ({"rate": 1}, "plan.rate"),
        ([1.0, 1.0], "plan"),
    ],
)
def test_bad_limits_are_422s_naming_the_field(client, plan, field):
    r = client.post("/feasible/point-to-point", json={**TASK, "plan": plan})
    assert r.status_code == 422 and r.json()["field"] == field, r.text
    r = client.post("/feasible/continuous", json={"curve": CURVE, "plan": plan})
    assert r.status_code == 422 and r.json()["field"] == field, r.text
