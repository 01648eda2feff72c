"""A 10-point point-to-point task in process, the Delta beside the paper's five-bar (issue 24): the
engine's call and the all-modes IK alone (numpy's `all_modes`, the compiled `all_modes_small`),
each model warm as the service keeps it, the two alternated in one process (ratios within a run):

    python benchmarks/delta_request.py [--depth 8] [--cache DIR] [--rounds 3]

The task is ten poses of one N-region (each kept if the task so far stays feasible), as in
benchmarks/delta_service.py. Models are built into --cache (default: a temporary directory).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import timeit
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import reference_delta as ref

from region_engine import default_depth, design_from_dict, paper_design
from region_engine.persistence import load_or_build
from region_engine.tasks.point_to_point import point_to_point
from region_engine.tasks.warm import warm


def feasible_ten(model) -> list[list[float]]:
    lo, hi = model.box
    rng = np.random.default_rng(0)
    out: list[list[float]] = []
    while len(out) < 10:
        p = np.round(lo + (hi - lo) * rng.random(len(lo)), 6).tolist()
        if point_to_point(model, [*out, p])["feasible"]:
            out.append(p)
    return out


def best_us(fn, number: int = 1000) -> float:
    return 1e6 * min(timeit.repeat(fn, number=number, repeat=3)) / number


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--depth", type=int, default=8, help="the Delta's depth (the five-bar: its default)")
    ap.add_argument("--cache", default=None)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        cache = args.cache or tmp
        cases = {}
        five_bar = paper_design()
        for name, mech, depth in (("Delta", design_from_dict(ref.DELTA), args.depth),
                                  ("five-bar", five_bar, default_depth(five_bar))):  # fmt: skip
            model = load_or_build(mech, depth, cache)[0]
            warm(model)
            pts = feasible_ten(model)
            cases[name] = (model, pts, np.asarray(pts, dtype=float))
        print(f"{'10 points, us per call':24} {'task':>8} {'IK numpy':>9} {'IK compiled':>12}")
        for _ in range(args.rounds):
            for name, (model, pts, arr) in cases.items():
                mech = model.mechanism
                task = best_us(lambda m=model, p=pts: point_to_point(m, p))
                numpy_ik = best_us(lambda m=mech, a=arr: m.all_modes(a), 300)
                small = best_us(lambda m=mech, a=arr: m.all_modes_small(a))
                print(f"{name:24} {task:8.0f} {numpy_ik:9.0f} {small:12.0f}")


if __name__ == "__main__":
    main()
