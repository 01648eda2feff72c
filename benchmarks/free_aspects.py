"""Free-aspects benchmark (issue 12): build time with constraints against the plain build,
and areas against the tests' independent workspace grid.

    python benchmarks/free_aspects.py [--depth 11] [--repeat 3] [--step 0.01] [--no-areas]

Designs: the paper's five-bar; with one circle obstacle between the legs and link
collisions (the target: within 3x of the plain build); with the obstacle alone; with link
collisions and the passive angle in [-pi/2, pi/2]. Times are medians of interleaved runs,
wall clock and CPU (process time: steadier on a shared machine).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from reference_free import free_aspects, free_grid  # noqa: E402
from test_free_aspects import _match  # noqa: E402

from region_engine.mechanisms import design_from_dict  # noqa: E402
from region_engine.mechanisms.five_bar import PAPER_DESIGN  # noqa: E402
from region_engine.regions.build import build_model  # noqa: E402

CIRCLE = [{"type": "circle", "center": [3.5, 4.0], "radius": 1.0}]
DESIGNS = {
    "plain": PAPER_DESIGN,
    "obstacle + link collisions": {**PAPER_DESIGN, "obstacles": CIRCLE, "link_collisions": True},
    "obstacle": {**PAPER_DESIGN, "obstacles": CIRCLE},
    "link collisions + passive": {
        **PAPER_DESIGN,
        "link_collisions": True,
        "passive_limits": [-math.pi / 2, math.pi / 2],
    },
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--depth", type=int, default=11)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--step", type=float, default=0.01)
    ap.add_argument("--no-areas", action="store_true")
    args = ap.parse_args()
    mechs = {k: design_from_dict(d) for k, d in DESIGNS.items()}
    wall: dict[str, list[float]] = {k: [] for k in DESIGNS}
    cpu: dict[str, list[float]] = {k: [] for k in DESIGNS}
    models = {}
    for _ in range(args.repeat):
        for name, mech in mechs.items():
            t0, c0 = time.perf_counter(), time.process_time()
            models[name] = build_model(mech, args.depth)
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    print(f"depth {args.depth}, median of {args.repeat} interleaved builds")
    base_w, base_c = statistics.median(wall["plain"]), statistics.median(cpu["plain"])
    for name, m in models.items():
        w, c = statistics.median(wall[name]), statistics.median(cpu[name])
        print(
            f"  {name:28s} wall {w:6.2f} s (x{w / base_w:4.2f})  cpu {c:6.2f} s (x{c / base_c:4.2f})  "
            f"cells {m.stats['cells_evaluated']:7d}  aspects {len(m.aspects):3d}  N-regions {len(m.regions):2d}  "
            f"transitions {len(m.transitions):3d}"
        )
    if args.no_areas:
        return
    print(f"areas against the reference grid (step {args.step}), best estimate; aspects of at least 0.01:")
    for name, model in models.items():
        if name == "plain":
            continue
        grid = free_grid(DESIGNS[name], model.box, args.step)
        ref = free_aspects(grid)
        match = _match(model, grid, ref)
        errs = []
        for i, a in enumerate(ref):
            est = model.geometry.aspects[match[i]].areas["estimate"]
            errs.append((model.aspects[match[i]].id, 100 * (est - a["area"]) / a["area"], a["area"]))
        worst = max(errs, key=lambda e: abs(e[1]))
        print(f"  {name}: {len(errs)} reference aspects; worst {worst[0]} {worst[1]:+.2f}% "
              f"(area {worst[2]:.3f}); over 1%: {[f'{e[0]} {e[1]:+.2f}%' for e in errs if abs(e[1]) > 1]}")  # fmt: skip


if __name__ == "__main__":
    main()
