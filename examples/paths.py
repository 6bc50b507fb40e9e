"""A user leader path: a figure eight (a 1:2 Lissajous curve) that starts from rest.

    [leader]
    trajectory = "examples.paths:FigureEight"

    [trajectory_params]
    center = [0.0, 0.0, 5.0]
    width = 8.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FigureEightParams:
    """The [trajectory_params] table of FigureEight."""

    center: tuple[float, float, float] = (0.0, 0.0, 5.0)  # [m]
    width: float = 8.0  # extent along x [m] (along y: half of it)
    period: float = 20.0  # one figure eight [s]
    ramp: float = 4.0  # the size grows from 0 over this time, so the leader starts at rest [s]


class FigureEight:
    """x = c + A s(t) sin(w t), y = c + (A / 2) s(t) sin(2 w t): s(t) a smooth 0 -> 1 ramp."""

    Params = FigureEightParams

    def __init__(self, p: FigureEightParams) -> None:
        if p.period <= 0.0 or p.ramp <= 0.0:
            raise ValueError("period and ramp must be > 0 s")
        self.p = p
        self.w = 2.0 * math.pi / p.period

    def _ramp(self, t: float) -> tuple[float, float, float]:
        """s, ds/dt, d2s/dt2 of 3 u^2 - 2 u^3, u = t / ramp clamped to [0, 1]."""
        T = self.p.ramp
        u = min(max(t / T, 0.0), 1.0)
        if u >= 1.0:
            return 1.0, 0.0, 0.0
        return 3 * u * u - 2 * u**3, (6 * u - 6 * u * u) / T, (6 - 12 * u) / T**2

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, ds, dds = self._ramp(t)
        w, a = self.w, 0.5 * self.p.width
        out = []
        for amp, k in ((a, 1.0), (0.5 * a, 2.0)):  # x, then y
            f, df, ddf = math.sin(k * w * t), k * w * math.cos(k * w * t), -(k * w) ** 2 * (
                math.sin(k * w * t))
            out.append((amp * s * f, amp * (ds * f + s * df),
                        amp * (dds * f + 2 * ds * df + s * ddf)))
        c = np.asarray(self.p.center, dtype=float)
        pos = c + np.array([out[0][0], out[1][0], 0.0])
        return pos, np.array([out[0][1], out[1][1], 0.0]), np.array([out[0][2], out[1][2], 0.0])
