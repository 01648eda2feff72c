"""Motion plans served (issue 25): the request with `plan` against the same request without it,
over HTTP, in one run:

    python benchmarks/plan_service.py [--cache DIR] [--seconds 3] [--rounds 3]

One uvicorn worker serving the paper's five-bar (the default design, depth 11; its cache built
first and not timed); the task is benchmarks/plan.py's (the seeded 5-point task with one branch
change). After one planned request (a first plan's builds, reported), `wrk -t1 -c1` alternates
the request without `plan` (the fast lane) and with it, `rounds` times: the mean latency of each
(one connection: 1 / rate) and the ratio per round, the median ratio printed; beside it the
server's CPU time per request (/proc, user + system), which the machine's other load sways less. Only 127.0.0.1 is
contacted. Needs /usr/bin/wrk (Debian package `wrk`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))
from load import _cpu, lua, wrk  # noqa: E402
from plan import pick_task  # noqa: E402
from server import free_port, start, stop, wait_ready  # noqa: E402

from region_engine import design_from_dict, load_or_build  # noqa: E402
from region_engine.mechanisms.five_bar import PAPER_DESIGN  # noqa: E402

DEPTH = 11


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", help="model cache directory (default: a temporary one)")
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        cache = args.cache or tmp
        model = load_or_build(design_from_dict(PAPER_DESIGN), DEPTH, Path(cache))[0]
        task = pick_task(model, 1)
        port = free_port()
        proc = start({"FEASIBILITY_CACHE_DIR": cache, "FEASIBILITY_RESOLUTION": str(DEPTH)}, port)
        base = f"http://127.0.0.1:{port}"
        try:
            wait_ready(proc, base, timeout=600)
            url = base + "/feasible/point-to-point"
            plain, planned = {"points": task}, {"points": task, "plan": {}}
            t0 = time.perf_counter()
            first = httpx.post(url, json=planned, timeout=60).json()
            cold = time.perf_counter() - t0
            assert first["plan"] is not None, first["diagnostics"]
            size = len(httpx.post(url, json=planned, timeout=60).content)
            print(f"task {np.round(task, 4).tolist()}: {first['total_branch_changes']} branch change(s), plan of"
                  f" {len(first['plan']['points'])} points, response {size / 1e3:.0f} kB;"
                  f" first planned request {1e3 * cold:.0f} ms")  # fmt: skip
            rows = []
            for _ in range(args.rounds):
                got = []
                for body in (plain, planned):
                    c0 = _cpu(proc.pid)
                    r = wrk(url, lua("POST", body, {}), 1, args.seconds)
                    assert r["errors"] == 0, r
                    served = r["rate"] * max(1, round(args.seconds))
                    got.append((1e3 / r["rate"], 1e3 * (_cpu(proc.pid) - c0) / served))
                (a, ca), (b, cb) = got
                rows.append((a, b, ca, cb))
        finally:
            stop(proc)
    print(f"\n{'round':>5} {'without ms':>11} {'with ms':>9} {'ratio':>6}   server cpu per request")
    for k, (a, b, ca, cb) in enumerate(rows):
        print(f"{k:5d} {a:11.2f} {b:9.2f} {b / a:6.1f}   {ca:6.2f} ms {cb:6.2f} ms x{cb / ca:.1f}")
    ratios = [b / a for a, b, _, _ in rows]
    print(f"median server cpu ratio: x{np.median([cb / ca for _, _, ca, cb in rows]):.1f}")
    print(f"median ratio (mean latency, with / without plan): x{np.median(ratios):.1f}"
          f"  {json.dumps(np.round(ratios, 2).tolist())}")


if __name__ == "__main__":
    main()
