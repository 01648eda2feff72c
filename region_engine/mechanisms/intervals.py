"""Interval helpers for mechanism enclosures: angles modulo 2 pi against limits and signs.

Mechanisms bound their joint angles over a cell as intervals; these say what such an
interval proves (within limits everywhere, nowhere, or partly; a sine of one sign).
A limit interval of width 2 pi (within FULL_TURN_TOL) is the whole circle: no limit at all,
so lo and lo + 2 pi are one angle, not two walls. Comparisons against limits are made on
the offset past the lower limit, padded by a bound on the rounding of that reduction that
grows with the magnitudes involved (limits far from 0 lose absolute precision).
"""

from __future__ import annotations

import numpy as np

from .mechanism import ALL, NONE, PARTIAL

TWO_PI = 2.0 * np.pi
FULL_TURN_TOL = 1e-9  # a limit interval this close to 2 pi wide is a full turn
LIMIT_TOL = 1e-12  # a joint this close outside its limits is within them (rounding of the IK)
REL_PAD = 1e-12  # padding of a reduction modulo 2 pi, per unit of magnitude (>= 1000 x its rounding error)


def is_full_turn(lim_lo: float, lim_hi: float) -> bool:
    """Closed limits [lim_lo, lim_hi] that span the whole circle (a joint without limits)."""
    return bool(lim_hi - lim_lo >= TWO_PI - FULL_TURN_TOL)


def wrap_into(values: np.ndarray, lo: np.ndarray | float) -> np.ndarray:
    """Representative of each angle in [lo, lo + 2 pi) (np.mod may round up to 2 pi)."""
    off = np.mod(np.asarray(values) - lo, TWO_PI)
    return lo + np.where(off >= TWO_PI, 0.0, off)


def joint_in_limits(theta: np.ndarray, lim_lo: float, lim_hi: float, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """(representative, within limits) of point-wise joint values: the representative lies in
    [lim_lo - tol, lim_lo + 2 pi - tol) ([lim_lo, lim_lo + 2 pi) for a full turn), and `tol`
    lets values that far past either limit count as on it."""
    theta = np.asarray(theta, dtype=float)
    if is_full_turn(lim_lo, lim_hi):
        return wrap_into(theta, lim_lo), np.isfinite(theta)
    off = np.mod(theta - lim_lo + tol, TWO_PI) - tol
    off = np.where(off >= TWO_PI - tol, -tol, off)
    return lim_lo + off, off <= (lim_hi - lim_lo) + tol


def interval_in_limits(t_lo: np.ndarray, t_hi: np.ndarray, lim_lo: float, lim_hi: float) -> np.ndarray:
    """Status of an angle interval against closed limits, modulo 2 pi: ALL, PARTIAL or NONE.

    A full turn holds every (finite, not inverted) interval. Otherwise the interval's offset
    past lim_lo is reduced modulo 2 pi; its rounding error is below 1e-15 (1 + magnitudes), so
    a pad of REL_PAD times that keeps the answer a proof for limits of any magnitude."""
    t_lo, t_hi = np.asarray(t_lo, dtype=float), np.asarray(t_hi, dtype=float)
    out = np.full(t_lo.shape, PARTIAL, dtype=np.int8)
    sane = np.isfinite(t_lo) & np.isfinite(t_hi) & (t_lo <= t_hi)
    if is_full_turn(lim_lo, lim_hi):
        out[sane] = ALL
        return out
    pad = REL_PAD * (1.0 + max(abs(lim_lo), abs(lim_hi)) + np.maximum(np.abs(t_lo), np.abs(t_hi)))
    span = lim_hi - lim_lo
    with np.errstate(invalid="ignore"):
        off = np.mod(t_lo - lim_lo, TWO_PI)
        end = off + (t_hi - t_lo)
        inside = sane & (off >= pad) & (end <= span - pad)
        disjoint = sane & (off > span + pad) & (end < TWO_PI - pad)
    out[inside] = ALL
    out[disjoint] = NONE
    return out


def sine_sign(d_lo: np.ndarray, d_hi: np.ndarray) -> np.ndarray:
    """+1 / -1 where sin is strictly of that sign over [d_lo, d_hi], else 0."""
    start = np.mod(d_lo, TWO_PI)
    end = start + (d_hi - d_lo)
    out = np.zeros(d_lo.shape, dtype=np.int8)
    out[(start > 0) & (end < np.pi)] = 1
    out[(start > np.pi) & (end < TWO_PI)] = -1
    return out
