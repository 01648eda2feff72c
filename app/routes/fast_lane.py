"""ASGI fast lane for the hot query: a small point-to-point task on a model in memory.

For a 10-point task FastAPI's router (every route's pattern tried in turn), its dependency
solving and exception middleware cost as much again as the engine's answer. The lane sits
inside the app's middleware (after the metrics, which label it with the route template)
and answers such a request itself, with the route's body and headers. Whatever it cannot
answer with a 200 (an invalid body, an engine error, a model not in memory, a large task)
goes on to the router unchanged, its body replayed, so problem documents, limits and
routes are the app's own. tests/test_fast_lane.py compares the two lanes.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..guard import replay

# (design id, or None for the default design; raw body) -> the JSON answer, or None: let the app answer
Answer = Callable[[str | None, bytes], bytes | None]

DEFAULT = "/feasible/point-to-point"
PER_DESIGN = re.compile(r"/manipulators/([0-9a-f]{16})/feasible/point-to-point")


@dataclass(frozen=True)
class Template:
    """What the lane puts in scope["route"] for the metrics: the route's path template, as the router does."""

    path: str


ROUTES = (Template(DEFAULT), Template("/manipulators/{manipulator_id}/feasible/point-to-point"))


class FastLane:
    """Starlette middleware: `app.add_middleware(FastLane, answer=...)`."""

    def __init__(self, app: Any, answer: Answer) -> None:
        self.app, self.answer = app, answer
        self.default_route, self.design_route = ROUTES

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http" or scope["method"] != "POST":
            await self.app(scope, receive, send)
            return
        path = scope["path"]
        if path == DEFAULT:
            mid, route = None, self.default_route
        elif path.startswith("/manipulators/") and (m := PER_DESIGN.fullmatch(path)):
            mid, route = m.group(1), self.design_route
        else:
            await self.app(scope, receive, send)
            return
        chunks, more = [], True
        while more:
            message = await receive()
            if message["type"] != "http.request":  # disconnected: nothing to answer
                return
            chunks.append(message.get("body", b""))
            more = message.get("more_body", False)
        body = b"".join(chunks)
        try:
            out = self.answer(mid, body)
        except Exception:
            out = None
        if out is None:
            await self.app(scope, replay(body, receive), send)
            return
        scope["route"] = route  # as the router sets it: the metrics' route label
        headers = [(b"content-length", b"%d" % len(out)), (b"content-type", b"application/json")]  # as Response
        await send({"type": "http.response.start", "status": 200, "headers": headers})
        await send({"type": "http.response.body", "body": out})
