"""What a stronger boundary certificate could save (issue 11's 50x target), measured:

    python benchmarks/boundary_cells.py [--design innocenti] [--levels 0 7]

For each level L, every cell of the uniform 2^L-per-axis grid over the design's box is enclosed
once (`mech.enclose`, working mode by working mode) and sorted: inside (certified, one det A
sign), outside, and the undecided (boundary) cells split by why they are undecided: exactly one
leg's limits crossed with det A's sign proven ("one leg surface"), only det A's sign unproven
("det surface"), or more ("other"). A tree that stopped at cells crossed by one smooth
surface (a certificate no consumer of the tree reads today) would refine only "other": its
evaluations are about 8 x (the sum over levels of the cells still to refine), printed as a
bound against the uniform grid at depth 8. The bound ignores what aspects, necks, volumes and
slices would need inside such leaves, which is the redesign's hard part.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path[:0] = [str(Path(__file__).resolve().parent.parent), str(Path(__file__).resolve().parent.parent / "tests")]
import reference3 as ref3  # noqa: E402

from region_engine import design_from_dict  # noqa: E402
from region_engine.mechanisms.mechanism import ALL, NONE, PARTIAL  # noqa: E402

DESIGNS = {"innocenti": ref3.INNOCENTI_3RPR, "rrr-symmetric": ref3.RRR_SYMMETRIC, "rrr-limited": ref3.RRR_LIMITED}


def classify(mech, lo: np.ndarray, hi: np.ndarray, level: int) -> dict[str, int]:
    n = 2**level
    idx = np.stack(np.meshgrid(*(np.arange(n),) * len(lo), indexing="ij"), -1).reshape(-1, len(lo))
    width = (hi - lo) / n
    out = dict.fromkeys(("cells", "inside", "outside", "boundary", "one leg surface", "det surface", "other"), 0)
    for mode in mech.modes:
        e = mech.enclose(lo + idx * width, lo + (idx + 1) * width, mode)
        det_proven = e.det_sign != 0
        outside = (e.reach == NONE).any(1) | (e.limits == NONE).any(1)
        inside = (e.reach == ALL).all(1) & (e.limits == ALL).all(1) & det_proven
        boundary = ~inside & ~outside
        crossed = ((e.reach == PARTIAL) | (e.limits == PARTIAL)).sum(1)
        one_leg = boundary & det_proven & (crossed == 1)
        det_only = boundary & ~det_proven & (crossed == 0)
        for key, mask in (("inside", inside), ("outside", outside), ("boundary", boundary),
                          ("one leg surface", one_leg), ("det surface", det_only)):  # fmt: skip
            out[key] += int(mask.sum())
        out["other"] += int((boundary & ~one_leg & ~det_only).sum())
        out["cells"] += len(idx)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--design", choices=sorted(DESIGNS), default="innocenti")
    ap.add_argument("--levels", type=int, nargs=2, default=[0, 7], metavar=("FIRST", "LAST"))
    args = ap.parse_args()
    mech = design_from_dict(DESIGNS[args.design])
    lo, hi = (np.asarray(b, dtype=float) for b in mech.workspace_box())
    print(f"{args.design}: {len(mech.modes)} working mode(s), box {lo.round(3).tolist()} .. {hi.round(3).tolist()}")
    still = 0  # cells to refine, over the levels
    for level in range(args.levels[0], args.levels[1] + 1):
        t = time.perf_counter()
        c = classify(mech, lo, hi, level)
        still += c["other"]
        print(f"L{level}: " + "  ".join(f"{k} {v}" for k, v in c.items()) + f"  ({time.perf_counter() - t:.1f} s)")
    grid = len(mech.modes) * 8 ** (args.levels[1] + 1)
    evals = len(mech.modes) + 8 * still  # the roots, and the children of every cell refined
    print(f"refining only 'other' down to depth {args.levels[1] + 1}: about {evals} evaluations, "
          f"{grid / evals:.0f}x fewer than the uniform grid of that depth ({grid})")  # fmt: skip


if __name__ == "__main__":
    main()
