"""Start-up on an empty cache while the model is built in a child process (issues 11, 23):

    python benchmarks/startup.py [--depth3 8] [--depth2 11]
    python benchmarks/startup.py --designs innocenti rrr-folding rrr-folding-limited --depth3 8 --no-planar

For the paper's five-bar and the Innocenti 3-RPR: one uvicorn worker started on an empty
cache (FEASIBILITY_WAIT_FOR_MODEL=0): time to the first answer (/health), the /ready progress
seen (polled every 50 ms: distinct values and phases), time to ready; then a restart on that
cache: time to the first answer (the model is loaded before the server listens).
Only 127.0.0.1 is contacted.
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

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from reference3 import DESIGNS3  # noqa: E402
from server import free_port, start, stop  # noqa: E402


def first_answer(proc, base: str, path: str) -> tuple[float, httpx.Response]:
    t0 = time.perf_counter()
    while True:
        if proc.poll() is not None:
            raise SystemExit(proc.stderr.read())
        try:
            return time.perf_counter() - t0, httpx.get(base + path, timeout=5)
        except httpx.TransportError:
            time.sleep(0.01)


def run(name: str, design: dict | None, depth: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        env = {"FEASIBILITY_CACHE_DIR": f"{tmp}/cache", "FEASIBILITY_RESOLUTION": str(depth),
               "FEASIBILITY_WAIT_FOR_MODEL": "0"}  # fmt: skip
        if design is not None:
            (Path(tmp) / "design.json").write_text(json.dumps(design))
            env["FEASIBILITY_MANIPULATOR"] = f"{tmp}/design.json"
        port = free_port()
        base = f"http://127.0.0.1:{port}"
        t0 = time.perf_counter()
        proc = start(env, port)
        try:
            listen, _ = first_answer(proc, base, "/health")
            seen: list[tuple[float, float, str | None]] = []
            while True:
                r = httpx.get(base + "/ready", timeout=5)
                if r.status_code == 200:
                    break
                body = r.json()
                seen.append((time.perf_counter() - t0, body["progress"], body["phase"]))
                time.sleep(0.05)
            ready = time.perf_counter() - t0
        finally:
            stop(proc)
        port = free_port()
        proc = start(env, port)
        try:
            again, r = first_answer(proc, f"http://127.0.0.1:{port}", "/ready")
            assert r.status_code == 200 and r.json()["source"] == "cache", r.text
        finally:
            stop(proc)
    values = sorted({p for _, p, _ in seen})
    phases = list(dict.fromkeys(p for _, _, p in seen if p))
    print(f"{name}, depth {depth}: first answer {listen:.2f} s, ready {ready:.2f} s; "
          f"{len(seen)} /ready 503s, {len(values)} distinct progress values "
          f"{[round(v, 3) for v in values]}, phases {phases}; restart on the cache: first answer "
          f"(ready) {again:.2f} s")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--depth2", type=int, default=11)
    ap.add_argument("--depth3", type=int, default=8)
    ap.add_argument("--designs", nargs="*", default=["innocenti"], choices=sorted(DESIGNS3), help="3-DOF designs")
    ap.add_argument("--no-planar", action="store_true", help="skip the paper's five-bar")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if not args.no_planar:
        run("five-bar (paper)", None, args.depth2)
    for name in args.designs:
        run(f"{DESIGNS3[name]['kind']} ({name})", DESIGNS3[name], args.depth3)


if __name__ == "__main__":
    main()
