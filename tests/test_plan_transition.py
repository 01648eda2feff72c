"""A branch change whose E near T links to no cell of its aspect by locate's local check (as on
examples/3rrr.json at depth 6, the seeded task of benchmarks/plan.py: E in a transition cell that
the aspect's inside leaves only touch): linked by a certified segment to a face of E's leaf
(plan_transition._face_end). Forced here on the paper's five-bar by hiding the local check's
answer for one side; the plan still passes the six rules."""

from __future__ import annotations

import numpy as np
from plan_checker import check_plan

from region_engine import build_model, paper_design
from region_engine.mechanisms.five_bar import PAPER_DESIGN
from region_engine.tasks import plan_transition, point_to_point

TASK = [[3.5, 8.0], [8.0, 3.0]]  # one branch change


def test_a_branch_change_linked_through_a_face(monkeypatch) -> None:
    model = build_model(paper_design(), 9)  # its own: the crossings it proves are kept with it
    real = plan_transition.anchor
    hidden = []

    def anchor(model, points, sheets, sign):
        aspect, leaf, end = real(model, points, sheets, sign)
        if len(points) == 2:  # the two sides of a crossing: the first one not linked
            hidden.append(points[0].copy())
            aspect, leaf, end = aspect.copy(), leaf.copy(), end.copy()
            aspect[0], leaf[0], end[0] = -1, -1, np.nan
        return aspect, leaf, end

    monkeypatch.setattr(plan_transition, "anchor", anchor)
    ans = point_to_point(model, TASK, plan={})
    assert hidden and ans["plan"] is not None, ans["diagnostics"].get("plan_unavailable")
    check_plan(PAPER_DESIGN, ans)
    poses = np.array([p["pose"] for p in ans["plan"]["points"]])
    assert np.isclose(poses, hidden[-1]).all(axis=1).any()  # the plan passes through that E
