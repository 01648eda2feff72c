"""ASGI guard in front of the app: bounded request bodies and JSON nesting.

Checked before any JSON parsing, so a 10 MB body or a 100,000-deep array costs nothing
beyond reading it (and is refused with 413 / 422 problem details).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from starlette.routing import Match

MAX_DEPTH = 32


def _problem(status: int, title: str, detail: str, field: str) -> tuple[int, bytes]:
    body = {"type": f"https://trajectory-feasibility.invalid/problems/{title.lower().replace(' ', '-')}",
            "title": title, "status": status, "detail": detail, "field": field}  # fmt: skip
    return status, json.dumps(body).encode()


_STEP = np.zeros(256, dtype=np.int32)
_STEP[list(b"[{")], _STEP[list(b"]}")] = 1, -1


def nesting_depth(body: bytes) -> int:
    """How deep the JSON nests (brackets inside strings do not count); for a body that holds at
    most MAX_DEPTH opening brackets, that count (a bound on the depth) without scanning."""
    opening = body.count(b"[") + body.count(b"{")
    if opening <= MAX_DEPTH:  # cannot nest deeper than it opens: skip the scan (most bodies)
        return opening
    data = np.frombuffer(body, dtype=np.uint8)
    index = np.arange(len(data))
    # a quote is escaped when an odd run of backslashes stands right before it
    last_plain = np.maximum.accumulate(np.where(data != ord("\\"), index, -1))
    run = np.empty(len(data), dtype=np.int64)
    run[0], run[1:] = 0, index[:-1] - last_plain[:-1]
    quotes = (data == ord('"')) & (run % 2 == 0)
    in_string = (np.cumsum(quotes) - quotes) % 2 == 1  # after an opening quote, up to its closing one
    return int(np.cumsum(np.where(in_string, 0, _STEP[data])).max(initial=0))


def replay(body: bytes, receive: Any) -> Any:
    """An ASGI `receive` that gives the body already read, in one message, then defers to `receive`."""
    sent = False

    async def again() -> dict:
        nonlocal sent
        if sent:
            return await receive()
        sent = True
        return {"type": "http.request", "body": body, "more_body": False}

    return again


class BodyGuard:
    """Wraps the FastAPI app (`.app`)."""

    def __init__(self, app: Any, max_bytes: int) -> None:
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http" or scope["method"] not in ("POST", "PUT", "PATCH"):
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers", []))
        media = headers.get(b"content-type", b"").split(b";")[0].strip().lower()
        if media != b"application/json" and not media.endswith(b"+json"):
            if not self._routed(scope):  # no route takes this method here: the router's 404 or 405
                await self.app(scope, receive, send)
                return
            shown = media.decode("latin-1") or "none"
            await self._reply(
                send, *_problem(415, "Unsupported media type", f"send application/json, not {shown}", "body")
            )
            return
        length = headers.get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.max_bytes:
            await self._reply(send, *_problem(413, "Request too large", f"body over {self.max_bytes} bytes", "body"))
            return
        chunks, size, more = [], 0, True
        while more:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunks.append(message.get("body", b""))
            size += len(chunks[-1])
            more = message.get("more_body", False)
            if size > self.max_bytes:
                await self._reply(
                    send, *_problem(413, "Request too large", f"body over {self.max_bytes} bytes", "body")
                )
                return
        body = b"".join(chunks)
        try:
            body.decode("utf-8")
        except UnicodeDecodeError as exc:
            await self._reply(send, *_problem(422, "Invalid request", f"body is not UTF-8 text ({exc.reason})", "body"))
            return
        if nesting_depth(body) > MAX_DEPTH:
            await self._reply(send, *_problem(422, "Invalid request", f"JSON nested deeper than {MAX_DEPTH}", "body"))
            return
        await self.app(scope, replay(body, receive), send)

    def _routed(self, scope: dict) -> bool:
        """Some route takes this method at this path (asked only on the way to a 415)."""
        return any(route.matches(scope)[0] == Match.FULL for route in getattr(self.app, "routes", ()))

    @staticmethod
    async def _reply(send: Any, status: int, body: bytes) -> None:
        headers = [(b"content-type", b"application/problem+json"), (b"content-length", str(len(body)).encode())]
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": body})
