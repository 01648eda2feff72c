"""Benchmarks of the 3-DOF designs (3-RPR, 3-RRR); prints its figures (README holds the last run).

    python benchmarks/three_dof.py --design innocenti --depth 8
    python benchmarks/three_dof.py --design rrr-folding-limited --depth 8   # issue 23's held-out designs
    python benchmarks/three_dof.py --design rrr-folding --depth 8
    python benchmarks/three_dof.py --design rrr-limited --depth 8 --no-reference

The uniform grid at the tree's resolution (2^depth cells per axis, tests/reference3.py: each
pose classified once for every working mode) is the baseline, timed in the same run: its
classification alone, and with its components and N-regions, against the tree's build and
volumes (what the service needs before it is ready), CPU time and wall time.

Each run is one process, so the peak memory printed (ru_maxrss, taken before the exports and the
reference grid) is that build's. Then the pictures and exports of the service: slices at the
orientations regions.png draws, a slice's GeoJSON body as GET /regions?phi= serialises it,
regions.png, and the VTU file of the largest N-region (GET /regions/{id}.vtu). The reference is
tests/reference3.py's uniform grid of cell centres (its own kinematics, scipy.ndimage.label per
mode and sign, periodic merge in phi). Absolute times depend on the machine's load (shared with
other jobs: see `load average` printed at the start).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import reference3 as ref
from three_dof_checks import false_connected, false_inside

from region_engine import build_model, design_from_dict, load, save
from region_engine.mechanisms.mechanism import mode_name, sign_name
from region_engine.paving.labels import is_connected
from region_engine.regions.geometry3 import slice_geometry
from region_engine.regions.pictures import slice_orientations
from region_engine.regions.volumes import aspect_parts
from region_engine.tasks.continuous import continuous
from region_engine.tasks.curves import make_curve
from region_engine.tasks.locate import locate


def _classes(model, fraction: float) -> dict:
    total = model.volumes["workspace"]["estimate"]
    out: dict = {}
    for a, v in zip(model.aspects, model.volumes["aspects"], strict=True):
        if v["estimate"] >= fraction * total:
            out.setdefault((mode_name(a.mode), sign_name(a.sign)), []).append(v["estimate"])
    return {k: sorted(v, reverse=True) for k, v in out.items()}


@contextlib.contextmanager
def _counting_certificate(mech) -> Iterator[list[int]]:
    """Counts the boxes the connectedness proof (paving/retraction.py) has the mechanism enclose
    meanwhile (`constraint_boxes`: cells, faces, edges; with gradients / values only)."""
    counts = [0, 0]
    boxes = getattr(mech, "constraint_boxes", None)
    if boxes is None:
        yield counts
        return

    def counted(lo, hi, mode=(), gradients=False):
        counts[0 if gradients else 1] += len(lo)
        return boxes(lo, hi, mode, gradients)

    mech.constraint_boxes = counted
    try:
        yield counts
    finally:
        del mech.constraint_boxes


def run(name: str, depth: int, reference: bool, fraction: float = 0.005, grids: tuple[int, ...] = ()) -> None:
    design = ref.DESIGNS3[name]
    mech = design_from_dict(design)
    print(f"# {name} ({mech.kind}), depth {depth}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    t, c = time.perf_counter(), time.process_time()
    with _counting_certificate(mech) as boxes:
        model = build_model(mech, depth)
    build, build_cpu = time.perf_counter() - t, time.process_time() - c
    st = model.stats
    poses = 8**depth
    leaves = sum(len(tr.label) for tr in model.trees)
    leaf_bytes = sum(tr.level.nbytes + tr.index.nbytes + tr.label.nbytes for tr in model.trees)
    print(f"  build {build:.1f} s, CPU {build_cpu:.1f} s (trees {st['tree_seconds']:.1f} s), {len(mech.modes)} sheets")
    print(
        f"  boxes enclosed {st['boxes_enclosed']} (each once for every working mode asking) vs the uniform grid's "
        f"{poses} poses ({poses / st['boxes_enclosed']:.1f}x fewer); box-mode evaluations {st['cells_evaluated']} vs "
        f"{len(mech.modes) * poses} ({len(mech.modes) * poses / st['cells_evaluated']:.1f}x fewer); leaves {leaves} "
        f"({leaf_bytes / 2**20:.1f} MB as arrays)"
    )
    connected = sum(int(is_connected(tr.label).sum()) for tr in model.trees)
    print(f"  connected leaves {connected} (valid parts proven connected, stopped above the deepest level)")
    if boxes[0]:
        print(
            f"  the connectedness proof enclosed {boxes[0]} boxes with gradients (undecided cells, their faces and "
            f"edges) and {boxes[1]} without, in the tree and in the aspects' face checks"
        )
    print(f"  aspects {len(model.aspects)}, N-regions {len(model.regions)}, transitions {len(model.transitions)}")
    t, c = time.perf_counter(), time.process_time()
    vols = model.volumes
    vol_wall, vol_cpu = time.perf_counter() - t, time.process_time() - c
    print(f"  volumes {vol_wall:.1f} s (CPU {vol_cpu:.1f} s); workspace {vols['workspace']}")
    print(f"  peak memory after build and volumes {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    t = time.perf_counter()
    _ = model.geometry
    print(f"  xy projection {time.perf_counter() - t:.1f} s")
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        save(model, tmp)
        t_save = time.perf_counter() - t
        t = time.perf_counter()
        back = load(tmp, mech, depth)
        print(f"  save {t_save:.1f} s, load {time.perf_counter() - t:.2f} s")
    rng = np.random.default_rng(0)
    lo, hi = model.box
    pts = lo + rng.random((10_000, 3)) * (hi - lo)
    locate(back, pts[:100])
    t = time.perf_counter()
    loc = locate(back, pts)
    t_loc = time.perf_counter() - t
    print(f"  locate 10,000 poses {1000 * t_loc:.0f} ms ({int(loc.valid.any(axis=1).sum())} with a configuration)")
    # a 1000-vertex polyline: a small random walk around a pose deep in the largest aspect
    a = int(np.argmax([v["estimate"] for v in vols["aspects"]]))
    tree = model.trees[model.aspects[a].sheet]
    ids = np.flatnonzero(model.aspect_of[model.aspects[a].sheet] == a)
    big = ids[np.argmax(tree.volume(ids))]
    c_lo, c_hi = tree.bounds(np.array([big]))
    walk = 0.5 * (c_lo + c_hi) + (rng.random((1000, 3)) - 0.5) * 0.8 * (c_hi - c_lo)
    curve = make_curve({"type": "polyline", "points": walk.tolist()}, dim=3)
    t = time.perf_counter()
    res = continuous(back, curve)
    print(f"  1000-vertex polyline {1000 * (time.perf_counter() - t):.0f} ms (feasible {res['feasible']})")
    exports(back)
    if name == "rrr-folding-limited":
        missed_join(model)
    if not reference:
        return
    bad = false_inside(model, design, rng, 1_000_000)
    print(f"  false inside: {bad} of 1000000 sampled poses in inside cells (reference IK)")
    if any(is_connected(t.label).any() for t in model.trees):
        bad = false_connected(model, design, rng, 1_000_000)
        print(f"  false empty parts: {bad} of 1000000 sampled poses in connected cells (reference IK)")
    mine = _classes(model, fraction)
    total_mine = vols["workspace"]["estimate"]
    my_regions = sorted(
        ((r.sign, v["estimate"]) for r, v in zip(model.regions, vols["regions"], strict=True)
         if v["estimate"] >= fraction * total_mine), key=lambda x: (x[0], -x[1]))  # fmt: skip
    for n in grids or (2**depth,):
        r_lo, r_hi = ref.default_box(design)
        t, c = time.perf_counter(), time.process_time()
        grid = ref.pose_grid(design, tuple((r_hi - r_lo) / n))
        g_wall, g_cpu = time.perf_counter() - t, time.process_time() - c
        comps = ref.components(grid, samples=False)
        total = ref.workspace_volume(grid)
        l_wall = time.perf_counter() - t
        regions = ref.n_regions(grid)
        n_wall, n_cpu = time.perf_counter() - t, time.process_time() - c
        theirs: dict = {}
        for comp in ref.significant(comps, total, fraction):
            theirs.setdefault((comp["mode"], comp["sign"]), []).append(comp["volume"])
        theirs = {k: sorted(v, reverse=True) for k, v in theirs.items()}
        same = {k: len(v) for k, v in mine.items()} == {k: len(v) for k, v in theirs.items()}
        print(f"  reference grid {n}^3: workspace {total:.6g} (engine {total_mine:.6g}); aspects over {fraction:.1%}: "
              f"engine {sum(map(len, mine.values()))}, grid {sum(map(len, theirs.values()))}, "
              f"counts per class equal: {same}")  # fmt: skip
        worst, where = 0.0, None
        for k in sorted(set(mine) | set(theirs)):
            e, g = mine.get(k, []), theirs.get(k, [])
            if len(e) == len(g):
                rel = [x / y - 1 for x, y in zip(e, g, strict=True) if y >= 0.01 * total]
                if max(map(abs, rel), default=0.0) > worst:
                    worst, where = max(map(abs, rel)), k
            else:
                print(f"    {k}: engine {np.round(e, 3).tolist()} vs grid {np.round(g, 3).tolist()}")
        print(f"    largest volume difference over matched aspects over 1%: {100 * worst:.2f}% ({where})")
        grid_regions = sorted(((r["sign"], r["volume"]) for r in regions if r["volume"] >= fraction * total),
                              key=lambda x: (x[0], -x[1]))  # fmt: skip
        print(f"    N-regions over {fraction:.1%}: engine {len(my_regions)} {_fmt(my_regions)}, "
              f"grid {len(grid_regions)} {_fmt(grid_regions)}")  # fmt: skip
        if n == 2**depth:
            print(f"  uniform grid at the tree's resolution ({n}^3): classify {g_wall:.1f} s (CPU {g_cpu:.1f} s), with "
                  f"components {l_wall:.1f} s, with N-regions {n_wall:.1f} s (CPU {n_cpu:.1f} s); the tree's build and "
                  f"volumes {build + vol_wall:.1f} s (CPU {build_cpu + vol_cpu:.1f} s): the tree takes "
                  f"{(build_cpu + vol_cpu) / g_cpu:.2f}x the CPU of the grid's classification alone, "
                  f"{(build_cpu + vol_cpu) / n_cpu:.2f}x that of the grid with its regions")  # fmt: skip


def _fmt(regions: list) -> str:
    return "[" + ", ".join(f"{'+' if s > 0 else '-'} {v:.2f}" for s, v in regions) + "]"


# issue 23's missed join (held-out limited 3-RRR): S's `-+-` configuration and P2's `-++` one
S_POSE = [2.4279430485072986, 0.5698879467236164, 1.9334781808263832]
P2_POSE = [3.50376033, 1.333782, 1.95945623]


def missed_join(model) -> None:
    """Where the model puts S's `-+-` configuration and P2's `-++` one: one N-region (the issue's
    join, through leg 3 stretched) or two."""
    names = [mode_name(m) for m in model.modes]
    loc = locate(model, np.asarray([S_POSE, P2_POSE]))
    a, b = int(loc.aspect[0, names.index("-+-")]), int(loc.aspect[1, names.index("-++")])
    got = [(model.aspects[x].id, model.aspects[x].region) if x >= 0 else None for x in (a, b)]
    joined = a >= 0 and b >= 0 and model.aspects[a].region == model.aspects[b].region
    print(f"  the issue's join: S (-+-) in {got[0]}, P2 (-++) in {got[1]}: one N-region {joined}")


def exports(model) -> None:
    """Slices, a slice's GeoJSON body, regions.png and the largest N-region's VTU file, timed."""
    from app.formats.geojson import features
    from app.formats.render import render_png
    from app.formats.vtu import region_mesh, write_vtu

    t = time.perf_counter()
    aspect_parts(model)  # once per model (the service: at start-up, with the projection); slices reuse it
    print(f"  aspect parts of the loaded model {time.perf_counter() - t:.1f} s (once per model)")
    phis = slice_orientations(model)
    times = []
    for phi in phis:
        t = time.perf_counter()
        slice_geometry(model, phi)
        times.append(time.perf_counter() - t)
    shown = ", ".join(f"{phi:.2f}: {1000 * s:.0f}" for phi, s in zip(phis, times, strict=True))
    print(f"  slice_geometry at phi {shown} ms")
    phi = phis[len(phis) // 2]
    t = time.perf_counter()
    body = {"type": "FeatureCollection", "features": features(model, None, "estimate", phi)}
    raw = json.dumps(body, separators=(",", ":")).encode()  # as the service serialises it
    print(f"  GeoJSON body of the slice at phi {phi:.2f} (slice included): {1000 * (time.perf_counter() - t):.0f} ms, "
          f"{len(raw) / 1024:.0f} KB, {len(body['features'])} features")  # fmt: skip
    t = time.perf_counter()
    png = render_png(model)
    print(
        f"  regions.png (projection and {len(phis)} slices) {time.perf_counter() - t:.1f} s, {len(png) / 1024:.0f} KB"
    )
    vols = model.volumes["regions"]
    big = max(range(len(model.regions)), key=lambda r: vols[r]["estimate"])
    rid = model.regions[big].id
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        mesh = region_mesh(model, rid)
        t_mesh = time.perf_counter() - t
        path = Path(tmp) / f"{rid}.vtu"
        t = time.perf_counter()
        write_vtu(mesh, path)
        t_write = time.perf_counter() - t
        size = path.stat().st_size / 2**20
        print(f"  VTU of {rid} (largest N-region, {len(mesh.cells[0].data)} hexahedra): {size:.1f} MB, "
              f"mesh {t_mesh:.1f} s + write {t_write:.1f} s")  # fmt: skip
    print(f"  peak memory after the exports {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--design", choices=sorted(ref.DESIGNS3), default="innocenti")
    p.add_argument("--depth", type=int, default=8)
    p.add_argument("--no-reference", action="store_true", help="skip the reference grid and sampling checks")
    p.add_argument("--grid", type=int, nargs="*", default=[], help="reference resolutions (default 2^depth)")
    a = p.parse_args()
    run(a.design, a.depth, not a.no_reference, grids=tuple(a.grid))


if __name__ == "__main__":
    main()
