"""Outward-rounded interval arithmetic on numpy arrays, for enclosures that are proofs.

An interval is a pair of float arrays (lo, hi) holding every real value of a quantity.
Bounds always stand for real numbers: lo is never +inf and hi never -inf (an overflow
is "at least the largest double", not infinity), and NaN never appears (`clean`).
+ - * / and sqrt are IEEE correctly rounded, so each result is rounded outward by at
least one step unless it is known exact: a sum by Knuth's two-sum, a quotient or square
root by Dekker's product, a product when a factor is a power of two or both are small
integers. Keeping exact results exact is what keeps sqrt(1 - t^2) defined at t = 1.
Library functions (exp, log, sin, ...) are widened by LIB_ULPS units in the last place:
numpy's are within 1 ulp on this machine (benchmarks/fuzz_bounds.py measures them
against mpmath), vendor libraries such as SVML claim 4.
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


def _step(x: np.ndarray) -> np.ndarray:
    """At least one ulp of x (|x| 2^-52, plus the smallest subnormal); finite even for inf.

    x -+ _step(x) rounds to at least one representable step beyond x, which is where the
    real result of a correctly rounded operation can be; cheaper than np.nextafter."""
    return np.minimum(np.abs(x), MAX) * 2.0**-52 + 5e-324


def _down(x: np.ndarray) -> np.ndarray:
    return x - _step(x)


def _up(x: np.ndarray) -> np.ndarray:
    return x + _step(x)


def clean(lo: np.ndarray, hi: np.ndarray) -> Interval:
    """No NaN, bounds that are real numbers, never inverted (an inverted pair is widened to all reals)."""
    lo = np.minimum(np.where(np.isnan(lo), -np.inf, lo), MAX)
    hi = np.maximum(np.where(np.isnan(hi), np.inf, hi), -MAX)
    inverted = lo > hi
    return np.where(inverted, -np.inf, lo), np.where(inverted, np.inf, hi)


def add(a: np.ndarray, b: np.ndarray, exact: bool = True) -> Interval:
    """Rounded-down and rounded-up a + b (two-sum: the float sum plus its exact error).

    exact=False skips the exactness test and always widens by one step (cheaper)."""
    s = a + b
    if not exact:
        d = _step(s)
        return s - d, s + d
    bb = s - a
    err = (a - (s - bb)) + (b - bb)
    known = np.isfinite(s) & np.isfinite(err)
    return np.where(known & (err >= 0), s, _down(s)), np.where(known & (err <= 0), s, _up(s))


def mul(a: np.ndarray, b: np.ndarray, exact: bool = True) -> Interval:
    """Rounded-down and rounded-up a * b; 0 * inf is 0 (a bound times zero).

    The float product is kept (not widened) where it is surely exact: a factor is a power
    of two, or both are integers with a product below 2^53 (no underflow, no overflow).
    exact=False skips that test and always widens by one step (cheaper)."""
    p = a * b
    if not exact:  # 0 * inf gives NaN here, which `clean` widens to all reals
        d = _step(p)
        return p - d, p + d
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


def i_add(a: Interval, b: Interval, exact: bool = True) -> Interval:
    return clean(add(a[0], b[0], exact)[0], add(a[1], b[1], exact)[1])


def i_sub(a: Interval, b: Interval, exact: bool = True) -> Interval:
    return clean(add(a[0], -b[1], exact)[0], add(a[1], -b[0], exact)[1])


def i_mul(a: Interval, b: Interval, exact: bool = True) -> Interval:
    if b[0] is b[1]:  # a point (a constant): two products are enough
        a, b = b, a
    if a[0] is a[1]:
        p, q = mul(a[0], b[0], exact), mul(a[0], b[1], exact)
        return clean(np.minimum(p[0], q[0]), np.maximum(p[1], q[1]))
    cands = [mul(x, y, exact) for x in a for y in b]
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


def _reduce(lo: np.ndarray, hi: np.ndarray, period: tuple[float, float]) -> tuple[Interval, np.ndarray]:
    """[lo, hi] shifted by k periods towards 0, as an enclosure of the real shifted values.

    The real shift k * period differs from the float s = k * period[0] by at most
    err = |k| (period[1] - period[0]) (the period's error) + one ulp of s (its rounding);
    each bound is then moved out by 2 err + 2 ulps of itself, which also covers the
    rounding of both subtractions. Also returns where the reduction is hopeless (|k| too
    large, or not finite): there the bounds are meaningless."""
    with np.errstate(invalid="ignore", over="ignore"):
        k = np.round((lo + hi) * (0.5 / period[0]))
        hopeless = ~(np.abs(k) <= 2.0**50)  # NaN and inf too
        s = k * period[0]
        err2 = np.abs(k) * (2.0 * ((period[1] - period[0]) + period[0] * 2.0**-52))
        r_lo, r_hi = lo - s, hi - s
        a = r_lo - (err2 + (np.abs(r_lo) * 2.0**-51 + 1e-322))
        b = r_hi + (err2 + (np.abs(r_hi) * 2.0**-51 + 1e-322))
    return (a, b), hopeless


_SLACK = 1e-12  # far above the errors of pi's enclosure and of the division below, for |x| < 4 pi


def _multiples(a: np.ndarray, b: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """Integers m with (m + offset) pi possibly in [a, b], as a range [m_lo, m_hi] (empty if
    m_lo > m_hi); conservative. Only for reduced bounds (|a|, |b| below about 4 pi)."""
    with np.errstate(invalid="ignore"):
        m_lo = np.ceil(a * (1.0 / PI[0]) - (offset + _SLACK))
        m_hi = np.floor(b * (1.0 / PI[0]) - (offset - _SLACK))
    return m_lo, m_hi


def i_cos(a: Interval, precise: bool = True) -> Interval:
    return _trig(a, np.cos, 0.0, precise)


def i_sin(a: Interval, precise: bool = True) -> Interval:
    return _trig(a, np.sin, 0.5, precise)


_LIB = LIB_ULPS * 2.0**-52  # relative widening of library results: at least LIB_ULPS ulps


def _trig(a: Interval, f, offset: float, precise: bool) -> Interval:
    """Range of sin / cos: maxima at (2m + offset) pi, minima at (2m + 1 + offset) pi.

    End values come from the library on the original bounds (accurate for any argument);
    only the search for extrema uses the reduced bounds, with its error included. With
    `precise`, sin(0) = 0 and cos(0) = 1 stay exact."""
    lo, hi = a
    (r_lo, r_hi), hopeless = _reduce(lo, hi, TWO_PI)
    wide = hopeless | ~(r_hi - r_lo < 6.0)  # then |r_lo|, |r_hi| < pi + 3 + a little
    with np.errstate(invalid="ignore"):
        f_lo, f_hi = f(lo), f(hi)  # NaN for infinite bounds: those rows are wide
    w_lo = np.abs(f_lo) * _LIB + 5e-323  # sin of a subnormal is subnormal: the absolute part
    w_hi = np.abs(f_hi) * _LIB + 5e-323
    if precise:
        w_lo, w_hi = np.where(lo == 0, 0.0, w_lo), np.where(hi == 0, 0.0, w_hi)
    out_lo, out_hi = np.minimum(f_lo - w_lo, f_hi - w_hi), np.maximum(f_lo + w_lo, f_hi + w_hi)
    m_lo, m_hi = _multiples(r_lo, r_hi, offset)
    some, both = m_lo <= m_hi, m_hi > m_lo  # two or more integers hold both parities
    even = np.mod(m_lo, 2) == 0
    out_lo = np.where(wide | (some & (both | ~even)), -1.0, np.maximum(out_lo, -1.0))  # a minimum inside
    out_hi = np.where(wide | (some & (both | even)), 1.0, np.minimum(out_hi, 1.0))  # a maximum inside
    return out_lo, out_hi


def i_tan(a: Interval) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """tan, and where a pole may lie in the interval (undefined there: the bound is all reals)."""
    lo, hi = a
    (r_lo, r_hi), hopeless = _reduce(lo, hi, PI)
    wide = hopeless | ~(r_hi - r_lo < 3.0)  # then |r_lo|, |r_hi| < pi / 2 + 1.5 + a little
    m_lo, m_hi = _multiples(np.where(wide, 0.0, r_lo), np.where(wide, 0.0, r_hi), 0.5)
    pole = wide | (m_lo <= m_hi)
    with np.errstate(invalid="ignore"):
        t_lo = widen_lib(np.tan(np.where(pole, 0.0, lo)), lo == 0)[0]
        t_hi = widen_lib(np.tan(np.where(pole, 0.0, hi)), hi == 0)[1]
    out_lo, out_hi = clean(np.where(pole, -np.inf, t_lo), np.where(pole, np.inf, t_hi))
    return out_lo, out_hi, pole
