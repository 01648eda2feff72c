"""Soak test: 64 concurrent connections, 30 s of mixed requests, one uvicorn worker, loopback.

    python benchmarks/soak.py [--seconds 30] [--connections 64]

Every response is checked against the engine's own answer for the same input (computed
here, in this process, from the same cached model). Reports 5xx, connection errors,
mismatches, throughput and the server's resident memory before and after (after a
warm-up). Bounded in time and in requests; only 127.0.0.1 is contacted.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

sys.path[:0] = [str(Path(__file__).resolve().parent), str(Path(__file__).resolve().parent.parent)]
from load import start_server, stop  # noqa: E402

from region_engine import load_or_build, paper_design  # noqa: E402
from region_engine.tasks.continuous import continuous  # noqa: E402
from region_engine.tasks.curves import make_curve  # noqa: E402
from region_engine.tasks.point_to_point import point_to_point  # noqa: E402

MAX_REQUESTS = 200_000


def rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return -1


def normalise(x: object) -> object:
    return json.loads(json.dumps(x))


def requests(model) -> list[tuple[str, str, dict | None, int, object]]:
    """(method, path, body, expected status, expected body or check) for a fixed mix."""
    rng = np.random.default_rng(7)
    out = []
    for _ in range(30):
        pts = rng.uniform(*model.box, size=(int(rng.integers(1, 40)), 2)).tolist()
        out.append(("POST", "/feasible/point-to-point", {"points": pts}, 200, normalise(point_to_point(model, pts))))
    for _ in range(20):
        a = rng.uniform([-3, 0], [10, 12])
        spec = {"type": "segment", "start": a.tolist(), "end": (a + rng.normal(0, 2, 2)).tolist()}
        out.append(
            ("POST", "/feasible/continuous", {"curve": spec}, 200, normalise(continuous(model, make_curve(spec))))
        )
    for _ in range(10):
        spec = {"type": "arc", "center": rng.uniform([1, 4], [6, 9]).tolist(), "radius": float(rng.uniform(0.5, 3)),
                "start_angle": 0.0, "end_angle": float(rng.uniform(1, 6))}  # fmt: skip
        out.append(
            ("POST", "/feasible/continuous", {"curve": spec}, 200, normalise(continuous(model, make_curve(spec))))
        )
    par = {"type": "parametric", "x": "3.5 + 2*cos(2*pi*t)", "y": "9 + sin(2*pi*t)"}
    out.append(("POST", "/feasible/continuous", {"curve": par}, 200, normalise(continuous(model, make_curve(par)))))
    out.append(("POST", "/feasible/point-to-point", {"points": [[1, "x"]]}, 422, "points.0.1"))
    out.append(
        ("POST", "/feasible/continuous", {"curve": {"type": "parametric", "x": "t", "y": "1/0"}}, 422, "curve.y")
    )
    out.append(("GET", "/health", None, 200, {"status": "ok"}))
    out.append(("GET", "/regions?kind=n-connected", None, 200, [r.id for r in model.regions]))
    return out


async def soak(base: str, mix: list, seconds: float, connections: int) -> dict:
    stats = {"requests": 0, "5xx": 0, "connection_errors": 0, "mismatches": 0, "examples": []}
    stop_at = time.perf_counter() + seconds
    limits = httpx.Limits(max_connections=connections, max_keepalive_connections=connections)
    async with httpx.AsyncClient(base_url=base, limits=limits, timeout=60) as client:

        async def worker(seed: int) -> None:
            pick = random.Random(seed)
            while time.perf_counter() < stop_at and stats["requests"] < MAX_REQUESTS:
                method, path, body, status, expected = pick.choice(mix)
                try:
                    r = await client.request(method, path, json=body)
                except httpx.TransportError as exc:
                    stats["connection_errors"] += 1
                    stats["examples"].append(f"{path}: {exc!r}")
                    continue
                stats["requests"] += 1
                if r.status_code >= 500:
                    stats["5xx"] += 1
                ok = r.status_code == status
                if ok and status == 422:
                    ok = r.json()["field"] == expected
                elif ok and path.startswith("/regions"):
                    ok = [f["id"] for f in r.json()["features"]] == expected
                elif ok:
                    ok = r.json() == expected
                if not ok:
                    stats["mismatches"] += 1
                    if len(stats["examples"]) < 5:
                        stats["examples"].append(f"{method} {path} -> {r.status_code}")

        t0 = time.perf_counter()
        await asyncio.gather(*(worker(i) for i in range(connections)))
        stats["seconds"] = time.perf_counter() - t0
    return stats


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--connections", type=int, default=64)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        proc, base, _ = start_server(cache)
        while not list(Path(cache).glob("model-*.json")):
            time.sleep(0.1)
        model, source, _ = load_or_build(paper_design(), 11, cache)
        assert source == "cache"
        mix = requests(model)
        warm = asyncio.run(soak(base, mix, 5.0, args.connections))  # caches, allocator, thread pool
        before = rss_kib(proc.pid)
        stats = asyncio.run(soak(base, mix, args.seconds, args.connections))
        after = rss_kib(proc.pid)
        stop(proc)
    change = 100.0 * (after - before) / before
    n, secs = stats["requests"], stats["seconds"]
    print(f"soak: {args.connections} connections, {secs:.1f} s, one uvicorn worker (warm-up {warm['requests']})")
    print(f"  requests {n} ({n / secs:.0f}/s), 5xx {stats['5xx']}, connection errors {stats['connection_errors']}, ")
    print(f"  mismatches against the engine {stats['mismatches']}")
    print(f"  resident memory: before {before / 1024:.1f} MiB, after {after / 1024:.1f} MiB ({change:+.1f}%)")
    for e in stats["examples"]:
        print("  example:", e)
    bad = stats["5xx"] or stats["connection_errors"] or stats["mismatches"] or change > 10  # growth = leak
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
