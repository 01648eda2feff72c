"""What a first plan through an aspect builds (its cell graph and A* landmarks): time and memory.

    python benchmarks/plan_prepare.py [--design examples/3rrr.json] [--depth 6] [--aspects 4] [--cache DIR]

Per aspect (the largest ones, by inside leaves): wall time of `plan_cells.aspect_cells` and
`plan_cells.landmarks` (one process), then of the graph with its necks' boxes (built apart, on
demand, where a version has it), and the Python memory they keep (tracemalloc, what stays
allocated once built) and peak during the build (another process: tracing slows allocation). It
reads only names main had before the plan fixes, so the same script measures the version before
(PYTHONPATH=<old checkout>) and after; each aspect is built in fresh processes, nothing shared.
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def one(design: str, depth: int, cache: str | None, aspect: int, trace: bool) -> dict:
    from region_engine import build_model, design_from_dict, load_or_build
    from region_engine.tasks import plan_cells

    mech = design_from_dict(json.loads(Path(design).read_text()))
    model = load_or_build(mech, depth, Path(cache))[0] if cache else build_model(mech, depth)
    import scipy.spatial  # noqa: F401  (imports are not the build's cost)

    if trace:
        tracemalloc.start()
    t = time.perf_counter()
    cells = plan_cells.aspect_cells(model, aspect)
    t_cells = time.perf_counter() - t
    t = time.perf_counter()
    plan_cells.landmarks(model, aspect)
    t_marks = time.perf_counter() - t
    kept, peak = tracemalloc.get_traced_memory() if trace else (0, 0)
    edges = cells.graph.number_of_edges()
    t_necks = float("nan")  # the necks' boxes, built apart on demand (not in versions before)
    if "necks" in inspect.signature(plan_cells.aspect_cells).parameters and not trace:
        t = time.perf_counter()
        plan_cells.aspect_cells(model, aspect, necks=True)
        t_necks = time.perf_counter() - t
    return {"aspect": model.aspects[aspect].id, "nodes": len(cells.leaf), "edges": edges, "cells_s": t_cells,
            "landmarks_s": t_marks, "necks_s": t_necks, "kept_mb": kept / 1e6, "peak_mb": peak / 1e6}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--design", default=str(ROOT / "examples" / "3rrr.json"))
    ap.add_argument("--depth", type=int, default=6)
    ap.add_argument("--aspects", type=int, default=4)
    ap.add_argument("--cache")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--trace", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one is not None:
        print(json.dumps(one(args.design, args.depth, args.cache, args.one, bool(args.trace))))
        return
    from region_engine import design_from_dict, load_or_build

    mech = design_from_dict(json.loads(Path(args.design).read_text()))
    model = load_or_build(mech, args.depth, Path(args.cache or "/tmp/plan-prepare-models"))[0]
    sizes = [(int((model.aspect_of[a.sheet] == i).sum()), i) for i, a in enumerate(model.aspects)]
    sizes.sort(reverse=True)
    load = os.getloadavg()[0]
    code = sys.modules["region_engine"].__file__
    print(f"# {args.design}, depth {args.depth}; load average {load:.1f}; code from {code}")
    for _, i in sizes[: args.aspects]:
        cmd = [sys.executable, __file__, "--design", args.design, "--depth", str(args.depth), "--cache",
               args.cache or "/tmp/plan-prepare-models", "--one", str(i), "--trace"]  # fmt: skip
        timed, traced = (subprocess.run([*cmd, flag], capture_output=True, text=True, check=True) for flag in "01")
        r = json.loads(timed.stdout.strip().splitlines()[-1])
        mem = json.loads(traced.stdout.strip().splitlines()[-1])
        r["kept_mb"], r["peak_mb"] = mem["kept_mb"], mem["peak_mb"]
        print(f"  {r['aspect']}: {r['nodes']} nodes, {r['edges']} edges; graph {r['cells_s']:.2f} s, landmarks"
              f" {r['landmarks_s']:.2f} s, then its necks' boxes {r.get('necks_s', float('nan')):.2f} s;"
              f" kept {r['kept_mb']:.0f} MB, peak {r['peak_mb']:.0f} MB")  # fmt: skip


if __name__ == "__main__":
    main()
