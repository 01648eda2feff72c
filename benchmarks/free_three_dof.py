"""Free-aspects of the 3-DOF robots (issue 26): the build with an obstacle (and link collisions)
against the plain build at the same depth, and the model against the tests' independent free grid
(tests/reference3_free.py) at the same resolution.

    python benchmarks/free_three_dof.py [--design NAME ...] [--depth 7] [--grid 128] [--samples 1000000]
        [--curves 0] [--builds 1]

Per design: build times (wall and CPU) of the plain design and of the constrained one, in one run;
free-aspect classes over 0.5% of the workspace, engine estimate against the grid's cell counts
(counts and volumes; the grid's components cut at walls, reference3_free.free_labels), N-regions
over 0.5% on both sides, and the poses of inside cells that the
reference finds not valid-free with the cell's det A sign (false inside) among `--samples` poses
drawn by volume; with `--curves N`, N random pose segments per reason (obstacle, link collision)
whose first failure is that constraint: the engine's `fails_at` against the reference's bisection.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import reference3 as ref  # noqa: E402
import reference3_free as rf  # noqa: E402
from test_free_three_dof import _segment_case  # noqa: E402

from region_engine import build_model, design_from_dict  # noqa: E402
from region_engine.mechanisms.mechanism import mode_name, sign_name  # noqa: E402
from region_engine.paving.labels import label_sign  # noqa: E402
from region_engine.tasks.continuous import continuous  # noqa: E402
from region_engine.tasks.curves import make_curve  # noqa: E402

SPLIT = {"type": "circle", "center": [20.0, 5.0], "radius": 3.0}
RRR_OBSTACLE = {"type": "circle", "center": [0.0, -6.0], "radius": 1.5}
DESIGNS = {
    "innocenti-circle": {**ref.INNOCENTI_3RPR, "obstacles": [SPLIT]},
    "innocenti-circle-collisions": {**ref.INNOCENTI_3RPR, "obstacles": [SPLIT], "link_collisions": True},
    "rrr-symmetric-circle": {**ref.RRR_SYMMETRIC, "obstacles": [RRR_OBSTACLE]},
    "rrr-symmetric-circle-collisions": {**ref.RRR_SYMMETRIC, "obstacles": [RRR_OBSTACLE], "link_collisions": True},
}
PLAIN_KEYS = ("obstacles", "link_radius", "link_collisions")
FRACTION = 0.005


def timed(design: dict, depth: int):
    t0, c0 = time.perf_counter(), time.process_time()
    model = build_model(design_from_dict(design), depth)
    return model, time.perf_counter() - t0, time.process_time() - c0


def engine_classes(model) -> dict:
    vols = model.volumes
    total = vols["workspace"]["estimate"]
    out: dict = {}
    for a, v in zip(model.aspects, vols["aspects"], strict=True):
        if v["estimate"] >= FRACTION * total:
            out.setdefault((mode_name(a.mode), sign_name(a.sign)), []).append(v["estimate"])
    return {k: sorted(v, reverse=True) for k, v in out.items()}


def false_inside(model, design: dict, samples: int, rng: np.random.Generator) -> tuple[int, int]:
    bad = seen = 0
    for mode, tree in zip(model.modes, model.trees, strict=True):
        ids = np.flatnonzero(label_sign(tree.label) != 0)
        if len(ids) == 0:
            continue
        vol = tree.volume(ids)
        k = samples // len(model.modes)
        for start in range(0, k, 200_000):
            pick = rng.choice(ids, size=min(200_000, k - start), p=vol / vol.sum())
            lo, hi = tree.bounds(pick)
            pts = lo + rng.random(lo.shape) * (hi - lo)
            sign = rf.free_signs(design, pts, (mode_name(mode),))[mode_name(mode)]
            bad += int((sign != label_sign(tree.label[pick])).sum())
            seen += len(pick)
    return bad, seen


def first_contacts(model, design: dict, curves: int) -> None:
    """Per reason: how far the engine's first contact is from the reference's bisection (max), and
    how often it names that reason, over `curves` segments."""
    reasons = ["obstacle"] + (["link-collision"] if design.get("link_collisions") else [])
    for reason in reasons:
        errs, named, secs = [], 0, []
        for seed in range(curves):
            rng = np.random.default_rng(100 + seed)
            mode = mode_name(model.modes[int(rng.integers(len(model.modes)))])
            try:
                p0, p1, t_ref, _ = _segment_case(design, mode, reason, rng, model.mechanism)
            except AssertionError:
                continue
            t0 = time.perf_counter()
            r = continuous(model, make_curve({"type": "segment", "start": p0.tolist(), "end": p1.tolist()}, dim=3),
                           seconds=300)  # fmt: skip
            secs.append(time.perf_counter() - t0)
            m = next(x for x in r["modes"] if x["working_mode"] == mode)
            named += m["reason"] == reason
            errs.append(abs(m["fails_at"] - t_ref))
        if errs:
            print(f"  first contacts ({reason}): {len(errs)} segments, reason named {named}, "
                  f"|fails_at - bisection| max {max(errs):.2e}, median {np.median(errs):.2e}; "
                  f"tracking median {np.median(secs):.1f} s")  # fmt: skip


def report(name: str, design: dict, depth: int, n: int, samples: int, curves: int = 0, builds: int = 1) -> None:
    plain = {k: v for k, v in design.items() if k not in PLAIN_KEYS}
    runs = []
    for _ in range(builds):  # interleaved: the machine's load falls on both alike
        _, w_plain, c_plain = timed(plain, depth)
        model, w_free, c_free = timed(design, depth)
        runs.append((w_plain, c_plain, w_free, c_free))
    w_plain, c_plain, w_free, c_free = np.median(np.asarray(runs), axis=0)
    print(f"# {name}, depth {depth}; load average {os.getloadavg()[0]:.1f}")
    print(f"build plain {w_plain:.1f} s wall / {c_plain:.1f} s CPU; constrained {w_free:.1f} s / {c_free:.1f} s; "
          f"ratio {w_free / w_plain:.2f}x wall, {c_free / c_plain:.2f}x CPU (median of {builds})")  # fmt: skip
    if n == 0:
        return
    lo, hi = ref.default_box(design)
    t0 = time.perf_counter()
    grid = rf.free_grid(design, tuple((hi - lo) / n))
    total = ref.workspace_volume(grid)
    labels = rf.free_labels(grid)
    theirs: dict = {}
    for c in ref.significant(rf.free_components(grid, labels), total, FRACTION):
        theirs.setdefault((c["mode"], c["sign"]), []).append(c["volume"])
    regions = [r for r in rf.free_regions(grid, labels) if r["volume"] >= FRACTION * total]
    t_grid = time.perf_counter() - t0
    mine = engine_classes(model)
    est = model.volumes["workspace"]["estimate"]
    print(f"grid {n}^3 ({t_grid:.0f} s): workspace {total:.1f}; engine estimate {est:.1f} ({est / total - 1:+.2%})")
    for key in sorted(set(mine) | set(theirs)):
        a, b = mine.get(key, []), sorted(theirs.get(key, []), reverse=True)
        rel = [f"{x / y - 1:+.1%}" for x, y in zip(a, b, strict=False)]
        print(f"  {key[0] or '-':>4} {key[1]}: engine {len(a)} {[round(x, 1) for x in a]}; grid {len(b)} "
              f"{[round(x, 1) for x in b]}; {rel}")  # fmt: skip
    big = [v for v in model.volumes["regions"] if v["estimate"] >= FRACTION * total]
    print(f"  N-regions over {FRACTION:.1%}: engine {len(big)}, grid {len(regions)}")
    bad, seen = false_inside(model, design, samples, np.random.default_rng(0))
    print(f"  false inside: {bad} of {seen} sampled poses of inside cells")
    if curves:
        first_contacts(model, design, curves)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--design", nargs="+", choices=sorted(DESIGNS), default=sorted(DESIGNS))
    ap.add_argument("--depth", type=int, default=7)
    ap.add_argument("--grid", type=int, default=128, help="0: the builds only")
    ap.add_argument("--builds", type=int, default=1, help="plain and constrained builds, interleaved (median)")
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--curves", type=int, default=0)
    a = ap.parse_args()
    for name in a.design:
        report(name, DESIGNS[name], a.depth, a.grid, a.samples, a.curves, a.builds)


if __name__ == "__main__":
    main()
