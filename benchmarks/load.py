"""Load figures for the service: one uvicorn worker on loopback, bounded in requests and time.

    python benchmarks/load.py [--seconds 4] [--concurrency 8]

Measures start-up (empty cache, then from cache) and, for each request kind beside
GET /health on the same server in the same run: requests/s at the given concurrency,
and p50/p99 latency of sequential requests. Only 127.0.0.1 is ever contacted.
"""

from __future__ import annotations

import argparse
import asyncio
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from server import free_port, start, stop, wait_ready

MAX_REQUESTS = 20_000  # per scenario, whatever the duration


def start_server(cache: str) -> tuple[subprocess.Popen, str, float]:
    """A uvicorn worker on a free loopback port; (process, base URL, seconds to /ready)."""
    port = free_port()
    t0 = time.perf_counter()
    proc = start({"FEASIBILITY_CACHE_DIR": cache}, port)
    base = f"http://127.0.0.1:{port}"
    wait_ready(proc, base, timeout=120)
    return proc, base, time.perf_counter() - t0


def scenarios() -> dict[str, tuple[str, str, dict | None]]:
    rng = np.random.default_rng(0)
    ten = (np.array([3.5, 8.0]) + rng.normal(0, 0.8, size=(10, 2))).tolist()
    walk = (np.cumsum(rng.normal(0, 0.02, size=(100, 2)), axis=0) + np.array([3.5, 8.0])).tolist()
    return {
        "GET /health": ("GET", "/health", None),
        "point-to-point, 10 points": ("POST", "/feasible/point-to-point", {"points": ten}),
        "continuous, 100-vertex polyline": (
            "POST",
            "/feasible/continuous",
            {"curve": {"type": "polyline", "points": walk}},
        ),
        "GET /regions": ("GET", "/regions", None),
    }


async def throughput(
    base: str, method: str, path: str, body: dict | None, seconds: float, conc: int
) -> tuple[float, int]:
    done = errors = 0
    stop_at = time.perf_counter() + seconds
    limits = httpx.Limits(max_connections=conc, max_keepalive_connections=conc)
    async with httpx.AsyncClient(base_url=base, limits=limits, timeout=30) as client:

        async def worker() -> None:
            nonlocal done, errors
            while time.perf_counter() < stop_at and done + errors < MAX_REQUESTS:
                r = await client.request(method, path, json=body)
                if r.status_code == 200:
                    done += 1
                else:
                    errors += 1

        t0 = time.perf_counter()
        await asyncio.gather(*(worker() for _ in range(conc)))
        return done / (time.perf_counter() - t0), errors


def latency(base: str, method: str, path: str, body: dict | None, n: int) -> tuple[float, float]:
    times = []
    with httpx.Client(base_url=base, timeout=30) as client:
        for _ in range(5):
            client.request(method, path, json=body)
        for _ in range(n):
            t = time.perf_counter()
            client.request(method, path, json=body).raise_for_status()
            times.append(time.perf_counter() - t)
    return float(np.percentile(times, 50) * 1000), float(np.percentile(times, 99) * 1000)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--concurrency", type=int, default=8)
    ap.add_argument("--samples", type=int, default=400)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        proc, base, cold = start_server(cache)
        while not list(Path(cache).glob("model-*.json")):
            time.sleep(0.1)  # the cache is written in the background
        stop(proc)
        proc, base, warm = start_server(cache)
        print(f"start-up to /ready: {cold:.2f} s from scratch, {warm:.2f} s from cache")
        head = f"{'request':34} {'req/s':>8} {'vs health':>9} {'p50 ms':>7} {'p99 ms':>7}"
        print(f"{head}  (concurrency {args.concurrency})")
        health_rate = None
        for name, (method, path, body) in scenarios().items():
            rate, errors = asyncio.run(throughput(base, method, path, body, args.seconds, args.concurrency))
            p50, p99 = latency(base, method, path, body, args.samples if "regions" not in name else 50)
            health_rate = health_rate or rate
            print(
                f"{name:34} {rate:8.0f} {rate / health_rate:9.2f} {p50:7.2f} {p99:7.2f}"
                + (f"  {errors} errors" if errors else "")
            )
        stop(proc)


if __name__ == "__main__":
    main()
