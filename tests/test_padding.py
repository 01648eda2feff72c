"""Padding relative to magnitude: a point just past a limit far from 0 is never proven inside.

Issue 10: with limits near 1e6 rad, points 3e-11..1.5e-10 rad past a limit were proven
inside (an absolute 1e-12 pad against errors of 1e-10). The limits are constructed here
in 40-digit arithmetic (mpmath), from elbows found by intersecting circles, so that the
point's true joint is a known distance past the limit.
"""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest

from region_engine import DesignError, design_from_dict
from region_engine.mechanisms.five_bar import PAPER_DESIGN, FiveBar
from region_engine.paving.labels import INSIDE_NEG, INSIDE_POS, label_cells

mp.mp.dps = 40
BASES, PROX, DIST = [[0.0, 0.0], [7.0, 0.0]], [8.0, 8.0], [5.0, 5.0]


def elbow_angles(p: np.ndarray) -> dict[int, mp.mpf]:
    """Branch sign -> exact angle of leg 1's proximal link reaching p (circle intersection)."""
    px, py = mp.mpf(p[0]), mp.mpf(p[1])
    a, b = mp.mpf(PROX[0]), mp.mpf(DIST[0])
    d = mp.sqrt(px**2 + py**2)
    along = (a**2 - b**2 + d**2) / (2 * d)
    h = mp.sqrt(a**2 - along**2)
    ux, uy = px / d, py / d
    out = {}
    for side in (1, -1):
        ex, ey = along * ux - side * h * uy, along * uy + side * h * ux
        sign = 1 if ex * (py - ey) - ey * (px - ex) > 0 else -1  # (E - A) x (P - E)
        out[sign] = mp.atan2(ey, ex)
    return out


def limit_past(theta: mp.mpf, delta: float, big: float, upper: bool) -> tuple[list[float], mp.mpf]:
    """Limits of width 3 near `big` with theta `delta` past one end; the true distance past."""
    turns = mp.floor((big - theta) / (2 * mp.pi))
    end = theta + turns * 2 * mp.pi + (-delta if upper else delta)
    e = float(end)
    lim = [e - 3.0, e] if upper else [e, e + 3.0]
    past = (theta - mp.mpf(e)) if upper else (mp.mpf(e) - theta)
    past = mp.fmod(past + 2 * mp.pi * (turns + 2), 2 * mp.pi)
    return lim, past


def proven_inside(mech: FiveBar, p: np.ndarray, mode: tuple[int, int]) -> bool:
    for h in (0.0, 1e-13, 1e-10):
        lab = label_cells(mech.enclose(p[None] - h, p[None] + h, mode))[0]
        if lab in (INSIDE_POS, INSIDE_NEG):
            return True
    return False


@pytest.mark.parametrize("big", [1e6, -3e5, 999.0])
def test_points_just_past_a_large_limit_are_never_proven_inside(big):
    rng = np.random.default_rng(7)
    pts = rng.uniform([1, 2], [6, 9], (40, 2))
    tried = inside_ok = 0
    for p in pts:
        for sign, theta in elbow_angles(p).items():
            for upper in (False, True):
                for delta in (3e-11, 8e-11, 1.5e-10, -1e-4):
                    lim, past = limit_past(theta, delta, big, upper)
                    mech = FiveBar(BASES, PROX, DIST, [lim, [-np.pi, np.pi]])
                    for s2 in (1, -1):
                        ik = mech.inverse_kinematics(p[None], (sign, s2))
                        if not ik.reach.all() or abs(mech.det_a(p[None], ik.joints)[0]) < 1e-3:
                            continue
                        if past < mp.pi:  # truly past the limit: never proven inside
                            tried += 1
                            assert not proven_inside(mech, p, (sign, s2)), (p, lim, float(past))
                        else:  # 1e-4 inside: proven at least on the point itself
                            inside_ok += proven_inside(mech, p, (sign, s2))
    assert tried > 200 and inside_ok > 60


@pytest.mark.parametrize("lim", [[[1e6, 1e6 + 3], [0, 3]], [[0, 3], [-1001, -1000]]])
def test_limits_beyond_1000_rad_are_refused_naming_the_field(lim):
    with pytest.raises(DesignError) as exc:
        design_from_dict({**PAPER_DESIGN, "joint_limits": lim})
    assert exc.value.field.startswith("joint_limits") and "1000" in exc.value.reason
