"""Expressions in t for parametric curves: a real parser, never Python's eval.

Grammar: numbers, t, pi, + - * / ^ (right-associative), unary minus, parentheses and
the functions sin cos tan asin acos atan sqrt exp log abs. The tree is evaluated
vectorised at many t (`value`) and over t-intervals with interval arithmetic
(`bounds`), which is what lets the continuous check bound a whole stretch of curve.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from ..errors import QueryError

MAX_LENGTH = 1000
MAX_NODES = 400
MAX_DEPTH = 40
FUNCTIONS = ("sin", "cos", "tan", "asin", "acos", "atan", "sqrt", "exp", "log", "abs")
_TOKEN = re.compile(r"\s*(?:(\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?)|([A-Za-z_][A-Za-z_0-9]*)|(.))")


@dataclass(frozen=True)
class Node:
    op: str  # "num", "t", "neg", "+", "-", "*", "/", "^", or a function name
    args: tuple[Node, ...] = ()
    value: float = 0.0


class _Parser:
    def __init__(self, text: str, field: str) -> None:
        self.field = field
        self.tokens: list[tuple[str, str]] = []
        pos = 0
        while pos < len(text):
            m = _TOKEN.match(text, pos)
            if m is None or m.end() == pos:
                break
            pos = m.end()
            num, name, sym = m.groups()
            if num is not None:
                self.tokens.append(("num", num))
            elif name is not None:
                if name not in ("t", "pi", *FUNCTIONS):
                    raise QueryError(field, f"unknown name {name!r} (allowed: t, pi, {', '.join(FUNCTIONS)})")
                self.tokens.append(("name", name))
            elif sym is not None and not sym.isspace():
                if sym not in "+-*/^()":
                    raise QueryError(field, f"unexpected character {sym!r}")
                self.tokens.append(("sym", sym))
        self.i = 0
        self.nodes = 0

    def fail(self, what: str) -> QueryError:
        return QueryError(self.field, what)

    def peek(self) -> tuple[str, str] | None:
        return self.tokens[self.i] if self.i < len(self.tokens) else None

    def take(self, sym: str) -> bool:
        if self.peek() == ("sym", sym):
            self.i += 1
            return True
        return False

    def node(self, op: str, args: tuple[Node, ...] = (), value: float = 0.0, depth: int = 0) -> Node:
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise self.fail(f"expression too large (more than {MAX_NODES} terms)")
        if depth > MAX_DEPTH:
            raise self.fail(f"expression nested too deeply (more than {MAX_DEPTH} levels)")
        return Node(op, args, value)

    def parse(self) -> Node:
        if not self.tokens:
            raise self.fail("empty expression")
        tree = self.sum(0)
        if self.peek() is not None:
            raise self.fail(f"unexpected {self.peek()[1]!r} after a complete expression")
        return tree

    def sum(self, d: int) -> Node:
        left = self.product(d + 1)
        while (tok := self.peek()) in (("sym", "+"), ("sym", "-")):
            self.i += 1
            left = self.node(tok[1], (left, self.product(d + 1)), depth=d)
        return left

    def product(self, d: int) -> Node:
        left = self.unary(d + 1)
        while (tok := self.peek()) in (("sym", "*"), ("sym", "/")):
            self.i += 1
            left = self.node(tok[1], (left, self.unary(d + 1)), depth=d)
        return left

    def unary(self, d: int) -> Node:
        if self.take("-"):
            return self.node("neg", (self.unary(d + 1),), depth=d)
        if self.take("+"):
            return self.unary(d + 1)
        return self.power(d + 1)

    def power(self, d: int) -> Node:
        base = self.atom(d + 1)
        if self.take("^"):
            return self.node("^", (base, self.unary(d + 1)), depth=d)
        return base

    def atom(self, d: int) -> Node:
        tok = self.peek()
        if tok is None:
            raise self.fail("expression ends too early")
        self.i += 1
        kind, text = tok
        if kind == "num":
            return self.node("num", value=float(text), depth=d)
        if kind == "name":
            if text == "t":
                return self.node("t", depth=d)
            if text == "pi":
                return self.node("num", value=math.pi, depth=d)
            if text in FUNCTIONS:
                if not self.take("("):
                    raise self.fail(f"{text} needs an argument in parentheses")
                arg = self.sum(d + 1)
                if not self.take(")"):
                    raise self.fail(f"missing ')' after the argument of {text}")
                return self.node(text, (arg,), depth=d)
            raise self.fail(f"unknown name {text!r} (allowed: t, pi, {', '.join(FUNCTIONS)})")
        if text == "(":
            inner = self.sum(d + 1)
            if not self.take(")"):
                raise self.fail("missing ')'")
            return inner
        raise self.fail(f"unexpected {text!r}")


def parse(text: str, field: str = "expression") -> Node:
    if not isinstance(text, str):
        raise QueryError(field, "must be a string")
    if len(text) > MAX_LENGTH:
        raise QueryError(field, f"expression longer than {MAX_LENGTH} characters")
    return _Parser(text, field).parse()


_POINT = {
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "asin": np.arcsin, "acos": np.arccos, "atan": np.arctan,
    "sqrt": np.sqrt, "exp": np.exp, "log": np.log, "abs": np.abs,
}  # fmt: skip


def value(node: Node, t: np.ndarray) -> np.ndarray:
    """Exact (floating-point) value at each t; NaN or inf where undefined."""
    with np.errstate(all="ignore"):
        return _value(node, np.asarray(t, dtype=float))


def _value(n: Node, t: np.ndarray) -> np.ndarray:
    if n.op == "num":
        return np.full(t.shape, n.value)
    if n.op == "t":
        return t
    if n.op == "neg":
        return -_value(n.args[0], t)
    if n.op in _POINT:
        return _POINT[n.op](_value(n.args[0], t))
    a, b = _value(n.args[0], t), _value(n.args[1], t)
    if n.op == "+":
        return a + b
    if n.op == "-":
        return a - b
    if n.op == "*":
        return a * b
    if n.op == "/":
        return a / b
    return np.power(a, b)


Interval = tuple[np.ndarray, np.ndarray]
_ALL = (-np.inf, np.inf)


def bounds(node: Node, t_lo: np.ndarray, t_hi: np.ndarray) -> Interval:
    """Enclosure of the expression over each [t_lo, t_hi]; (-inf, inf) where unbounded
    or undefined somewhere in the interval (the caller then splits, or fails)."""
    with np.errstate(all="ignore"):
        lo, hi = _bounds(node, np.asarray(t_lo, float), np.asarray(t_hi, float))
    bad = np.isnan(lo) | np.isnan(hi)
    pad = 1e-12 * (1 + np.maximum(np.abs(lo), np.abs(hi)))
    lo, hi = np.where(bad, -np.inf, lo - pad), np.where(bad, np.inf, hi + pad)
    return lo, hi


def _mul(a: Interval, b: Interval) -> Interval:
    p = np.stack([a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]])
    p = np.where(np.isnan(p), 0.0, p)  # 0 * inf inside a product bound
    return p.min(0), p.max(0)


def _periodic(lo: np.ndarray, hi: np.ndarray, phase: float) -> Interval:
    """Range of cos(x - phase) over [lo, hi]."""
    a, b = lo - phase, hi - phase
    k_max = np.floor(b / (2 * np.pi))  # a maximum at 2 pi k inside?
    has_max = k_max * 2 * np.pi >= a
    k_min = np.floor((b - np.pi) / (2 * np.pi))
    has_min = k_min * 2 * np.pi + np.pi >= a
    ends = np.stack([np.cos(a), np.cos(b)])
    out_lo = np.where(has_min, -1.0, ends.min(0))
    out_hi = np.where(has_max, 1.0, ends.max(0))
    wide = ~np.isfinite(b - a) | (b - a >= 2 * np.pi)
    return np.where(wide, -1.0, out_lo), np.where(wide, 1.0, out_hi)


def _monotone(f, lo: np.ndarray, hi: np.ndarray, d_lo: float, d_hi: float) -> Interval:
    """Increasing f with domain [d_lo, d_hi]: undefined parts make the bound (-inf, inf)."""
    outside = (lo < d_lo) | (hi > d_hi)
    return np.where(outside, -np.inf, f(lo)), np.where(outside, np.inf, f(hi))


def _bounds(n: Node, tl: np.ndarray, th: np.ndarray) -> Interval:
    if n.op == "num":
        return np.full(tl.shape, n.value), np.full(tl.shape, n.value)
    if n.op == "t":
        return tl, th
    if n.op == "neg":
        lo, hi = _bounds(n.args[0], tl, th)
        return -hi, -lo
    if len(n.args) == 1:
        lo, hi = _bounds(n.args[0], tl, th)
        op = n.op
        if op == "cos":
            return _periodic(lo, hi, 0.0)
        if op == "sin":
            return _periodic(lo, hi, np.pi / 2)
        if op == "tan":
            k = np.floor((lo + np.pi / 2) / np.pi)
            pole = k * np.pi + np.pi / 2 <= hi
            return np.where(pole, -np.inf, np.tan(lo)), np.where(pole, np.inf, np.tan(hi))
        if op == "atan":
            return np.arctan(lo), np.arctan(hi)
        if op == "asin":
            return _monotone(np.arcsin, lo, hi, -1.0, 1.0)
        if op == "acos":
            a, b = _monotone(np.arccos, lo, hi, -1.0, 1.0)
            return np.where(np.isinf(a), -np.inf, b), np.where(np.isinf(b), np.inf, a)
        if op == "sqrt":
            return _monotone(np.sqrt, lo, hi, 0.0, np.inf)
        if op == "exp":
            return np.exp(lo), np.exp(hi)
        if op == "log":
            return _monotone(np.log, lo, hi, np.nextafter(0, 1), np.inf)
        # abs
        straddle = (lo < 0) & (hi > 0)
        m = np.maximum(np.abs(lo), np.abs(hi))
        return np.where(straddle, 0.0, np.minimum(np.abs(lo), np.abs(hi))), m
    a = _bounds(n.args[0], tl, th)
    b = _bounds(n.args[1], tl, th)
    if n.op == "+":
        return a[0] + b[0], a[1] + b[1]
    if n.op == "-":
        return a[0] - b[1], a[1] - b[0]
    if n.op == "*":
        return _mul(a, b)
    if n.op == "/":
        zero = (b[0] <= 0) & (b[1] >= 0)
        lo, hi = _mul(a, (1.0 / b[1], 1.0 / b[0]))
        return np.where(zero, -np.inf, lo), np.where(zero, np.inf, hi)
    return _power(n, a, b)


def _power(n: Node, a: Interval, b: Interval) -> Interval:
    exponent = n.args[1]
    if exponent.op == "num" and float(exponent.value).is_integer():
        k = int(exponent.value)
        ends = np.stack([np.power(a[0], float(k)), np.power(a[1], float(k))])
        lo, hi = ends.min(0), ends.max(0)
        if k % 2 == 0 and k > 0:
            straddle = (a[0] < 0) & (a[1] > 0)
            lo = np.where(straddle, 0.0, lo)
        if k < 0:
            zero = (a[0] <= 0) & (a[1] >= 0)
            lo, hi = np.where(zero, -np.inf, lo), np.where(zero, np.inf, hi)
        return lo, hi
    # general power: exp(b * log(a)), defined for a > 0
    la = _monotone(np.log, a[0], a[1], np.nextafter(0, 1), np.inf)
    lo, hi = _mul(b, la)
    return np.exp(lo), np.exp(hi)
