"""Outward-rounded interval arithmetic on numpy arrays, for enclosures that are proofs.

An interval is a pair of float arrays (lo, hi) holding every real value of a quantity.
Bounds always stand for real numbers: lo is never +inf and hi never -inf (an overflow
is "at least the largest double", not infinity), and NaN never appears (`clean`).
+ - * / and sqrt are IEEE correctly rounded, so each result is rounded outward by one
step (np.nextafter) unless an error-free transformation (Knuth's two-sum, Dekker's
product) shows the float result is exact; keeping exact results exact is what keeps
sqrt(1 - t^2) defined at t = 1. Library functions (exp, log, sin, ...) are widened by
LIB_ULPS units in the last place: numpy's are within 1 ulp on this machine
(benchmarks/fuzz_bounds.py checks them against mpmath), vendor libraries within 4.
"""

from __future__ import annotations

import math

import numpy as np

Interval = tuple[np.ndarray, np.ndarray]

MAX = float(np.finfo(float).max)
LIB_ULPS = 8.0
_SPLIT = 134217729.0  # 2^27 + 1, Dekker's splitting constant
_HUGE = 2.0**995  # beyond, the split overflows
_TINY = 2.0**-960  # below, the error of a product may not be representable
_NORMAL = 2.0**-1022  # smallest normal double
# the real pi lies strictly between these two doubles (math.pi is below it)
PI = (math.pi, float(np.nextafter(math.pi, np.inf)))
HALF_PI = (0.5 * PI[0], 0.5 * PI[1])
TWO_PI = (2.0 * PI[0], 2.0 * PI[1])


def _down(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, -np.inf)


def _up(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, np.inf)


def clean(lo: np.ndarray, hi: np.ndarray) -> Interval:
    """No NaN, bounds that are real numbers, never inverted (an inverted pair is widened to all reals)."""
    lo = np.minimum(np.where(np.isnan(lo), -np.inf, lo), MAX)
    hi = np.maximum(np.where(np.isnan(hi), np.inf, hi), -MAX)
    inverted = lo > hi
    return np.where(inverted, -np.inf, lo), np.where(inverted, np.inf, hi)


def add(a: np.ndarray, b: np.ndarray) -> Interval:
    """Rounded-down and rounded-up a + b (two-sum: the float sum plus its exact error)."""
    s = a + b
    bb = s - a
    err = (a - (s - bb)) + (b - bb)
    known = np.isfinite(s) & np.isfinite(err)
    return np.where(known & (err >= 0), s, _down(s)), np.where(known & (err <= 0), s, _up(s))


def mul(a: np.ndarray, b: np.ndarray) -> Interval:
    """Rounded-down and rounded-up a * b; 0 * inf is 0 (a bound times zero).

    The float product is kept (not widened) where it is surely exact: a factor is a power
    of two, or both are integers with a product below 2^53 (no underflow, no overflow)."""
    p = a * b
    ap = np.abs(p)
    normal = (ap >= _NORMAL) & (ap <= MAX)
    m_a, m_b = np.frexp(a)[0], np.frexp(b)[0]
    exact = normal & ((np.abs(m_a) == 0.5) | (np.abs(m_b) == 0.5))
    exact |= (ap < 2.0**53) & (a == np.round(a)) & (b == np.round(b))
    zero = (a == 0) | (b == 0)
    lo = np.where(zero, 0.0, np.where(exact, p, _down(p)))
    hi = np.where(zero, 0.0, np.where(exact, p, _up(p)))
    return lo, hi


def div(a: np.ndarray, b: np.ndarray) -> Interval:
    """Rounded-down and rounded-up a / b for b != 0 (the remainder a - q b is exact)."""
    q = a / b
    p = q * b
    c = _SPLIT * q
    qh = c - (c - q)
    ql = q - qh
    c = _SPLIT * b
    bh = c - (c - b)
    bl = b - bh
    e = ((qh * bh - p) + qh * bl + ql * bh) + ql * bl
    err = ((a - p) - e) * np.sign(b)  # (a - q b) sign(b), exact where known: sign of a / b - q
    aq, ab, aa = np.abs(q), np.abs(b), np.abs(a)
    known = (aq > _TINY) & (aq < _HUGE) & (ab > _TINY) & (ab < _HUGE) & (aa > _TINY) & (aa < _HUGE)
    known &= np.isfinite(err)
    zero = (a == 0) & (b != 0)
    lo = np.where(zero, 0.0, np.where(known & (err >= 0), q, _down(q)))
    hi = np.where(zero, 0.0, np.where(known & (err <= 0), q, _up(q)))
    return lo, hi


def sqrt(x: np.ndarray) -> Interval:
    """Rounded-down and rounded-up sqrt(x) for x >= 0 (exact squares stay exact)."""
    r = np.sqrt(x)
    p = r * r
    c = _SPLIT * r
    rh = c - (c - r)
    rl = r - rh
    e = ((rh * rh - p) + 2.0 * rh * rl) + rl * rl
    diff = (x - p) - e  # x - r^2, exactly: sign of sqrt(x) - r
    known = (r > 2.0**-450) & (r < 2.0**500) & np.isfinite(diff)
    exact = (x == 0) | np.isinf(x)
    lo = np.where(exact, r, np.where(known & (diff >= 0), r, _down(r)))
    hi = np.where(exact, r, np.where(known & (diff <= 0), r, _up(r)))
    return np.maximum(lo, 0.0), hi


def widen_lib(r: np.ndarray, exact: np.ndarray | bool = False) -> Interval:
    """A library function's result r, widened by LIB_ULPS ulps unless known exact."""
    w = LIB_ULPS * np.abs(np.spacing(r))
    w = np.where(np.isfinite(w), w, 0.0)
    return np.where(exact, r, r - w), np.where(exact, r, r + w)


# ---------------------------------------------------------------- interval operations


def i_add(a: Interval, b: Interval) -> Interval:
    return clean(add(a[0], b[0])[0], add(a[1], b[1])[1])


def i_sub(a: Interval, b: Interval) -> Interval:
    return clean(add(a[0], -b[1])[0], add(a[1], -b[0])[1])


def i_mul(a: Interval, b: Interval) -> Interval:
    if b[0] is b[1]:  # a point (a constant): two products are enough
        a, b = b, a
    if a[0] is a[1]:
        p, q = mul(a[0], b[0]), mul(a[0], b[1])
        return clean(np.minimum(p[0], q[0]), np.maximum(p[1], q[1]))
    cands = [mul(x, y) for x in a for y in b]
    lo = np.minimum.reduce([c[0] for c in cands])
    hi = np.maximum.reduce([c[1] for c in cands])
    return clean(lo, hi)


def i_div(a: Interval, b: Interval) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """a / b, and where b may be 0 (undefined somewhere) or is exactly 0 (undefined everywhere)."""
    zero = (b[0] <= 0) & (b[1] >= 0)
    every = (b[0] == 0) & (b[1] == 0)
    safe_b = (np.where(zero, 1.0, b[0]), np.where(zero, 1.0, b[1]))
    cands = [div(x, y) for x in a for y in safe_b]
    lo = np.minimum.reduce([np.where(np.isnan(c[0]), -np.inf, c[0]) for c in cands])
    hi = np.maximum.reduce([np.where(np.isnan(c[1]), np.inf, c[1]) for c in cands])
    lo, hi = np.where(zero, -np.inf, lo), np.where(zero, np.inf, hi)
    lo, hi = clean(lo, hi)
    return lo, hi, zero, every


def _pow_nonneg(x: np.ndarray, n: int, upward: bool) -> np.ndarray:
    """x^n for x >= 0 and integer n >= 1, rounded in one direction (all factors are >= 0)."""
    pick = 1 if upward else 0
    if n > 1024:
        r = np.power(x, float(n))
        return widen_lib(r, (x == 0) | (x == 1))[pick]
    result = None
    base = x
    while True:
        if n & 1:
            result = base if result is None else mul(result, base)[pick]
        n >>= 1
        if not n:
            return result
        base = mul(base, base)[pick]


def i_ipow(a: Interval, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """a^n for an integer n: values, where undefined somewhere (0 to a negative power), everywhere."""
    lo, hi = a
    none = np.zeros(lo.shape, dtype=bool)
    if n == 0:
        return np.ones(lo.shape), np.ones(lo.shape), none, none
    m = abs(n)
    if m % 2 == 0:
        straddle = (lo < 0) & (hi > 0)
        m_lo = np.where(straddle, 0.0, np.minimum(np.abs(lo), np.abs(hi)))
        m_hi = np.maximum(np.abs(lo), np.abs(hi))
        r_lo, r_hi = _pow_nonneg(m_lo, m, False), _pow_nonneg(m_hi, m, True)
    else:
        r_lo = np.where(lo >= 0, _pow_nonneg(np.abs(lo), m, False), -_pow_nonneg(np.abs(lo), m, True))
        r_hi = np.where(hi >= 0, _pow_nonneg(np.abs(hi), m, True), -_pow_nonneg(np.abs(hi), m, False))
    r_lo, r_hi = clean(r_lo, r_hi)
    if n > 0:
        return r_lo, r_hi, none, none
    return i_div((np.ones(lo.shape), np.ones(lo.shape)), (r_lo, r_hi))


def _times_pi(m: np.ndarray, pi: tuple[float, float]) -> Interval:
    """m * (a real multiple of pi given by its enclosure [pi[0], pi[1]])."""
    with_lo, with_hi = mul(m, np.full(m.shape, pi[0])), mul(m, np.full(m.shape, pi[1]))
    return np.where(m >= 0, with_lo[0], with_hi[0]), np.where(m >= 0, with_hi[1], with_lo[1])


def _reduce(lo: np.ndarray, hi: np.ndarray, period: tuple[float, float]) -> tuple[Interval, np.ndarray]:
    """[lo, hi] shifted by k periods towards 0, as an enclosure of the real shifted values.

    The shift k * period is the float s = k * period[0] within |k| (period[1] - period[0])
    (the period's error) plus one ulp of s (its rounding); each subtraction adds one ulp
    and the result is rounded outward. Also returns where the reduction is hopeless (|k|
    too large, or not finite)."""
    with np.errstate(invalid="ignore", over="ignore"):
        k = np.round(0.5 * (lo + hi) / period[0])
    hopeless = ~np.isfinite(k) | (np.abs(k) > 2.0**50)
    k = np.where(hopeless, 0.0, k)
    s = k * period[0]
    err = np.abs(k) * (period[1] - period[0]) + np.abs(np.spacing(s))
    r_lo = np.where(hopeless, 0.0, lo) - s
    r_hi = np.where(hopeless, 0.0, hi) - s
    a = _down(r_lo - 2.0 * (err + np.abs(np.spacing(r_lo))))
    b = _up(r_hi + 2.0 * (err + np.abs(np.spacing(r_hi))))
    return (a, b), hopeless


def _multiples(offset: float) -> list[tuple[float, float, int]]:
    """Enclosures of (m + offset) pi for |m| <= 4, with the parity of m."""
    out = []
    for m in range(-4, 5):
        lo, hi = _times_pi(np.array([m + offset]), PI)
        out.append((float(lo[0]), float(hi[0]), m % 2))
    return out


_MULTIPLES = {offset: _multiples(offset) for offset in (0.0, 0.5)}
_REDUCED = 3.5 * PI[0]  # reduced bounds stay within +-(pi + 3); beyond, claim nothing


def _contains_multiple(a: np.ndarray, b: np.ndarray, offset: float, parity: int | None) -> np.ndarray:
    """Whether [a, b] (reduced: |a|, |b| < 3.5 pi) may hold (m + offset) pi for an integer m
    (of the given parity, if any). Conservative: a maybe counts as yes."""
    hit = (a < -_REDUCED) | (b > _REDUCED)
    for c_lo, c_hi, m_parity in _MULTIPLES[offset]:
        if parity is None or m_parity == parity:
            hit |= (a <= c_hi) & (c_lo <= b)
    return hit


def i_cos(a: Interval) -> Interval:
    return _trig(a, np.cos, 0.0)


def i_sin(a: Interval) -> Interval:
    return _trig(a, np.sin, 0.5)


def _trig(a: Interval, f, offset: float) -> Interval:
    """Range of sin / cos: maxima at (2m + offset) pi, minima at (2m + 1 + offset) pi."""
    lo, hi = a
    (r_lo, r_hi), hopeless = _reduce(lo, hi, TWO_PI)
    wide = hopeless | ~(r_hi - r_lo < 6.0)
    with np.errstate(invalid="ignore"):
        f_lo, f_hi = f(np.where(wide, 0.0, lo)), f(np.where(wide, 0.0, hi))
    e1, e2 = widen_lib(f_lo, (lo == 0) & ~wide), widen_lib(f_hi, (hi == 0) & ~wide)
    out_lo, out_hi = np.minimum(e1[0], e2[0]), np.maximum(e1[1], e2[1])
    r_lo, r_hi = np.where(wide, 0.0, r_lo), np.where(wide, 0.0, r_hi)
    has_max = _contains_multiple(r_lo, r_hi, offset, 0)
    has_min = _contains_multiple(r_lo, r_hi, offset, 1)
    out_lo = np.where(wide | has_min, -1.0, np.maximum(out_lo, -1.0))
    out_hi = np.where(wide | has_max, 1.0, np.minimum(out_hi, 1.0))
    return clean(out_lo, out_hi)


def i_tan(a: Interval) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """tan, and where a pole may lie in the interval (undefined there: the bound is all reals)."""
    lo, hi = a
    (r_lo, r_hi), hopeless = _reduce(lo, hi, PI)
    wide = hopeless | ~(r_hi - r_lo < 3.0)
    r_lo, r_hi = np.where(wide, 0.0, r_lo), np.where(wide, 0.0, r_hi)
    pole = wide | _contains_multiple(r_lo, r_hi, 0.5, None)
    with np.errstate(invalid="ignore"):
        t_lo = widen_lib(np.tan(np.where(pole, 0.0, lo)), lo == 0)[0]
        t_hi = widen_lib(np.tan(np.where(pole, 0.0, hi)), hi == 0)[1]
    out_lo, out_hi = clean(np.where(pole, -np.inf, t_lo), np.where(pole, np.inf, t_hi))
    return out_lo, out_hi, pole
