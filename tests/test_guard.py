"""The body guard's nesting depth against an independent character scan: brackets inside JSON
strings (escaped quotes included) do not nest."""

from __future__ import annotations

import json
import random

from app.guard import MAX_DEPTH, nesting_depth

PIECES = ['"a[[{\\\\"', '"\\"[[[["', "x", 1, '"\\\\"', '"' + "[" * 40 + '"', "{[\\u005b"]


def _scan(body: bytes) -> int:
    depth = best = 0
    in_string = escaped = False
    for ch in body.decode():
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            best = max(best, depth)
        elif ch in "]}":
            depth -= 1
    return best


def _document(rng: random.Random, depth: int = 0) -> object:
    r = rng.random()
    if depth > MAX_DEPTH + 8 or r < 0.15:
        return rng.choice(PIECES)
    if r < 0.6:
        return [_document(rng, depth + 1) for _ in range(rng.randint(0, 2))]
    return {f"k{i}": _document(rng, depth + 1) for i in range(rng.randint(0, 2))}


def test_nesting_depth_skips_strings():
    rng = random.Random(0)
    scanned = 0
    for _ in range(2000):
        body = json.dumps(_document(rng)).encode()
        if body.count(b"[") + body.count(b"{") <= MAX_DEPTH:
            continue  # the bound without a scan: not what is tested here
        scanned += 1
        assert nesting_depth(body) == _scan(body), body[:200]
    assert scanned > 200
    assert nesting_depth(b'{"x": "' + b"[" * 40 + b'"}') == 1
    assert nesting_depth(b'{"x": "\\\\", "y": ' + b"[" * 40 + b"]" * 40 + b"}") == 41
