"""Interval helpers for mechanism enclosures: angles modulo 2 pi against limits and signs.

Mechanisms bound their joint angles over a cell as intervals; these say what such an
interval proves (within limits everywhere, nowhere, or partly; a sine of one sign).
"""

from __future__ import annotations

import numpy as np

from .mechanism import ALL, NONE, PARTIAL


def wrap_into(values: np.ndarray, lo: np.ndarray) -> np.ndarray:
    """Representative of each angle in [lo, lo + 2 pi)."""
    return lo + np.mod(values - lo, 2.0 * np.pi)


def interval_in_limits(t_lo: np.ndarray, t_hi: np.ndarray, lim_lo: float, lim_hi: float) -> np.ndarray:
    """Status of an angle interval against closed limits, modulo 2 pi: ALL, PARTIAL or NONE."""
    two_pi = 2.0 * np.pi
    width = t_hi - t_lo
    start = wrap_into(t_lo, np.asarray(lim_lo))
    end = start + width
    inside = (end <= lim_hi) & (width < two_pi)
    disjoint = (start > lim_hi) & (end < lim_lo + two_pi)
    out = np.full(t_lo.shape, PARTIAL, dtype=np.int8)
    out[inside] = ALL
    out[disjoint] = NONE
    return out


def sine_sign(d_lo: np.ndarray, d_hi: np.ndarray) -> np.ndarray:
    """+1 / -1 where sin is strictly of that sign over [d_lo, d_hi], else 0."""
    two_pi = 2.0 * np.pi
    start = np.mod(d_lo, two_pi)
    end = start + (d_hi - d_lo)
    out = np.zeros(d_lo.shape, dtype=np.int8)
    out[(start > 0) & (end < np.pi)] = 1
    out[(start > np.pi) & (end < two_pi)] = -1
    return out
