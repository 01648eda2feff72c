"""`python -m app plan`: a task's motion plan as CSV, the engine's plan row by row."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from plan_checker import check_plan

from app.cli import main
from region_engine import build_model, paper_design
from region_engine.mechanisms.five_bar import PAPER_DESIGN
from region_engine.tasks import point_to_point


def test_cli_plan_writes_the_plan(tmp_path, monkeypatch) -> None:
    """`python -m app plan task.json --design d.json --out plan.csv`: one row per point of the
    engine's plan, the same numbers; an infeasible task exits with status 1 and the reason."""
    monkeypatch.setenv("FEASIBILITY_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("FEASIBILITY_RESOLUTION", "7")
    design = Path(__file__).resolve().parent.parent / "examples" / "paper-five-bar.json"
    task = tmp_path / "task.json"
    task.write_text(json.dumps({"points": [[3.5, 8.0], [8.0, 3.0]], "plan": {"joint_velocity": [0.5, 0.5]}}))
    out = tmp_path / "plan.csv"
    main(["plan", str(task), "--design", str(design), "--out", str(out)])
    rows = list(csv.DictReader(out.read_text().splitlines()))
    ans = point_to_point(build_model(paper_design(), 7), [[3.5, 8.0], [8.0, 3.0]], plan={"joint_velocity": [0.5, 0.5]})
    check_plan(PAPER_DESIGN, ans, {"joint_velocity": [0.5, 0.5]})
    pts = ans["plan"]["points"]
    assert len(rows) == len(pts)
    for row, p in zip(rows, pts, strict=True):
        assert float(row["time_from_start"]) == p["time_from_start"]
        assert [float(row["theta1"]), float(row["theta2"])] == p["positions"]
        assert row["working_mode"] == p["working_mode"] and (row["task_point"] or None) == (
            None if p["task_point"] is None else str(p["task_point"]))
    task.write_text(json.dumps({"points": [[3.5, 8.0], [12.0, 8.0]]}))
    with pytest.raises(SystemExit) as stop:
        main(["plan", str(task), "--design", str(design), "--out", str(out)])
    assert stop.value.code == 1


@pytest.mark.parametrize("plan", [0, [], False, "fast"])
def test_cli_refuses_a_plan_that_is_no_object(tmp_path, monkeypatch, plan) -> None:
    monkeypatch.setenv("FEASIBILITY_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("FEASIBILITY_RESOLUTION", "6")
    task = tmp_path / "task.json"
    task.write_text(json.dumps({"points": [[3.5, 8.0], [8.0, 3.0]], "plan": plan}))
    with pytest.raises(SystemExit) as stop:
        main(["plan", str(task), "--out", str(tmp_path / "plan.csv")])
    assert "invalid task: plan: must be an object" in str(stop.value.code)
