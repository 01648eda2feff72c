"""Benchmarks of the 3-DOF designs (3-RPR, 3-RRR); prints its figures (README holds the last run).

    python benchmarks/three_dof.py --design innocenti --depth 8
    python benchmarks/three_dof.py --design rrr-limited --depth 7
    python benchmarks/three_dof.py --design rrr-limited --depth 8 --no-reference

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
from region_engine.mechanisms import three_rpr_parts as parts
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
def _counting_certificate() -> Iterator[list[int]]:
    """Counts the boxes three_rpr_parts encloses (constraint status, gradients) meanwhile."""
    counts = [0, 0]
    status, grads = parts.constraint_status, parts.pose_gradients

    def counted_status(mech, lo, hi):
        counts[0] += len(lo)
        return status(mech, lo, hi)

    def counted_grads(mech, lo, hi):
        counts[1] += len(lo)
        return grads(mech, lo, hi)

    parts.constraint_status, parts.pose_gradients = counted_status, counted_grads
    try:
        yield counts
    finally:
        parts.constraint_status, parts.pose_gradients = status, grads


def run(name: str, depth: int, reference: bool, fraction: float = 0.01, grids: tuple[int, ...] = ()) -> None:
    design = ref.DESIGNS3[name]
    mech = design_from_dict(design)
    print(f"# {name} ({mech.kind}), depth {depth}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    t = time.perf_counter()
    with _counting_certificate() as boxes:
        model = build_model(mech, depth)
    build = time.perf_counter() - t
    st = model.stats
    uniform = len(mech.modes) * 8**depth
    leaves = sum(len(tr.label) for tr in model.trees)
    leaf_bytes = sum(tr.level.nbytes + tr.index.nbytes + tr.label.nbytes for tr in model.trees)
    print(f"  build {build:.1f} s (trees {st['tree_seconds']:.1f} s), {len(mech.modes)} sheets")
    print(
        f"  cells evaluated {st['cells_evaluated']} vs uniform grid {uniform} ({uniform / st['cells_evaluated']:.1f}x"
        f" fewer); leaves {leaves} ({leaf_bytes / 2**20:.1f} MB as arrays)"
    )
    connected = sum(int(is_connected(tr.label).sum()) for tr in model.trees)
    print(f"  connected leaves {connected} (valid parts proven connected, stopped above the deepest level)")
    if boxes[0]:
        print(
            f"  the connectedness proof enclosed {boxes[0]} boxes (undecided cells, their faces and edges; "
            f"gradients {boxes[1]}), in the tree and in the aspects' face checks"
        )
    print(f"  aspects {len(model.aspects)}, N-regions {len(model.regions)}, transitions {len(model.transitions)}")
    t = time.perf_counter()
    vols = model.volumes
    print(f"  volumes {time.perf_counter() - t:.1f} s; workspace {vols['workspace']}")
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
    print(f"  peak memory {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    exports(back)
    if not reference:
        return
    bad = false_inside(model, design, rng, 1_000_000)
    print(f"  false inside: {bad} of 1000000 sampled poses in inside cells (reference IK)")
    if any(is_connected(t.label).any() for t in model.trees):
        bad = false_connected(model, design, rng, 1_000_000)
        print(f"  false empty parts: {bad} of 1000000 sampled poses in connected cells (reference IK)")
    mine = _classes(model, fraction)
    for n in grids or (2 ** (depth - 1), 2**depth):
        r_lo, r_hi = ref.default_box(design)
        t = time.perf_counter()
        grid = ref.pose_grid(design, tuple((r_hi - r_lo) / n))
        comps = ref.components(grid, samples=False)
        total = ref.workspace_volume(grid)
        theirs: dict = {}
        for c in ref.significant(comps, total, fraction):
            theirs.setdefault((c["mode"], c["sign"]), []).append(c["volume"])
        theirs = {k: sorted(v, reverse=True) for k, v in theirs.items()}
        same = {k: len(v) for k, v in mine.items()} == {k: len(v) for k, v in theirs.items()}
        print(
            f"  reference grid {n}^3 ({time.perf_counter() - t:.0f} s): workspace {total:.6g}; aspects over "
            f"{fraction:.0%}: engine {sum(map(len, mine.values()))}, grid {sum(map(len, theirs.values()))}, "
            f"counts per class equal: {same}"
        )
        worst, where = 0.0, None
        for k in sorted(set(mine) | set(theirs)):
            e, g = mine.get(k, []), theirs.get(k, [])
            if len(e) == len(g):
                rel = [x / y - 1 for x, y in zip(e, g, strict=True)]
                if max(map(abs, rel), default=0.0) > worst:
                    worst, where = max(map(abs, rel)), k
            else:
                print(f"    {k}: engine {np.round(e, 3).tolist()} vs grid {np.round(g, 3).tolist()}")
        print(f"    largest volume difference over matched aspects: {100 * worst:.2f}% ({where})")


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
    p.add_argument("--grid", type=int, nargs="*", default=[], help="reference resolutions (2^(depth-1) 2^depth)")
    a = p.parse_args()
    run(a.design, a.depth, not a.no_reference, grids=tuple(a.grid))


if __name__ == "__main__":
    main()
