"""An independent reference for expressions in t: random expressions as text together with an
mpmath evaluator built beside the text (not from the engine's parser or interval code).

The meaning checked is the documented one: the real value of the expression whose constants
are the doubles they parse to; undefined for sqrt / log / asin / acos outside their domain,
division by 0, and x^y with x < 0 and y not an integer (or x = 0, y < 0). An exponent
written as an integer (2, -1, (2), -(3)) is an integer; any other exponent is whatever its
real value is. `check` compares the engine's `bounds` with it at points of each t-interval.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mpmath
import numpy as np
from hypothesis import strategies as st

DIGITS = 60
HUGE = mpmath.mpf(10) ** 200  # beyond, the reference gives up on a point (no claim either way)


class Undefined(Exception):
    pass


class TooLarge(Exception):
    pass


Fn = Callable[[mpmath.mpf], mpmath.mpf]


@dataclass(frozen=True)
class Expr:
    text: str
    fn: Fn


def _checked(v: mpmath.mpf) -> mpmath.mpf:
    if abs(v) > HUGE:
        raise TooLarge
    return v


def _const(x: float, text: str | None = None) -> Expr:
    v = mpmath.mpf(x)  # the double, exactly
    return Expr(text or repr(x), lambda t: v)


T = Expr("t", lambda t: t)


def _sqrt(x):
    if x < 0:
        raise Undefined
    return mpmath.sqrt(x)


def _log(x):
    if x <= 0:
        raise Undefined
    return mpmath.log(x)


def _asin(x):
    if abs(x) > 1:
        raise Undefined
    return mpmath.asin(x)


def _acos(x):
    if abs(x) > 1:
        raise Undefined
    return mpmath.acos(x)


def _exp(x):
    if x > 1000:
        raise TooLarge
    return mpmath.exp(x)


def _tan(x):
    return mpmath.tan(x)  # no double, nor a real value computed here, sits exactly on a pole


FUNCTIONS: dict[str, Callable] = {
    "sin": mpmath.sin,
    "cos": mpmath.cos,
    "tan": _tan,
    "asin": _asin,
    "acos": _acos,
    "atan": mpmath.atan,
    "sqrt": _sqrt,
    "exp": _exp,
    "log": _log,
    "abs": abs,
}


def _div(a, b):
    if b == 0:
        raise Undefined
    return a / b


def _ipow(x, n: int):
    if x == 0 and n < 0:
        raise Undefined
    return x**n


def _rpow(x, y):
    if y == mpmath.floor(y):
        return _ipow(x, int(y))
    if x > 0:
        return mpmath.exp(y * mpmath.log(x)) if abs(y * mpmath.log(x)) < 1000 else _too_large()
    if x == 0 and y > 0:
        return mpmath.mpf(0)
    raise Undefined


def _too_large():
    raise TooLarge


def unary(name: str, a: Expr) -> Expr:
    f = FUNCTIONS[name]
    return Expr(f"{name}({a.text})", lambda t: _checked(f(a.fn(t))))


def binary(op: str, a: Expr, b: Expr) -> Expr:
    fa, fb = a.fn, b.fn
    fns = {
        "+": lambda t: fa(t) + fb(t),
        "-": lambda t: fa(t) - fb(t),
        "*": lambda t: fa(t) * fb(t),
        "/": lambda t: _div(fa(t), fb(t)),
        "^": lambda t: _rpow(fa(t), fb(t)),
    }
    f = fns[op]
    return Expr(f"({a.text}){op}({b.text})", lambda t: _checked(f(t)))


def int_power(a: Expr, n: int, form: str) -> Expr:
    """a^n with the exponent written as an integer in one of several forms."""
    text = {"plain": str(n), "paren": f"({n})", "neg-paren": f"-({-n})" if n < 0 else f"({n})"}[form]
    fa = a.fn
    return Expr(f"({a.text})^{text}", lambda t: _checked(_ipow(fa(t), n)))


def neg(a: Expr) -> Expr:
    fa = a.fn
    return Expr(f"-({a.text})", lambda t: -fa(t))


CONSTANTS = [0.0, 1.0, 2.0, 3.0, 0.5, 0.3, 0.1, 1e-14, 7.0, 1e6, 1e15, 2.903, 1.054]

leaves = st.one_of(
    st.just(T),
    st.just(T),
    st.sampled_from(CONSTANTS).map(_const),
    st.just(_const(math.pi, "pi")),
    st.sampled_from([1e6, 1e15, 1000.0, 2 * math.pi]).map(lambda k: binary("*", _const(k), T)),
    st.floats(-10, 10, allow_nan=False, width=64).map(_const),
)


def _extend(children: st.SearchStrategy[Expr]) -> st.SearchStrategy[Expr]:
    return st.one_of(
        st.builds(unary, st.sampled_from(sorted(FUNCTIONS)), children),
        st.builds(binary, st.sampled_from(["+", "-", "*", "/", "^"]), children, children),
        st.builds(int_power, children, st.integers(-4, 5), st.sampled_from(["plain", "paren", "neg-paren"])),
        st.builds(neg, children),
    )


expressions = st.recursive(leaves, _extend, max_leaves=10)


@st.composite
def t_intervals(draw) -> tuple[float, float]:
    kind = draw(st.sampled_from(["any", "narrow", "point", "edge"]))
    a = draw(st.floats(0, 1, allow_nan=False))
    if kind == "point":
        return a, a
    if kind == "edge":
        a = draw(st.sampled_from([0.0, 1.0, 0.3, 0.5]))
    width = 10.0 ** -draw(st.integers(0, 15)) if kind != "any" else draw(st.floats(0, 1))
    lo, hi = max(0.0, a - width / 2), min(1.0, a + width / 2)
    return lo, hi


def sample_points(lo: float, hi: float, rng: np.random.Generator, k: int = 4) -> list[float]:
    inner = lo + rng.uniform(0, 1, k) * (hi - lo)
    return [lo, hi, *np.clip(inner, lo, hi).tolist()]


@dataclass
class Tally:
    points: int = 0
    defined: int = 0
    undefined: int = 0
    skipped: int = 0


def reference(expr: Expr, t: float) -> mpmath.mpf | None:
    """The real value at the double t; None where undefined. TooLarge propagates."""
    with mpmath.workdps(DIGITS):
        try:
            return expr.fn(mpmath.mpf(t))
        except Undefined:
            return None
        except (ZeroDivisionError, ValueError):
            return None


def check(expr: Expr, bounds_fn, intervals: list[tuple[float, float]], rng, tally: Tally) -> list[str]:
    """Failures of the engine's enclosure against the reference, as readable strings."""
    from region_engine.tasks import expression

    node = expression.parse(expr.text)
    lo_t = np.array([a for a, _ in intervals])
    hi_t = np.array([b for _, b in intervals])
    b = bounds_fn(node, lo_t, hi_t)
    problems = []
    for i, (a, c) in enumerate(intervals):
        lo, hi = b.lo[i], b.hi[i]
        if not (lo <= hi) or np.isnan(lo) or np.isnan(hi):
            problems.append(f"{expr.text} over [{a!r}, {c!r}]: ill-formed bound [{lo!r}, {hi!r}]")
            continue
        for t in sample_points(a, c, rng):
            tally.points += 1
            try:
                v = reference(expr, t)
            except TooLarge:
                tally.skipped += 1
                continue
            if v is None:
                tally.undefined += 1
                if not b.maybe_undefined[i]:
                    problems.append(f"{expr.text} over [{a!r}, {c!r}]: undefined at t = {t!r}, not flagged")
                continue
            tally.defined += 1
            if b.undefined[i]:
                problems.append(f"{expr.text} over [{a!r}, {c!r}]: claimed undefined, defined at t = {t!r}")
            with mpmath.workdps(DIGITS):
                if not (mpmath.mpf(lo) <= v <= mpmath.mpf(hi)):
                    problems.append(
                        f"{expr.text} over [{a!r}, {c!r}]: value {mpmath.nstr(v, 20)} at t = {t!r} "
                        f"outside [{lo!r}, {hi!r}]"
                    )
    return problems
