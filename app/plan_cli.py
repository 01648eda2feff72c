"""`python -m app plan task.json --design design.json --out plan.csv`: a task's motion plan.

The task file is a point-to-point task ({"points": [...]}) or a continuous one ({"curve": {...}}),
optionally with "start" and "plan" (the joint limits, as in the HTTP request). The plan is written
as CSV (a --out ending in .csv: one row per point) or JSON (the answer's "plan" object); a task
without a plan (infeasible, or no proven plan found) exits with status 1 and the reason.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from pathlib import Path
from typing import Any

from region_engine import QueryError, continuous, make_curve, point_to_point, pose_axes


def plan_csv(plan: dict[str, Any], axes: list[str]) -> str:
    """One row per point: time, the joints, their velocities and accelerations, the pose, the
    working mode, det A sign and task point (empty for a point that is none)."""
    names = plan["joint_names"]
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(["time_from_start", *names, *(f"{n}_velocity" for n in names),
                *(f"{n}_acceleration" for n in names), *axes, "working_mode", "det_a_sign", "task_point"])  # fmt: skip
    for p in plan["points"]:
        w.writerow([repr(p["time_from_start"]), *map(repr, p["positions"]), *map(repr, p["velocities"]),
                    *map(repr, p["accelerations"]), *map(repr, p["pose"]), p["working_mode"], p["det_a_sign"],
                    "" if p["task_point"] is None else p["task_point"]])  # fmt: skip
    return out.getvalue()


def cmd_plan(args: argparse.Namespace) -> None:
    from .cli_io import load_model, read_task, write
    from .settings import load_settings

    task = read_task(args.task)
    settings = load_settings()
    if args.design:
        from region_engine import DesignError, load_design

        try:
            load_design(args.design)
        except DesignError as exc:
            raise SystemExit(f"invalid design file {args.design}: {exc.field}: {exc.reason}") from None
        settings = settings.model_copy(update={"manipulator": Path(args.design)})
    model, _ = load_model(settings)
    start = (task.get("start") or {}).get("joints")
    limits = task.get("plan", {})  # 0, [] or false is no plan object: refused below, naming `plan`
    try:
        if "points" in task:
            result = point_to_point(model, task["points"], start=start, plan=limits)
        else:
            curve = make_curve(task["curve"], model.mechanism.dim, pose_axes(model.mechanism))
            result = continuous(model, curve, samples=task.get("samples", 11), start=start, plan=limits)
    except QueryError as exc:
        raise SystemExit(f"invalid task: {exc.field}: {exc.reason}") from None
    plan = result["plan"]
    if plan is None:
        why = result["diagnostics"].get("plan_unavailable") or result["diagnostics"].get("reason")
        print(f"no plan: {why}", file=sys.stderr)
        raise SystemExit(1)
    axes = list(pose_axes(model.mechanism))
    text = plan_csv(plan, axes) if (args.out or "").lower().endswith(".csv") else json.dumps(plan) + "\n"
    write(text, args.out)
    print(f"{len(plan['points'])} points, {plan['duration']:.3f} s", file=sys.stderr)


def add_parser(sub: Any) -> None:
    p = sub.add_parser("plan", help="a task's certified, timed joint trajectory (CSV or JSON)")
    p.add_argument("task", help="task JSON: {'points': [...]} or {'curve': {...}}, optional 'plan' limits")
    p.add_argument("--design", help="design JSON file (default: FEASIBILITY_MANIPULATOR or the paper's)")
    p.add_argument("--out", help="plan file: .csv (one row per point) or JSON (default: JSON on stdout)")
    p.set_defaults(func=cmd_plan)
