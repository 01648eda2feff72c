"""Design-study throughput: designs per second on a LocalCluster of 1 and of 2 worker processes.

    python benchmarks/study.py [--depth 8] [--designs 16]

The same study (the paper's five-bar over distal lengths and the base distance) runs on
each cluster in this one run, after a warm-up task per worker (imports), in rounds of a
1-worker run then a 2-worker run. It prints the rates, the speed-up, the workers' CPU
seconds per design, and two 64-core extrapolations for a 10^4-design study: 64 workers
each at the median 1-worker rate times the parallel efficiency measured from 1 to 2
workers (rate_2 / (2 rate_1), at most 1); and 10^4 x CPU per design / 64 cores, which does
not depend on what else the machine runs. Tasks are independent builds of a few tenths
of a second with rows of a few hundred bytes, so the scheduler (Dask documents up to about 1 ms
of overhead per task) is not the limit at that scale.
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


def _cpu() -> float:
    return time.process_time()  # this worker process's CPU seconds (all its threads)


def _round(client, spec: StudySpec) -> tuple[float, float, float]:
    """(designs/s wall clock, CPU seconds per design over the workers, mean task seconds)."""
    cpu0 = sum(client.run(_cpu).values())
    t0 = time.perf_counter()
    rows = run_study(spec, client)
    elapsed = time.perf_counter() - t0
    cpu = sum(client.run(_cpu).values()) - cpu0
    task = statistics.mean(r["build_seconds"] for r in rows if r["status"] == "ok")
    return len(rows) / elapsed, cpu / len(rows), task


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--depth", type=int, default=8)
    ap.add_argument("--designs", type=int, default=12)
    ap.add_argument("--rounds", type=int, default=3, help="rounds of a 1-worker run then a 2-worker run")
    args = ap.parse_args()
    spec = _spec(args.depth, args.designs)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"study: {spec.size} designs of the paper's five-bar, depth {spec.depth}; "
          f"machine: {os.cpu_count()} cores, load average {load} before")  # fmt: skip
    rate1, ratios, cpu1, cpu2 = [], [], [], []
    with local_client(1) as one, local_client(2) as two:
        for client in (one, two):
            client.run(_warm)
        for r in range(args.rounds):  # a pair per round, back to back: the load moves less within a pair
            (a, cpu_a, task_a), (b, cpu_b, task_b) = _round(one, spec), _round(two, spec)
            rate1.append(a)
            ratios.append(b / a)
            cpu1.append(cpu_a)
            cpu2.append(cpu_b)
            print(f"  round {r + 1}: 1 worker {a:.2f} designs/s (task {task_a:.3f} s, CPU {cpu_a:.3f} s), "
                  f"2 workers {b:.2f} designs/s (task {task_b:.3f} s, CPU {cpu_b:.3f} s): x{b / a:.2f}")  # fmt: skip
    print(f"  load average after: {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    r1, speedup, cpu = statistics.median(rate1), statistics.median(ratios), statistics.median(cpu1 + cpu2)
    eff = min(speedup / 2, 1.0)
    print(f"  median: 1 worker {r1:.2f} designs/s, speed-up 1 -> 2 workers x{speedup:.2f} (efficiency {eff:.0%}); "
          f"CPU per design {cpu:.3f} s (1 worker {statistics.median(cpu1):.3f} s, "
          f"2 workers {statistics.median(cpu2):.3f} s)")  # fmt: skip
    wall = 1e4 / (r1 * 64 * eff)
    print(f"  10^4 designs on 64 cores from the wall-clock rate: 1e4 / ({r1:.2f}/s x 64 x {eff:.2f}) = "
          f"{wall:.0f} s ({wall / 60:.1f} min)")  # fmt: skip
    by_cpu = 1e4 * cpu / 64
    print(f"  10^4 designs on 64 cores from the CPU per design: 1e4 x {cpu:.3f} s / 64 = "
          f"{by_cpu:.0f} s ({by_cpu / 60:.1f} min), if each core runs one worker unshared")  # fmt: skip


if __name__ == "__main__":
    main()
