"""Point location of 10,000 poses on a 3-DOF design: the vectorised local check against the
one-sheet-at-a-time version it replaced (tests/locate_reference.py), in one process, so the
ratio holds on a loaded machine; prints wall and CPU times (min and median of --repeat runs).

    python benchmarks/locate_3dof.py --design rrr-limited --depth 7 --cache /tmp/models

The model is loaded from --cache when there (persistence.load_or_build), else built and saved.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import reference3 as ref
from locate_reference import reference_locate

from region_engine import design_from_dict
from region_engine.persistence import load_or_build
from region_engine.tasks.locate import locate


def _times(f, repeat: int) -> tuple[np.ndarray, np.ndarray]:
    wall, cpu = [], []
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        f()
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    return 1000 * np.array(wall), 1000 * np.array(cpu)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--design", default="rrr-limited", choices=sorted(ref.DESIGNS3))
    ap.add_argument("--depth", type=int, default=7)
    ap.add_argument("--cache", default=None, help="model cache directory (default: build, do not save)")
    ap.add_argument("--repeat", type=int, default=10)
    args = ap.parse_args()
    mech = design_from_dict(ref.DESIGNS3[args.design])
    model, source, _ = load_or_build(mech, args.depth, args.cache)
    load = os.getloadavg()[0]
    print(f"# {args.design} depth {args.depth} ({source}); load average {load:.1f} on {os.cpu_count()} cores")
    rng = np.random.default_rng(0)  # the poses of benchmarks/three_dof.py
    lo, hi = model.box
    pts = lo + rng.random((10_000, 3)) * (hi - lo)
    fast, slow = locate(model, pts), reference_locate(model, pts)
    same = all(np.array_equal(getattr(fast, k), slow[k]) for k in ("valid", "det_sign", "aspect", "certified"))
    same &= np.array_equal(fast.joints, slow["joints"], equal_nan=True)
    local = int(((fast.aspect >= 0) & ~fast.certified).sum())
    print(f"  {int(fast.valid.sum())} configurations, {local} by the local check; same answers as before: {same}")
    runs = (("locate", lambda: locate(model, pts)), ("before (per sheet)", lambda: reference_locate(model, pts)))
    for name, f in runs:
        wall, cpu = _times(f, args.repeat)
        print(
            f"  {name}: wall min {wall.min():.0f} ms, median {np.median(wall):.0f} ms;"
            f" cpu min {cpu.min():.0f} ms, median {np.median(cpu):.0f} ms"
        )


if __name__ == "__main__":
    main()
