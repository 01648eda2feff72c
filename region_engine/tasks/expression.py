"""Expressions in t for parametric curves: a real parser, never Python's eval.

Grammar: numbers, t, pi, + - * / ^ (right-associative), unary minus, parentheses and
the functions sin cos tan asin acos atan sqrt exp log abs. The tree is evaluated
vectorised at many t (`value`) and over t-intervals with outward-rounded interval
arithmetic (`bounds`), which is what lets the continuous check prove a whole stretch.

Meaning: the expression over the reals, its constants being the doubles they parse to
(`pi` is the double nearest pi). It is undefined where a square root, log, asin or
acos leaves its domain, a divisor is 0, tan meets a pole, or x^y has x < 0 with y not
an integer (or x = 0 with y < 0); an exponent without t whose value is an integer
(2, -1, -(3), 6/2) makes x^y a plain integer power. 0 * (undefined) is undefined.
`bounds` says where the expression may be undefined and where it surely is.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..errors import QueryError
from . import rounded as R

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
    has_t: bool = field(init=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "has_t", self.op == "t" or any(a.has_t for a in self.args))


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
        # every recursion of the grammar passes here: bound it before descending, since
        # parentheses and signs nest without making a node (a node checks its own depth)
        if d > MAX_DEPTH:
            raise self.fail(f"expression nested too deeply (more than {MAX_DEPTH} levels)")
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


class Bounds(NamedTuple):
    """Enclosure over each t-interval: every defined value lies in [lo, hi]; `maybe_undefined`
    where the expression may be undefined somewhere in the interval, `undefined` where it is
    undefined at every t of it (a proof)."""

    lo: np.ndarray
    hi: np.ndarray
    maybe_undefined: np.ndarray
    undefined: np.ndarray


def bounds(node: Node, t_lo: np.ndarray, t_hi: np.ndarray, precise: bool = False) -> Bounds:
    """Outward-rounded enclosure of the expression over each [t_lo, t_hi].

    Sums and products keep exact results exact (no widening) inside the arguments of
    sqrt, log, asin, acos, divisors and powers, where a bound just past 0 or 1 would make
    the expression look undefined; elsewhere they always widen by one step, which is
    cheaper. precise=True keeps exact results exact everywhere."""
    tl, th = np.asarray(t_lo, float), np.asarray(t_hi, float)
    if tl.shape != th.shape or not (tl <= th).all():
        raise ValueError("t-intervals must be ordered pairs (t_lo <= t_hi)")
    with np.errstate(all="ignore"):
        return _bounds(node, tl, th, precise)


def _point(shape: tuple[int, ...], v: float) -> R.Interval:
    """A constant: one array as both bounds (which lets products take a shortcut)."""
    p = np.full(shape, v)
    return p, p


_DOMAIN = ("sqrt", "log", "asin", "acos", "^")  # ops whose arguments' exact values matter


def _bounds(n: Node, tl: np.ndarray, th: np.ndarray, precise: bool) -> Bounds:
    none = np.zeros(tl.shape, dtype=bool)
    if n.op == "num":
        return Bounds(*_point(tl.shape, n.value), none, none)
    if n.op == "t":
        return Bounds(tl, th, none, none)
    inner = precise or n.op in _DOMAIN
    args = [_bounds(a, tl, th, inner or (n.op == "/" and i == 1)) for i, a in enumerate(n.args)]
    maybe = np.logical_or.reduce([a.maybe_undefined for a in args])
    must = np.logical_or.reduce([a.undefined for a in args])
    a = (args[0].lo, args[0].hi)
    if n.op == "neg":
        return Bounds(-a[1], -a[0], maybe, must)
    if len(args) == 1:
        (lo, hi), m_here, all_here = _function(n.op, a, precise)
    else:
        (lo, hi), m_here, all_here = _binary(n, a, args[1], precise)
    return Bounds(lo, hi, maybe | m_here, must | all_here)


def _function(op: str, a: R.Interval, precise: bool) -> tuple[R.Interval, np.ndarray, np.ndarray]:
    lo, hi = a
    none = np.zeros(lo.shape, dtype=bool)
    if op == "cos":
        return R.i_cos(a, precise), none, none
    if op == "sin":
        return R.i_sin(a, precise), none, none
    if op == "tan":
        t_lo, t_hi, pole = R.i_tan(a)
        return (t_lo, t_hi), pole, none
    if op == "atan":
        v_lo = np.maximum(R.widen_lib(np.arctan(lo), lo == 0)[0], -R.HALF_PI[1])
        v_hi = np.minimum(R.widen_lib(np.arctan(hi), hi == 0)[1], R.HALF_PI[1])
        return R.clean(v_lo, v_hi), none, none
    if op == "exp":
        v_lo = np.maximum(R.widen_lib(np.exp(lo), lo == 0)[0], 0.0)
        return R.clean(v_lo, R.widen_lib(np.exp(hi), hi == 0)[1]), none, none
    if op == "abs":
        straddle = (lo < 0) & (hi > 0)
        m = np.maximum(np.abs(lo), np.abs(hi))
        return (np.where(straddle, 0.0, np.minimum(np.abs(lo), np.abs(hi))), m), none, none
    if op == "sqrt":
        maybe, every = lo < 0, hi < 0
        return R.clean(R.sqrt(np.maximum(lo, 0.0))[0], R.sqrt(np.maximum(hi, 0.0))[1]), maybe, every
    if op == "log":
        maybe, every = lo <= 0, hi <= 0
        v_lo = np.where(lo > 0, R.widen_lib(np.log(np.where(lo > 0, lo, 1.0)), lo == 1)[0], -np.inf)
        v_hi = R.widen_lib(np.log(np.where(hi > 0, hi, 1.0)), hi == 1)[1]
        return R.clean(v_lo, v_hi), maybe, every
    # asin, acos: domain [-1, 1]
    maybe, every = (lo < -1) | (hi > 1), (lo > 1) | (hi < -1)
    c_lo, c_hi = np.clip(lo, -1.0, 1.0), np.clip(hi, -1.0, 1.0)
    if op == "asin":
        v_lo = np.maximum(R.widen_lib(np.arcsin(c_lo), c_lo == 0)[0], -R.HALF_PI[1])
        v_hi = np.minimum(R.widen_lib(np.arcsin(c_hi), c_hi == 0)[1], R.HALF_PI[1])
    else:  # decreasing
        v_lo = np.maximum(R.widen_lib(np.arccos(c_hi), c_hi == 1)[0], 0.0)
        v_hi = np.minimum(R.widen_lib(np.arccos(c_lo), c_lo == 1)[1], R.PI[1])
    return R.clean(v_lo, v_hi), maybe, every


def _binary(n: Node, a: R.Interval, bb: Bounds, precise: bool) -> tuple[R.Interval, np.ndarray, np.ndarray]:
    b = (bb.lo, bb.hi)
    none = np.zeros(a[0].shape, dtype=bool)
    if n.op == "+":
        return R.i_add(a, b, precise), none, none
    if n.op == "-":
        return R.i_sub(a, b, precise), none, none
    if n.op == "*":
        return R.i_mul(a, b, precise), none, none
    if n.op == "/":
        lo, hi, maybe, every = R.i_div(a, b)
        return (lo, hi), maybe, every
    exponent = n.args[1]
    if not exponent.has_t and b[0].size and b[0].flat[0] == b[1].flat[0] and not bb.undefined.any():
        k = float(b[0].flat[0])
        if k.is_integer():
            lo, hi, maybe, every = R.i_ipow(a, int(k))
            return (lo, hi), maybe, every
    return _real_power(a, b)


def _real_power(a: R.Interval, b: R.Interval) -> tuple[R.Interval, np.ndarray, np.ndarray]:
    """x^y with y possibly not an integer: exp(y log x) for x > 0; 0^y = 0 for y > 0; for
    x < 0 only integer y are defined, with |x^y| = |x|^y."""
    (x_lo, x_hi), (y_lo, y_hi) = a, b
    has_int = np.ceil(y_lo) <= y_hi  # an integer exponent is possible
    # |x|^y over the magnitudes |x| can take (all of x if it straddles 0)
    m_lo = np.where((x_lo < 0) & (x_hi > 0), 0.0, np.minimum(np.abs(x_lo), np.abs(x_hi)))
    m_hi = np.maximum(np.abs(x_lo), np.abs(x_hi))
    log_lo = np.where(m_lo > 0, R.widen_lib(np.log(np.where(m_lo > 0, m_lo, 1.0)), m_lo == 1)[0], -np.inf)
    log_hi = np.where(m_hi > 0, R.widen_lib(np.log(np.where(m_hi > 0, m_hi, 1.0)), m_hi == 1)[1], -np.inf)
    e_lo, e_hi = R.i_mul((y_lo, y_hi), (log_lo, log_hi))
    p_lo = np.maximum(R.widen_lib(np.exp(e_lo), e_lo == 0)[0], 0.0)
    p_hi = R.widen_lib(np.exp(e_hi), e_hi == 0)[1]
    # 0 ^ y: 0 for y > 0, 1 for y = 0, undefined for y < 0 (the bound is then unbounded anyway)
    zero_in = (x_lo <= 0) & (x_hi >= 0)
    p_lo = np.where(zero_in, 0.0, p_lo)
    p_hi = np.where(zero_in & (y_lo <= 0), np.inf, p_hi)
    negative = x_lo < 0
    lo = np.where(negative & has_int, -p_hi, p_lo)
    maybe = negative | (zero_in & (y_lo <= 0))
    every = (x_hi < 0) & ~has_int
    every |= (x_lo == 0) & (x_hi == 0) & (y_hi < 0)
    return R.clean(lo, p_hi), maybe, every
