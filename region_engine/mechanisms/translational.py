"""A platform that only translates (the Delta's): pose P = (x, y, z), platform points
B_i = P + r e_i, base joints A_i = R e_i, each leg in its own frame (e_i, w_i, z).

Leg i sees its platform point through D = B_i - A_i = P + (r - R) e_i in its frame:
u = D . e_i, v = D . w_i (along the actuated joint's axis), h = D . z. Over a cell the box
of B_i is the cell shifted, and u, v, h are linear in P, so their ranges are exact (padded).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .rr_leg import PAD

DEFAULT_ANGLES = (0.0, 2.0 * np.pi / 3.0, 4.0 * np.pi / 3.0)

Interval = tuple[np.ndarray, np.ndarray]


class TranslationalPlatform:
    """Base radius R, platform radius r and the legs' angles g_i about z."""

    def __init__(self, base_radius: float, platform_radius: float, base_angles: Any = DEFAULT_ANGLES) -> None:
        self.base_radius = float(base_radius)
        self.platform_radius = float(platform_radius)
        self.angles = np.asarray(base_angles, dtype=float).reshape(-1)
        g = self.angles
        self.e = np.stack([np.cos(g), np.sin(g), np.zeros_like(g)], axis=1)  # (legs, 3)
        self.w = np.stack([-np.sin(g), np.cos(g), np.zeros_like(g)], axis=1)
        self.offset = (self.platform_radius - self.base_radius) * self.e  # D = P + offset_i
        self.bases = self.base_radius * self.e
        for arr in (self.e, self.w, self.offset, self.bases):
            arr.setflags(write=False)

    def attachment(self, points: np.ndarray) -> np.ndarray:
        """(k, legs, 3) platform points B_i."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        return p[:, None, :] + self.platform_radius * self.e[None]

    def leg_coords(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(u, v, h), each (k, legs): D = B_i - A_i in leg i's frame."""
        d = np.asarray(points, dtype=float).reshape(-1, 3)[:, None, :] + self.offset[None]
        return (d * self.e[None]).sum(axis=-1), (d * self.w[None]).sum(axis=-1), d[..., 2]

    def leg_boxes(self, lo: np.ndarray, hi: np.ndarray, leg: int) -> tuple[Interval, Interval, Interval]:
        """Ranges of (u, v, h) of leg `leg` over the boxes [lo, hi] (k, 3), padded."""
        c, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        out = []
        for axis in (self.e[leg], self.w[leg]):
            mid = c[:, 0] * axis[0] + c[:, 1] * axis[1] + self.offset[leg] @ axis
            spread = np.abs(axis[0]) * half[:, 0] + np.abs(axis[1]) * half[:, 1]
            pad = PAD * (1.0 + np.abs(mid) + spread)
            out.append((mid - spread - pad, mid + spread + pad))
        return out[0], out[1], (lo[:, 2], hi[:, 2])

    def offset_box(self, lo: np.ndarray, hi: np.ndarray, leg: int) -> Interval:
        """The box of D = B_i - A_i: the cell shifted (k, 3) each, padded."""
        d_lo, d_hi = lo + self.offset[leg], hi + self.offset[leg]
        return d_lo - PAD * (1.0 + np.abs(d_lo)), d_hi + PAD * (1.0 + np.abs(d_hi))

    def describe(self) -> dict[str, Any]:
        return {
            "base_radius": self.base_radius,
            "platform_radius": self.platform_radius,
            "base_angles": self.angles.tolist(),
        }
