"""Benchmarks of the region engine; prints its figures (README holds the last run).

    python benchmarks/engine.py            # build, cells, uniform grid, areas, load
    python benchmarks/engine.py --quick    # skip the uniform-grid labelling
    python benchmarks/engine.py --queries  # only the query benchmarks

Ratios are measured within one run; absolute times depend on the machine's load.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from region_engine import DEFAULT_DEPTH, build_model, load, paper_design, save
from region_engine.paving.labels import LABEL_NAMES, label_cells


def _uniform_counts(mech, depth: int) -> np.ndarray:
    """Leaves by label of a uniform grid at the smallest cell size (chunked)."""
    lo, hi = mech.workspace_box()
    n = 2**depth
    size = (hi - lo) / n
    counts = np.zeros(4, dtype=np.int64)
    iy = np.arange(n)
    for mode in mech.modes:
        for start in range(0, n, 256):
            ix = np.arange(start, min(n, start + 256))
            gx, gy = np.meshgrid(ix, iy, indexing="ij")
            clo = lo + np.stack([gx.ravel(), gy.ravel()], 1) * size
            counts += np.bincount(label_cells(mech.enclose(clo, clo + size, mode)), minlength=4)
    return counts


def _fmt(counts: np.ndarray) -> str:
    return ", ".join(f"{LABEL_NAMES[i]} {int(c)}" for i, c in enumerate(counts))


def engine(quick: bool) -> None:
    mech = paper_design()
    print("# region engine, paper's five-bar")
    for depth in (DEFAULT_DEPTH - 2, DEFAULT_DEPTH - 1, DEFAULT_DEPTH):
        build_model(mech, depth)  # warm-up
        t = time.perf_counter()
        model = build_model(mech, depth)
        build = time.perf_counter() - t
        leaves = sum(np.bincount(tr.label, minlength=4) for tr in model.trees)
        uniform_cells = len(model.modes) * 4**depth
        print(f"depth {depth} (smallest cell 1/{2**depth} of the box)")
        print(f"  build {build:.3f} s, cells evaluated {model.stats['cells_evaluated']}, leaves: {_fmt(leaves)}")
        print(f"  aspects {len(model.aspects)}, N-regions {len(model.regions)}, transitions {len(model.transitions)}")
        if quick and depth == DEFAULT_DEPTH:
            ratio = uniform_cells / model.stats["cells_evaluated"]
            print(f"  uniform grid: {uniform_cells} cells evaluated (ratio {ratio:.0f}x)")
        else:
            t = time.perf_counter()
            counts = _uniform_counts(mech, depth)
            print(
                f"  uniform grid: {uniform_cells} cells evaluated in {time.perf_counter() - t:.2f} s "
                f"(ratio {uniform_cells / model.stats['cells_evaluated']:.0f}x), leaves: {_fmt(counts)}"
            )
    t = time.perf_counter()
    geom = model.geometry
    print(f"geometry (depth {DEFAULT_DEPTH}): {time.perf_counter() - t:.2f} s")
    print(f"  {'id':4} {'mode':4} {'sign':4} {'inner':>10} {'estimate':>10} {'outer':>10}")
    rows = [("W", "", "", geom.workspace)]
    rows += [
        (a.id, "".join("+" if s > 0 else "-" for s in a.mode), "+" if a.sign > 0 else "-", g)
        for a, g in zip(model.aspects, geom.aspects, strict=True)
    ]
    rows += [(r.id, "", "+" if r.sign > 0 else "-", g) for r, g in zip(model.regions, geom.regions, strict=True)]
    for name, mode, sign, shape in rows:
        ar = shape.areas
        print(f"  {name:4} {mode:4} {sign:4} {ar['inner']:10.4f} {ar['estimate']:10.4f} {ar['outer']:10.4f}")
    _reference(model)
    with tempfile.TemporaryDirectory() as tmp:
        save(model, tmp)
        times = []
        for _ in range(5):
            t = time.perf_counter()
            load(tmp, mech, DEFAULT_DEPTH)
            times.append(time.perf_counter() - t)
        size = sum(p.stat().st_size for p in Path(tmp).rglob("*") if p.is_file())
        print(f"load saved model: median {np.median(times) * 1000:.1f} ms ({size / 1e6:.1f} MB on disk)")


def _reference(model) -> None:
    """Areas against the tests' independent workspace-grid reference, when the tests are here."""
    tests = Path(__file__).resolve().parent.parent / "tests"
    if not (tests / "reference.py").exists():
        return
    sys.path.insert(0, str(tests))
    from reference import Design, workspace_components, workspace_grid  # type: ignore[import-not-found]

    from region_engine import locate

    grid = workspace_grid(Design.of(model.mechanism.describe()), model.box, 0.005)
    print("areas against the independent workspace grid (step 0.005):")
    for c in workspace_components(grid):
        s = model.modes.index(c["mode"])
        asp = locate(model, c["points"][:: max(1, len(c["points"]) // 400)]).aspect[:, s]
        a = int(np.bincount(asp[asp >= 0]).argmax())
        ar = model.geometry.aspects[a].areas
        err = 100 * (ar["estimate"] - c["area"]) / c["area"]
        within = ar["inner"] <= c["area"] <= ar["outer"]
        name = model.aspects[a].id
        print(f"  {name:4} reference {c['area']:9.4f}  estimate error {err:+.3f}%  inner<=ref<=outer {within}")


def _best(fn, repeat: int = 7) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def _ik_floor(model, pts: np.ndarray) -> float:
    mech = model.mechanism
    return _best(lambda: [mech.inverse_kinematics(pts, m) for m in model.modes])


def queries() -> None:
    from region_engine import locate
    from region_engine.tasks.continuous import continuous
    from region_engine.tasks.curves import make_curve
    from region_engine.tasks.point_to_point import point_to_point

    model = build_model(paper_design())
    rng = np.random.default_rng(0)
    print("# queries, paper's five-bar, depth", model.depth, "(median of 7 runs; floor = vectorised IK, all modes)")
    pts = rng.uniform(*model.box, size=(10_000, 2))
    t, floor = _best(lambda: locate(model, pts)), _ik_floor(model, pts)
    print(f"point location, 10000 random points: {t * 1000:.1f} ms  (IK floor {floor * 1000:.1f} ms, x{t / floor:.1f})")
    loc = locate(model, pts)
    in_n1 = ((loc.aspect >= 0) & (model.region_of[np.maximum(loc.aspect, 0)] == 0)).any(axis=1)
    task = pts[in_n1][:1000]
    t, floor = _best(lambda: point_to_point(model, task)), _ik_floor(model, task)
    result = point_to_point(model, task)
    print(
        f"point-to-point, 1000 points in N1: {t * 1000:.1f} ms  (IK floor {floor * 1000:.2f} ms, x{t / floor:.0f}); "
        f"feasible {result['feasible']}, {result['total_branch_changes']} branch changes"
    )
    walk = np.cumsum(rng.normal(0, 0.01, size=(1000, 2)), axis=0) + np.array([3.5, 8.0])
    curve = make_curve({"type": "polyline", "points": walk.tolist()})
    t = _best(lambda: continuous(model, curve))
    floor = _ik_floor(model, walk)
    result = continuous(model, curve)
    print(
        f"continuous, 1000-vertex polyline: {t * 1000:.1f} ms  (IK floor at its vertices {floor * 1000:.2f} ms, "
        f"x{t / floor:.0f}); feasible {result['feasible']} in {result['aspect']}"
    )
    sweep = np.stack([np.linspace(-4.0, 11.0, 1000), 6.0 + 4.0 * np.sin(np.linspace(0, 6 * np.pi, 1000))], axis=1)
    crossing = make_curve({"type": "polyline", "points": sweep.tolist()})
    t = _best(lambda: continuous(model, crossing))
    result = continuous(model, crossing)
    print(
        f"continuous, 1000-vertex polyline crossing singularities: {t * 1000:.1f} ms; "
        f"{len(result['pieces'])} piece(s), feasible {result['feasible']}, {result['diagnostics'].get('reason')}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="skip the uniform-grid labelling")
    ap.add_argument("--queries", action="store_true", help="only the query benchmarks")
    args = ap.parse_args()
    if not args.queries:
        engine(args.quick)
    queries()


if __name__ == "__main__":
    main()
