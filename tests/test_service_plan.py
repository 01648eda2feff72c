"""Motion plans over HTTP (issue 25): the optional `plan` field of both feasibility routes and
their /manipulators/{id} twins; without it the answers are unchanged (no `plan` key); with it, the
engine's plan, which passes the six rules (tests/plan_checker.py); bad limits are 422s naming the field."""

from __future__ import annotations

import json
from pathlib import Path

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
        assert r.content == orjson.dumps(point_to_point(model, TASK["points"], plan=limits))  # byte for byte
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
        ({"joint_velocity": [True, 1.0]}, "plan.joint_velocity.0"),  # strict numbers
        ({"joint_acceleration": [1.0, "2"]}, "plan.joint_acceleration.1"),
        ({"joint_velocity": [1e-12, 1.0]}, "plan.joint_velocity.0"),  # the range: 1e-3..1e3
        ({"joint_acceleration": [1.0, 1e4]}, "plan.joint_acceleration.1"),
    ],
)
def test_bad_limits_are_422s_naming_the_field(client, plan, field):
    r = client.post("/feasible/point-to-point", json={**TASK, "plan": plan})
    assert r.status_code == 422 and r.json()["field"] == field, r.text
    r = client.post("/feasible/continuous", json={"curve": CURVE, "plan": plan})
    assert r.status_code == 422 and r.json()["field"] == field, r.text


GOLDEN = Path(__file__).parent / "golden" / "unplanned.json"


def test_answers_without_plan_are_main_s_byte_for_byte(client):
    """Requests without `plan` answer exactly what main answered before the plan fixes (the
    saved responses of tests/golden/make_unplanned.py, same settings: depth 9, no cache)."""
    for case in json.loads(GOLDEN.read_text()):
        r = client.post(case["route"], json=case["body"])
        assert r.status_code == case["status"] and r.content.decode() == case["response"], case["body"]


def test_edge_tasks_get_plans_over_http(client):
    """One point (a plan of one point, duration 0), a repeated point, two points 1e-12 apart: 200
    and a plan that passes the rules (they were 500s, lost tags and NaN times)."""
    for points, tags in (
        ([[3.5, 8.0]], [0]),
        ([[3.5, 8.0], [3.5, 8.0], [8.0, 3.0]], [0, 1, 2]),
        ([[3.5, 8.0], [3.5 + 1e-12, 8.0], [8.0, 3.0]], [0, 1, 2]),
    ):
        r = client.post("/feasible/point-to-point", json={"points": points, "plan": {}})
        assert r.status_code == 200, r.text
        check_plan(PAPER_DESIGN, r.json())
        assert [p["task_point"] for p in r.json()["plan"]["points"] if p["task_point"] is not None] == tags
    assert r.json()["plan"]["duration"] > 0


def test_planning_is_under_the_request_budget():
    """FEASIBILITY_REQUEST_SECONDS bounds a plan, the model-wide builds of a first plan included:
    past it the answer is the feasibility answer with plan null and the reason (as a continuous
    check past its budget reports its unproven stretches), never a hang or an error."""
    with TestClient(create_app(Settings(cache_dir=None, resolution=7, request_seconds=1e-6))) as c:
        plain = c.post("/feasible/point-to-point", json=TASK).json()
        r = c.post("/feasible/point-to-point", json={**TASK, "plan": {}})
        assert r.status_code == 200
        body = r.json()
        assert body["plan"] is None and "budget" in body["diagnostics"]["plan_unavailable"]
        del body["plan"], body["diagnostics"]["plan_unavailable"]
        assert body == plain
        r = c.post("/feasible/continuous", json={"curve": CURVE, "plan": {}})
        assert r.status_code == 200 and r.json()["plan"] is None
