"""Request budget: the worst requests the limits allow finish within the configured time
(FEASIBILITY_REQUEST_SECONDS, default 10 s) and in bounded memory; a tight budget gives a
conservative answer, never a feasibility it did not prove."""

from __future__ import annotations

import time
import tracemalloc

import numpy as np
import pytest

from app.settings import Settings
from region_engine.tasks.continuous import continuous
from region_engine.tasks.curves import make_curve
from region_engine.tasks.expression import MAX_NODES
from region_engine.tasks.point_to_point import point_to_point

BUDGET = Settings().request_seconds
MEMORY = 256e6  # bytes of Python allocations per request


def heavy_expression() -> str:
    """A high-frequency expression close to the term limit."""
    terms = [f"sin({97 + k}*t)*cos({89 + k}*t)" for k in range(36)]
    expr = "3.5 + 0.1*(" + " + ".join(terms) + ")"
    return expr


def worst_cases():
    rng = np.random.default_rng(0)
    zig = np.stack([np.linspace(0.5, 6.5, 10_000), np.where(np.arange(10_000) % 2, 11.5, 2.5)], axis=1)
    return {
        "point-to-point, 10000 points": lambda m: point_to_point(m, rng.uniform(*m.box, size=(10_000, 2))),
        "polyline, 10000 vertices zigzag through singularities": lambda m: continuous(
            m, make_curve({"type": "polyline", "points": zig.tolist()}), samples=1001
        ),
        "parametric, high frequency near the term limit": lambda m: continuous(
            m, make_curve({"type": "parametric", "x": heavy_expression(), "y": "7 + 4*sin(1000*t)"}), samples=1001
        ),
        "bezier, degree 30": lambda m: continuous(
            m,
            make_curve({"type": "bezier", "control_points": rng.uniform([-6, -5], [13, 13], (31, 2)).tolist()}),
            samples=1001,
        ),
        "arc, 20 turns": lambda m: continuous(
            m,
            make_curve({"type": "arc", "center": [3.5, 5], "radius": 6, "start_angle": 0, "end_angle": 125}),
            samples=1001,
        ),
    }


def test_heavy_expression_is_allowed():
    """Close to the limits, yet accepted: the worst case is a real request."""
    from region_engine.tasks.expression import MAX_LENGTH, _Parser

    parser = _Parser(heavy_expression(), "x")
    parser.parse()
    assert 0.85 * MAX_NODES < parser.nodes <= MAX_NODES
    assert len(heavy_expression()) <= MAX_LENGTH


@pytest.mark.parametrize("name", list(worst_cases()))
def test_worst_allowed_request_fits_the_budget(paper_model, name):
    """Timed without tracemalloc (which slows every allocation several times, so a run under it
    met the bisection deadline and overran it), then its memory measured in a second run."""
    run = worst_cases()[name]
    t0 = time.perf_counter()
    result = run(paper_model)
    elapsed = time.perf_counter() - t0
    assert "feasible" in result
    assert elapsed < BUDGET, f"{name}: {elapsed:.2f} s"
    tracemalloc.start()
    again = worst_cases()[name](paper_model)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert again["feasible"] == result["feasible"]
    assert peak < MEMORY, f"{name}: {peak / 1e6:.0f} MB"


def test_tight_budget_is_conservative(paper_model):
    expr = heavy_expression()
    curve = make_curve({"type": "parametric", "x": expr, "y": "7 + 4*sin(1000*t)"})
    full = continuous(paper_model, curve)
    t0 = time.perf_counter()
    tight = continuous(paper_model, curve, seconds=0.01)
    assert time.perf_counter() - t0 < 2.0
    for a, b in zip(full["modes"], tight["modes"], strict=True):
        assert not (b["feasible"] and not a["feasible"])
    easy = make_curve({"type": "segment", "start": [3.5, 8], "end": [1, 10]})
    assert continuous(paper_model, easy, seconds=BUDGET)["feasible"]
