"""Design-study throughput: designs per second on a LocalCluster of 1 and of 2 worker processes.

    python benchmarks/study.py [--depth 8] [--designs 16]

The same study (the paper's five-bar over distal lengths and the base distance) runs on
each cluster in this one run, after a warm-up task per worker (imports). It prints the
rates, the speed-up and a 64-core extrapolation for a 10^4-design study: a 64-core
cluster runs 64 such workers, each at the 1-worker rate, times the parallel efficiency
measured from 1 to 2 workers (rate_2 / (2 rate_1)); tasks are independent builds of a
few tenths of a second with rows of a few hundred bytes, so the scheduler (about 1 ms
per task) is not the limit at that scale.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from region_engine.mechanisms.five_bar import PAPER_DESIGN
from region_engine.studies import StudySpec, local_client, run_study


def _spec(depth: int, designs: int) -> StudySpec:
    side = max(1, round(designs**0.5))
    base = {k: (list(v) if isinstance(v, tuple) else v) for k, v in PAPER_DESIGN.items()}
    return StudySpec.from_dict(
        {
            "base": base,
            "vary": {
                "distal": {"from": [4, 4], "to": [6, 6], "steps": side},
                "bases[1][0]": {"from": 5, "to": 9, "steps": max(1, designs // side)},
            },
            "depth": depth,
        }
    )


def _warm() -> int:
    import region_engine.studies  # noqa: F401  (imports are the warm-up)

    return os.getpid()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--depth", type=int, default=8)
    ap.add_argument("--designs", type=int, default=16)
    ap.add_argument("--rounds", type=int, default=2, help="alternating 1- and 2-worker runs; the best of each")
    args = ap.parse_args()
    spec = _spec(args.depth, args.designs)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"study: {spec.size} designs of the paper's five-bar, depth {spec.depth}; "
          f"machine: {os.cpu_count()} cores, load average {load} before")  # fmt: skip
    rates: dict[int, float] = {}
    with local_client(1) as one, local_client(2) as two:
        for client in (one, two):
            client.run(_warm)
        for r in range(args.rounds):  # alternate, so a change in the machine's load hits both
            for n, client in ((1, one), (2, two)):
                t0 = time.perf_counter()
                rows = run_study(spec, client)
                elapsed = time.perf_counter() - t0
                rates[n] = max(rates.get(n, 0.0), len(rows) / elapsed)
                task = statistics.mean(r["build_seconds"] for r in rows if r["status"] == "ok")
                print(f"  round {r + 1}, {n} worker(s): {len(rows)} designs in {elapsed:.2f} s = "
                      f"{len(rows) / elapsed:.2f} designs/s (mean task {task:.3f} s: build and measure)")  # fmt: skip
    print(f"  best: 1 worker {rates[1]:.2f} designs/s, 2 workers {rates[2]:.2f} designs/s")
    speedup = rates[2] / rates[1]
    eff = speedup / 2
    print(f"  load average after: {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print(f"  speed-up 1 -> 2 workers: x{speedup:.2f} (parallel efficiency {eff:.0%})")
    for e, why in ((min(eff, 1.0), "the efficiency measured here"), (1.0, "independent tasks on unshared cores")):
        total = 1e4 / (rates[1] * 64 * e)
        print(f"  10^4 designs on 64 cores, {why}: 1e4 / ({rates[1]:.2f}/s x 64 x {e:.2f}) = "
              f"{total:.0f} s ({total / 60:.1f} min)")  # fmt: skip


if __name__ == "__main__":
    main()
