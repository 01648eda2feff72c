"""Timing a fixed joint path under velocity and acceleration limits.

The geometry is never changed: only when each point of the plan is reached is chosen. The path
is cut at its stops (task points of a point-to-point task, the mode changes, the ends), where the
joints are at rest, and each section gets the fastest timing whose velocities and accelerations
at the points, and whose mean velocity and mean acceleration between consecutive points, are
within the limits by construction (`plan_kernels.discrete_timing`: per chord a bound that the
speed profile meets term by term, from rest to rest by a forward and a backward pass, compiled).
It replaced a spline timed by toppra (TOPP-RA), checked after and repaired by slowing: on the
paper's five-bar 5-point task the duration is 1% longer (8.87 s against 8.78 s) and the timing
~300 times faster (0.1 ms against 18-45 ms); it cannot fail, so it needs no fallback.
"""

from __future__ import annotations

import numpy as np

SLACK = 1 - 1e-9  # limits are met with this margin, against rounding


def time_plan(
    q: np.ndarray, stops: np.ndarray, vmax: np.ndarray, amax: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time, velocities, accelerations) at each point of the plan's joint path q, at rest at every
    stop (stops[i]: point i is one; the first and last points are); points repeating the previous
    one get its time and state (a mode change, a repeated task point)."""
    from .plan_kernels import discrete_timing

    q = np.ascontiguousarray(q, dtype=float)
    stops = np.asarray(stops, dtype=bool).copy()
    if len(q) == 0:
        return np.zeros(0), np.zeros_like(q), np.zeros_like(q)
    stops[0] = stops[-1] = True
    vmax = np.asarray(vmax, dtype=float) * SLACK
    amax = np.asarray(amax, dtype=float) * SLACK
    return discrete_timing(q, stops, vmax, amax)
