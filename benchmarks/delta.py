"""Benchmark of Clavel's Delta (issue 24); prints its figures (README holds the last run).

    python benchmarks/delta.py --design limited --depth 7
    python benchmarks/delta.py --design limited --depth 8 --no-reference
    python benchmarks/delta.py --design full-turn --depth 6
    python benchmarks/delta.py --design full-turn --depth 7 --cache /tmp/delta7 --no-reference --compare-search

One build per process, from an empty cache: `load_or_build` (the trees, aspects, transitions,
regions, volumes, geometry and the save: what the service does before /ready), its wall and CPU
time, the cells it evaluated (each box once per working mode asking) against the uniform grid at
the same depth (2^depth cells per axis, every cell in every one of the eight modes), the peak
memory (ru_maxrss, before the reference grid), locating 10,000 random poses of the box (before and
after `warm`, which the service runs on every model it loads: then locate's IK is compiled), and
counts and volumes against tests/reference_delta.py's grid at the same resolution (its
classification timed in the same run: the simplest honest baseline). Absolute times depend on the
machine's load (shared: `load average` is printed first). `--cache DIR`: the model loaded from (or
built once into) DIR rather than an empty cache; `--compare-search`: locate also timed with the local
check's search for a singular pose on open pieces turned off (paving/certify.py, `witness`), the two
alternated in one process, and their answers compared.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import reference_delta as ref

from region_engine import design_from_dict
from region_engine.mechanisms.mechanism import mode_name
from region_engine.paving import certify
from region_engine.paving.labels import label_sign
from region_engine.persistence import load_or_build
from region_engine.tasks.locate import locate
from region_engine.tasks.warm import warm

DESIGNS = {"limited": ref.DELTA, "full-turn": ref.DELTA_FULL_TURN}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--design", choices=sorted(DESIGNS), default="limited")
    ap.add_argument("--depth", type=int, default=7)
    ap.add_argument("--no-reference", action="store_true")
    ap.add_argument("--samples", type=int, default=1_000_000, help="poses sampled in inside cells")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs of locating 10,000 poses")
    ap.add_argument("--grid", type=int, default=0, help="the reference grid's cells per axis (default 2^depth)")
    ap.add_argument("--cache", help="a cache directory to load the model from (built into it once)")
    ap.add_argument("--compare-search", action="store_true", help="locate also without the singular-pose search")
    args = ap.parse_args()
    design = DESIGNS[args.design]
    print(f"# delta {args.design}, depth {args.depth}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    mech = design_from_dict(design)
    with tempfile.TemporaryDirectory() as empty:
        w0, c0 = time.perf_counter(), time.process_time()
        model, how, _ = load_or_build(mech, args.depth, args.cache or empty)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    s = model.stats
    grid_cells = 8**args.depth
    source = f"from --cache ({how})" if args.cache else f"from an empty cache ({how})"
    print(f"build {source}: {wall:.1f} s wall, {cpu:.1f} s CPU (trees when built {s['tree_seconds']:.1f} s)")
    print(f"cells evaluated {s['cells_evaluated']:,} vs the grid's {8 * grid_cells:,} (8 modes x {grid_cells:,}): "
          f"{8 * grid_cells / s['cells_evaluated']:.1f}x fewer; distinct boxes {s['boxes_enclosed']:,} "
          f"vs {grid_cells:,}: {grid_cells / s['boxes_enclosed']:.1f}x; leaves {s['leaves']:,}")  # fmt: skip
    print(f"peak memory {peak:.0f} MB")
    lo, hi = model.box
    pts = lo + np.random.default_rng(0).random((10_000, 3)) * (hi - lo)
    for warm_first in (False, True):  # numpy's IK; once warm (as a served model), the compiled one
        if warm_first:
            warm(model)
        locate(model, pts[:100])
        times, cpu = [], []
        for _ in range(args.repeat):
            t, c = time.perf_counter(), time.process_time()
            locate(model, pts)
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        print(f"locate 10,000 poses{', warm' if warm_first else ''}: min {1e3 * min(times):.0f} ms, median "
              f"{1e3 * float(np.median(times)):.0f} ms (CPU min {1e3 * min(cpu):.0f}, median "
              f"{1e3 * float(np.median(cpu)):.0f} ms: on a shared machine, about the idle wall time)")  # fmt: skip
    if args.compare_search:
        compare_search(model, pts, args.repeat)
    vols = model.volumes
    total = vols["workspace"]["estimate"]
    big = [(mode_name(a.mode), "+" if a.sign > 0 else "-", v["estimate"])
           for a, v in zip(model.aspects, vols["aspects"], strict=True) if v["estimate"] > 0.005 * total]  # fmt: skip
    regions = [v["estimate"] for v in vols["regions"] if v["estimate"] > 0.005 * total]
    print(f"engine: workspace {total:.6f} (inner {vols['workspace']['inner']:.6f}, outer "
          f"{vols['workspace']['outer']:.6f}), aspects over 0.5% {len(big)} of {len(model.aspects)}, "
          f"N-regions over 0.5% {len(regions)} of {len(model.regions)}, "
          f"transitions {len(model.transitions)}")  # fmt: skip
    rng = np.random.default_rng(1)
    bad = checked = 0
    sheets = [(mode, tree) for mode, tree in zip(model.modes, model.trees, strict=True)
              if (label_sign(tree.label) != 0).any()]  # fmt: skip
    per = args.samples // max(1, len(sheets))
    for mode, tree in sheets:
        ids = np.flatnonzero(label_sign(tree.label) != 0)
        vol = tree.volume(ids)
        pick = rng.choice(ids, size=per, p=vol / vol.sum())
        c_lo, c_hi = tree.bounds(pick)
        p = c_lo + rng.random(c_lo.shape) * (c_hi - c_lo)
        bad += int((ref.exact_sign(design, p, mode_name(mode)) != label_sign(tree.label[pick])).sum())
        checked += per
    print(f"false inside: {bad} of {checked:,} poses sampled in inside cells")
    if args.no_reference:
        return
    n = args.grid or 2**args.depth
    w0 = time.perf_counter()
    g = ref.grid(design, n)
    t_grid = time.perf_counter() - w0
    maps, comps = ref.components(g)
    ref_total = ref.workspace_volume(g)
    theirs = sorted((c["mode"], c["sign"], c["volume"]) for c in ref.significant(comps, ref_total))
    ref_regions = ref.significant(ref.n_regions(g, maps, comps), ref_total)
    t_all = time.perf_counter() - w0
    print(f"reference grid {n}^3: classification {t_grid:.1f} s, with components and N-regions {t_all:.1f} s; "
          f"workspace {ref_total:.6f} ({100 * (total / ref_total - 1):+.2f}%), aspects over 0.5% {len(theirs)}, "
          f"N-regions over 0.5% {len(ref_regions)}")  # fmt: skip
    mine = sorted(big)
    if [m[:2] for m in mine] == [t[:2] for t in theirs]:
        worst = max(abs(m[2] / t[2] - 1) for m, t in zip(mine, theirs, strict=True))
        print(f"aspects: same (mode, sign) classes; worst volume difference {100 * worst:.2f}%")
    else:
        print(f"aspects differ: engine {[m[:2] for m in mine]}, grid {[t[:2] for t in theirs]}")
    match_aspects(model, g, maps, comps, ref_total)


def match_aspects(model, g, maps: dict, comps: list[dict], ref_total: float, per: int = 400) -> None:
    """Engine aspects against the grid's components, by where `per` random poses of each aspect's
    inside leaves fall (a grid cell of a component of the aspect's mode and sign): an aspect whose
    poses fall in two components joins what the grid keeps apart; a component over 0.5% holding
    no aspect, or two, is one the engine misses or splits; volumes (shares of the workspace) of
    one-to-one pairs compared."""
    rng = np.random.default_rng(0)
    names = [mode_name(m) for m in model.modes]
    held: dict[int, list[int]] = {}
    spanning = 0
    for i, a in enumerate(model.aspects):
        s = names.index(mode_name(a.mode))
        ids = np.flatnonzero(model.aspect_of[s] == i)
        if not len(ids):
            continue
        lo, hi = model.trees[s].bounds(rng.choice(ids, per))
        cell = np.clip(((lo + rng.random(lo.shape) * (hi - lo) - g.lo) / (g.hi - g.lo) * g.n).astype(int), 0, g.n - 1)
        found = set(maps[mode_name(a.mode)][tuple(cell.T)].tolist()) - {0}
        spanning += len(found) > 1
        for c in found:
            held.setdefault(c, []).append(i)
    est = model.volumes["workspace"]["estimate"]
    one, none, split, errors = 0, 0, [], []
    for c in ref.significant(comps, ref_total):
        mine = held.get(c["id"], [])
        share = c["volume"] / ref_total
        if len(mine) == 1:
            one += 1
            errors.append((abs(model.volumes["aspects"][mine[0]]["estimate"] / est / share - 1), share))
        elif not mine:
            none += 1
        else:
            split.append((c["mode"], c["sign"], round(100 * share, 2), len(mine)))
    worst = max((e for e, _ in errors), default=0.0)
    worst_big = max((e for e, share in errors if share > 0.05), default=0.0)
    print(f"matched: engine aspects in two or more grid components {spanning}; grid components over 0.5% "
          f"holding one engine aspect {one}, none {none}, several {len(split)} {split}; worst volume "
          f"difference of one-to-one pairs {100 * worst:.1f}%, of those over 5% {100 * worst_big:.2f}%")  # fmt: skip


def compare_search(model, pts: np.ndarray, repeat: int) -> None:
    """locate with and without the singular-pose search (WITNESS_LEVEL past MAX_HALVINGS: never),
    alternated, CPU times; the answers compared array by array."""
    level, cpu, answers = certify.WITNESS_LEVEL, {True: [], False: []}, {}
    try:
        for _ in range(repeat):
            for search in (False, True):
                certify.WITNESS_LEVEL = level if search else certify.MAX_HALVINGS + 1
                c = time.process_time()
                answers[search] = locate(model, pts)
                cpu[search].append(time.process_time() - c)
    finally:
        certify.WITNESS_LEVEL = level
    a, b = answers[False], answers[True]
    same = all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("valid", "det_sign", "aspect", "certified"))
    same &= np.array_equal(a.joints, b.joints, equal_nan=True)
    for search in (False, True):
        print(f"locate 10,000 poses, {'with' if search else 'without'} the singular-pose search: CPU min "
              f"{1e3 * min(cpu[search]):.0f} ms, median {1e3 * float(np.median(cpu[search])):.0f} ms")  # fmt: skip
    print(f"  ratio of medians {np.median(cpu[False]) / np.median(cpu[True]):.1f}x; every answer the same: {same}; "
          f"load average {os.getloadavg()[0]:.1f}")  # fmt: skip


if __name__ == "__main__":
    main()
