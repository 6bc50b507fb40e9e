"""A user position controller: PX4's two-loop form, position P -> velocity setpoint (with a
speed limit) -> velocity P, for the leader.

    [control]
    position_controller = "examples.positions:SpeedLimited"

    [position_params]
    max_speed = 2.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from skyflock.control import CascadeParams
from skyflock.dynamics import QuadrotorParams
from skyflock.jit import njit


@dataclass(frozen=True)
class SpeedLimitedParams:
    """The [position_params] table of SpeedLimited."""

    position_gain: float = 1.0  # position error -> velocity setpoint [1/s]
    velocity_gain: float = 10.0  # velocity error -> acceleration [1/s]
    max_speed: float = 2.0  # the velocity setpoint's magnitude is limited to this [m/s]


class SpeedLimitedGains(NamedTuple):
    kp: float  # [1/s]
    kv: float  # [1/s]
    vmax: float  # [m/s]


@njit(cache=True)
def speed_limited_accel(g, x, pos_ref, vel_ref, acc_ref):
    """v_sp = kp (p_ref - p) + v_ref, its magnitude clipped to vmax; a = kv (v_sp - v), plus
    the reference acceleration while the setpoint is not clipped."""
    c0 = g.kp * (pos_ref[0] - x[0]) + vel_ref[0]
    c1 = g.kp * (pos_ref[1] - x[1]) + vel_ref[1]
    c2 = g.kp * (pos_ref[2] - x[2]) + vel_ref[2]
    n = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    s, ff = (g.vmax / n, 0.0) if n > g.vmax else (1.0, 1.0)
    return (g.kv * (s * c0 - x[3]) + ff * acc_ref[0],
            g.kv * (s * c1 - x[4]) + ff * acc_ref[1],
            g.kv * (s * c2 - x[5]) + ff * acc_ref[2])


class SpeedLimited:
    """Position P, velocity P, a speed limit in between (a ``PositionLaw``)."""

    Params = SpeedLimitedParams

    @staticmethod
    def gains(params: SpeedLimitedParams, vehicle: QuadrotorParams,
              cascade: CascadeParams) -> SpeedLimitedGains:
        if params.max_speed <= 0.0:
            raise ValueError("max_speed must be > 0 m/s")
        return SpeedLimitedGains(params.position_gain, params.velocity_gain, params.max_speed)

    accel = staticmethod(speed_limited_accel)
