"""Where a request's time goes, without HTTP: the ASGI app called in process (CPU time per
request for GET /health and a 10-point point-to-point), the engine's call alone (warm: called
back to back, so faster than between requests), then cProfile of the request.

    python benchmarks/profile_request.py [--n 3000] [--top 25]
"""

from __future__ import annotations

import argparse
import asyncio
import cProfile
import json
import pstats
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.main import create_app
from app.settings import Settings
from region_engine.tasks.point_to_point import point_to_point

P2P = "/feasible/point-to-point"
TEN = [[3.6, 8.1], [2.9, 7.5], [4.0, 8.6], [3.3, 7.9], [3.1, 8.4], [4.2, 7.2], [3.7, 8.9], [2.6, 8.0], [3.9, 7.7],
       [3.4, 8.3]]  # fmt: skip


async def main(n: int, top: int) -> None:
    app = create_app(Settings(cache_dir=tempfile.mkdtemp(prefix="profile-cache-"), wait_for_model=True))
    raw = json.dumps({"points": TEN}).encode()

    async def call(method: str, path: str, data: bytes = b"") -> None:
        headers = [(b"host", b"x"), (b"content-type", b"application/json"), (b"content-length", b"%d" % len(data))]
        scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": method,
                 "scheme": "http", "path": path, "raw_path": path.encode(), "query_string": b"", "root_path": "",
                 "headers": headers, "client": ("127.0.0.1", 1), "server": ("127.0.0.1", 80), "state": {}}  # fmt: skip

        async def receive() -> dict:
            return {"type": "http.request", "body": data, "more_body": False}

        async def send(message: dict) -> None:
            if message["type"] == "http.response.start":
                assert message["status"] == 200, message

        await app(scope, receive, send)

    inner = app.app
    async with inner.router.lifespan_context(inner):
        inner.state.registry.default_service.model.geometry  # noqa: B018
        while any(t.name != "MainThread" and t.daemon for t in threading.enumerate()):
            await asyncio.sleep(0.1)  # a fresh build saves in the background: CPU time counts every thread
        cases = (("GET /health", ("GET", "/health")), ("point-to-point, 10 points", ("POST", P2P, raw)))
        for name, args in cases:
            for _ in range(200):
                await call(*args)
            t = time.process_time()
            for _ in range(n):
                await call(*args)
            print(f"{name:28} {(time.process_time() - t) / n * 1e3:.3f} ms CPU per request (in process, no HTTP)")
        model = inner.state.registry.default_service.model
        for _ in range(200):
            point_to_point(model, TEN)
        t = time.process_time()
        for _ in range(n):
            point_to_point(model, TEN)
        print(f"{'engine alone, 10 points':28} {(time.process_time() - t) / n * 1e3:.3f} ms CPU per call")
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(n):
            await call("POST", P2P, raw)
        prof.disable()
    pstats.Stats(prof).sort_stats("tottime").print_stats(top)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=3000)
    ap.add_argument("--top", type=int, default=25)
    args = ap.parse_args()
    asyncio.run(main(args.n, args.top))
