"""A registered design's first GET of its regions: GeoJSON (gzip) and the PNG, and the build's
time to ready, on one real uvicorn worker.

    python benchmarks/first_regions.py [--design examples/innocenti-3rpr.json] [--resolution 7] [--runs 2]

Each run registers a new variant of the design (the design's first length scaled by 1 + (run + 1)/1000,
so its model is built afresh), waits until it is ready, then times GET /manipulators/{id}/regions
and .../regions.png once each (the first: nothing drawn in memory yet) and again (in memory).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "benchmarks"), str(ROOT / "tests")]
from load import start_server  # noqa: E402
from server import stop  # noqa: E402


def variant(design: dict, run: int) -> dict:
    d = json.loads(json.dumps(design))
    key = "proximal" if "proximal" in d else "leg_limits"
    if key == "proximal":
        d[key][0] *= 1 + (run + 1) / 1000
    else:
        d[key][0][1] *= 1 + (run + 1) / 1000
    return d


def timed(url: str, **kw) -> float:
    t0 = time.perf_counter()
    r = httpx.get(url, timeout=600, **kw)
    r.raise_for_status()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--design", default=str(ROOT / "examples" / "innocenti-3rpr.json"))
    ap.add_argument("--resolution", type=int, default=7)
    ap.add_argument("--runs", type=int, default=2)
    args = ap.parse_args()
    design = json.loads(Path(args.design).read_text())
    with tempfile.TemporaryDirectory() as cache:
        proc, base, _ = start_server(cache)
        try:
            for run in range(args.runs):
                body = {**variant(design, run), "resolution": args.resolution}
                t0 = time.perf_counter()
                mid = httpx.post(f"{base}/manipulators", json=body, timeout=60).json()["id"]
                while (status := httpx.get(f"{base}/manipulators/{mid}").json()["status"]) not in ("ready", "failed"):
                    time.sleep(0.1)
                ready = time.perf_counter() - t0
                gz, at = {"headers": {"Accept-Encoding": "gzip"}}, f"{base}/manipulators/{mid}"
                first = timed(f"{at}/regions", **gz), timed(f"{at}/regions.png")
                again = timed(f"{at}/regions", **gz), timed(f"{at}/regions.png")
                print(
                    f"run {run + 1}: {status} in {ready:.2f} s; first GET regions {first[0]:.3f} s, regions.png "
                    f"{first[1]:.3f} s; again {again[0]:.3f} s, {again[1]:.3f} s"
                )
        finally:
            stop(proc)


if __name__ == "__main__":
    main()
