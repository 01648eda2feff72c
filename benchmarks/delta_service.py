"""The Delta served (issue 24): start-up to /ready on an empty cache, and the 10-point request's wrk
ratio to /health beside the five-bar's, in one run:

    python benchmarks/delta_service.py [--depths 7 8] [--seconds 3] [--rounds 3]

For each depth: one uvicorn worker on an empty cache with examples/delta.json as its design
(FEASIBILITY_WAIT_FOR_MODEL=0): time to the first answer (/health) and to /ready 200; then, on the
last depth's server, `wrk -t1 -c16` alternating GET /health and a 10-point point-to-point request
(a feasible task: ten poses in one N-region, so the answer is a real one), the median ratio over the
rounds; the same on the paper's five-bar (the default design, its cache built first and not
timed). Only 127.0.0.1 is contacted. Needs /usr/bin/wrk (Debian package `wrk`).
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
from load import lua, wrk  # noqa: E402
from server import free_port, start, stop, wait_ready  # noqa: E402
from startup import first_answer  # noqa: E402

DELTA = ROOT / "examples" / "delta.json"


def serve_from_empty(env: dict[str, str]) -> tuple[object, str, float, float]:
    """(process, base URL, seconds to the first /health answer, seconds to /ready 200)."""
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    t0 = time.perf_counter()
    proc = start({**env, "FEASIBILITY_WAIT_FOR_MODEL": "0"}, port)
    first, _ = first_answer(proc, base, "/health")
    while httpx.get(base + "/ready", timeout=5).status_code != 200:
        if proc.poll() is not None:
            raise SystemExit(proc.stderr.read())
        time.sleep(0.05)
    return proc, base, first, time.perf_counter() - t0


def ten_located(base: str, dim: int, lo: np.ndarray, hi: np.ndarray) -> list[list[float]]:
    """Ten poses of the box that make a feasible task together (each pose kept if the task of the
    poses so far and it is feasible), so the answer is a real one, witnesses and all."""
    rng = np.random.default_rng(0)
    out: list[list[float]] = []
    while len(out) < 10:
        p = np.round(lo + (hi - lo) * rng.random(dim), 6).tolist()
        r = httpx.post(base + "/feasible/point-to-point", json={"points": [*out, p]}, timeout=30).json()
        if r.get("feasible"):
            out.append(p)
    return out


def ratio(base: str, body: dict, seconds: float, rounds: int) -> tuple[float, list[float], float]:
    """(median ratio request/health, each round's ratio, median request rate)."""
    health, ask = lua("GET", None, {}), lua("POST", body, {})
    pairs = []
    for _ in range(rounds):
        h = wrk(base + "/health", health, 16, seconds)
        r = wrk(base + "/feasible/point-to-point", ask, 16, seconds)
        assert r["errors"] == 0, r
        pairs.append((r["rate"], h["rate"]))
    each = [a / b for a, b in pairs]
    return float(np.median(each)), each, float(np.median([a for a, _ in pairs]))


def box(base: str) -> tuple[int, np.ndarray, np.ndarray]:
    lo, hi = (np.array(v, dtype=float) for v in httpx.get(base + "/manipulator").json()["workspace_box"])
    return len(lo), lo, hi


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--depths", type=int, nargs="+", default=[7, 8])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        proc = None
        for depth in args.depths:
            if proc is not None:
                stop(proc)
            env = {"FEASIBILITY_CACHE_DIR": f"{tmp}/delta-{depth}", "FEASIBILITY_MANIPULATOR": str(DELTA),
                   "FEASIBILITY_RESOLUTION": str(depth)}  # fmt: skip
            proc, base, first, ready = serve_from_empty(env)
            print(f"Delta (examples/delta.json), depth {depth}, empty cache: first answer {first:.2f} s, "
                  f"/ready {ready:.2f} s")  # fmt: skip
        dim, lo, hi = box(base)
        pts = ten_located(base, dim, lo, hi)
        rows.append((f"Delta, depth {args.depths[-1]}", *ratio(base, {"points": pts}, args.seconds, args.rounds)))
        stop(proc)

        port = free_port()
        proc = start({"FEASIBILITY_CACHE_DIR": f"{tmp}/five-bar"}, port)
        base = f"http://127.0.0.1:{port}"
        wait_ready(proc, base, timeout=600)
        dim, lo, hi = box(base)
        pts = ten_located(base, dim, lo, hi)
        rows.append(("five-bar (paper), default depth", *ratio(base, {"points": pts}, args.seconds, args.rounds)))
        stop(proc)
    print(f"\n{'10-point point-to-point':34} {'req/s':>8} {'vs /health':>10}  rounds")
    for name, med, each, rate in rows:
        print(f"{name:34} {rate:8.0f} {med:10.2f}  {json.dumps([round(x, 2) for x in each])}")


if __name__ == "__main__":
    main()
