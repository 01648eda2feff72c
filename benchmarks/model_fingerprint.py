"""A built model's fingerprint, to show that a speed-up changed no answer (the same model before and
after), and the build's CPU time.

    python benchmarks/model_fingerprint.py --design rrr-folding-limited --depth 7 --out after.json
    PYTHONPATH=/path/to/previous/checkout python benchmarks/model_fingerprint.py ... --out before.json
    python benchmarks/model_fingerprint.py --compare before.json after.json

The fingerprint: every tree's leaf count and SHA-1 of its labels, levels and indices, `aspect_of` and
`part_of` per sheet, the aspects (mode, sign), every transition with its point and joints, the
N-regions and the volumes. Designs: tests/reference3.py's DESIGNS3 and benchmarks/free_three_dof.py's.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "benchmarks")]

import reference3 as ref  # noqa: E402

from region_engine import build_model, design_from_dict  # noqa: E402


def _sha(a: np.ndarray) -> str:
    return hashlib.sha1(np.ascontiguousarray(a).tobytes()).hexdigest()


def fingerprint(model) -> dict:
    return {
        "trees": [[len(t.label), _sha(t.label), _sha(t.level), _sha(t.index)] for t in model.trees],
        "aspect_of": [_sha(a) for a in model.aspect_of],
        "part_of": [_sha(a) for a in model.part_of],
        "aspects": [[list(a.mode), int(a.sign)] for a in model.aspects],
        "transitions": [[t.a, t.b, t.leg, list(t.point), list(t.joints)] for t in model.transitions],
        "regions": [[r.id, r.sign, list(r.aspects)] for r in model.regions],
        "volumes": json.loads(json.dumps(model.volumes, default=float)),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--design", default="rrr-folding-limited")
    p.add_argument("--depth", type=int, default=7)
    p.add_argument("--out")
    p.add_argument("--compare", nargs=2, metavar=("A", "B"))
    a = p.parse_args()
    if a.compare:
        x, y = (json.loads(Path(f).read_text()) for f in a.compare)
        same = [k for k in x if x[k] == y.get(k)]
        print("same:", ", ".join(same) or "-", "| differ:", ", ".join(k for k in x if k not in same) or "-")
        sys.exit(0 if len(same) == len(x) else 1)
    if a.design in ref.DESIGNS3:
        design = ref.DESIGNS3[a.design]
    else:
        import free_three_dof

        design = free_three_dof.DESIGNS[a.design]
    mech = design_from_dict(design)
    t, w = time.process_time(), time.time()
    model = build_model(mech, a.depth)
    t1, w1 = time.process_time(), time.time()
    print(f"{a.design} depth {a.depth}: build {w1 - w:.1f} s wall, {t1 - t:.1f} s CPU", flush=True)
    out = fingerprint(model)  # the volumes are computed here
    print(f"volumes {time.time() - w1:.1f} s wall, {time.process_time() - t1:.1f} s CPU")
    if a.out:
        Path(a.out).write_text(json.dumps(out))


if __name__ == "__main__":
    main()
