"""Prometheus metrics (prometheus-client): requests and latency per route, builds by
status, models in memory. Per process: with several workers each exposes its own."""

from __future__ import annotations

import time
from typing import Any

from prometheus_client import CONTENT_TYPE_LATEST, Counter, Gauge, Histogram, disable_created_metrics, generate_latest

disable_created_metrics()

REQUESTS = Counter("feasibility_requests", "HTTP requests", ["method", "route", "status"])
LATENCY = Histogram(
    "feasibility_request_seconds",
    "HTTP request latency, first byte received to last byte sent",
    ["method", "route"],
    buckets=(0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 10),
)
BUILDS = Counter("feasibility_builds", "design builds by outcome (queued, ready, failed, cancelled)", ["status"])
MODELS = Gauge("feasibility_models_in_memory", "region models held in memory")


def exposition() -> tuple[bytes, str]:
    return generate_latest(), CONTENT_TYPE_LATEST


class MetricsMiddleware:
    """Pure ASGI: times each request and labels it with its route template (not the raw path,
    so ids do not explode the label set)."""

    def __init__(self, app: Any) -> None:
        self.app = app
        self._children: dict[tuple[str, str], Any] = {}
        self._counters: dict[tuple[str, str, int], Any] = {}

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        t0 = time.perf_counter()
        status = [500]

        async def send_status(message: dict) -> None:
            if message["type"] == "http.response.start":
                status[0] = message["status"]
                # the server's own time to the response head (RFC Server-Timing), for clients that measure stalls
                took = f"app;dur={(time.perf_counter() - t0) * 1000:.3f}".encode()
                message = {**message, "headers": [*message.get("headers", []), (b"server-timing", took)]}
            await send(message)

        try:
            await self.app(scope, receive, send_status)
        finally:
            route = getattr(scope.get("route"), "path", None) or "unmatched"
            key = (scope["method"], route)
            child = self._children.get(key)
            if child is None:
                child = self._children[key] = LATENCY.labels(*key)
            child.observe(time.perf_counter() - t0)
            counter = self._counters.get((*key, status[0]))
            if counter is None:
                counter = self._counters[(*key, status[0])] = REQUESTS.labels(*key, str(status[0]))
            counter.inc()
