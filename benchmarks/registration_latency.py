"""Request times while a design registers: does any request get slower than 10x its median?

    python benchmarks/registration_latency.py [--runs 3] [--baseline 3] [--resolution 11]

One real uvicorn worker on loopback serves the paper's five-bar; one client sends 10-point
point-to-point requests one after another (2 ms apart) and reads each request's time in the
server from its Server-Timing header (request received to response head: a client-side clock
would mostly measure the client). Per run: `--baseline` seconds without a build, then POST a
second design (a build of `--resolution` in the server's background process) and keep going
until it is ready (after 50 warm-up requests). Printed per run and phase: requests, median, p99,
max and how many took more than 10x the median of the run. The server's full garbage
collections are not visible from outside: compare runs on two versions of the code (README).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np

sys.path[:0] = [str(Path(__file__).resolve().parent), str(Path(__file__).resolve().parent.parent / "tests")]
from load import start_server  # noqa: E402
from server import stop  # noqa: E402

KEY = "bench-key-0123456789"
DESIGN = {"kind": "five-bar", "bases": [[0, 0], [7, 0]], "proximal": [8, 8], "distal": [2.2, 2.5],
          "joint_limits": [[-3, 3], [-3, 3]]}  # fmt: skip


def run(base: str, baseline: float, resolution: int, n: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(n)
    body = {"points": (np.array([3.5, 8.0]) + rng.normal(0, 0.8, size=(10, 2))).round(6).tolist()}
    samples: list[tuple[float, float]] = []
    stop_load = threading.Event()

    def load() -> None:
        with httpx.Client(base_url=base, timeout=10) as c:
            for _ in range(50):  # warm: the first requests build the lookup table and fill caches
                c.post("/feasible/point-to-point", json=body).raise_for_status()
            while not stop_load.is_set():
                r = c.post("/feasible/point-to-point", json=body)
                r.raise_for_status()
                samples.append((time.perf_counter(), float(r.headers["server-timing"].split("dur=")[1])))
                time.sleep(0.002)

    loader = threading.Thread(target=load)
    loader.start()
    deadline = time.monotonic() + 60
    while len(samples) < 10 and loader.is_alive() and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(baseline)
    t_post = time.perf_counter()
    design = {**DESIGN, "distal": [2.2 + 0.01 * n, 2.5], "resolution": resolution}  # a new design each run
    try:
        r = httpx.post(f"{base}/manipulators", json=design, headers={"Authorization": f"Bearer {KEY}"})
        r.raise_for_status()
        mid, status, deadline = r.json()["id"], "queued", time.monotonic() + 600
        while status not in ("ready", "failed") and loader.is_alive() and time.monotonic() < deadline:
            time.sleep(0.1)
            status = httpx.get(f"{base}/manipulators/{mid}").json()["status"]
        t_ready = time.perf_counter()
    finally:
        stop_load.set()
        loader.join()
    if status != "ready" or len(samples) < 10:
        raise SystemExit(f"run {n + 1}: the design is {status}, {len(samples)} requests measured")
    return {
        "baseline": np.asarray([ms for t, ms in samples if t < t_post]),
        "build": np.asarray([ms for t, ms in samples if t_post <= t <= t_ready]),
        "seconds": np.asarray([t_ready - t_post]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--baseline", type=float, default=3.0)
    ap.add_argument("--resolution", type=int, default=11)
    args = ap.parse_args()
    os.environ["FEASIBILITY_API_KEY"] = KEY
    cache = tempfile.mkdtemp(prefix="registration-latency-")
    proc, base, _ = start_server(cache)
    print("load average before: {:.1f} {:.1f} {:.1f}".format(*os.getloadavg()))
    print(f"{'run':>3} {'phase':9} {'requests':>8} {'median ms':>9} {'p99 ms':>7} {'max ms':>7} {'>10x median':>11}")
    worst = 0.0
    try:
        for n in range(args.runs):
            res = run(base, args.baseline, args.resolution, n)
            med = float(np.median(np.concatenate([res["baseline"], res["build"]])))
            for phase in ("baseline", "build"):
                x = res[phase]
                slow = int((x > 10 * med).sum())
                worst = max(worst, float(x.max()) / med)
                note = f"   (build {res['seconds'][0]:.1f} s)" if phase == "build" else ""
                print(f"{n + 1:3d} {phase:9} {len(x):8d} {np.median(x):9.2f} {np.percentile(x, 99):7.2f} "
                      f"{x.max():7.2f} {slow:11d}{note}")  # fmt: skip
    finally:
        stop(proc)
    print(f"slowest request / median of its run, over all runs: {worst:.1f}x")
    print("load average after: {:.1f} {:.1f} {:.1f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
