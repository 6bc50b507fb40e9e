"""Control allocation: torques and thrust -> rotor forces within motor limits.

Inside the limits this is exactly the inverse of eq. (7). When a request
cannot be met, priorities are: roll/pitch torque (keeps the vehicle upright;
scaled down together, so its direction is kept), then collective thrust
(shifted into the feasible band), then yaw torque (given what headroom is
left). With f1 = b + dq + y, f3 = b - dq + y, f2 = b + dp - y, f4 = b - dp - y:
tau_p = 2 l dp, tau_q = 2 l dq, tau_r = 4 c y, u = 4 b.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from skyflock.dynamics.params import QuadrotorParams

from .dynamics import unmix

Array = NDArray[np.float64]


def allocate(torque: Array, thrust: Array, params: QuadrotorParams) -> Array:
    """Rotor forces (N, 4) [N] realising (torque (N, 3), thrust (N,)) as closely as the
    limits allow."""
    lo, hi = params.motor_force_min, params.motor_force_max
    exact = unmix(torque, thrust, params)
    feasible = np.all((exact >= lo) & (exact <= hi), axis=1)
    if np.all(feasible):
        return exact
    return np.where(feasible[:, None], exact, _prioritised(torque, thrust, params))


def _prioritised(torque: Array, thrust: Array, params: QuadrotorParams) -> Array:
    lo, hi = params.motor_force_min, params.motor_force_max
    span = hi - lo
    dp = torque[:, 0] / (2.0 * params.arm_length)
    dq = torque[:, 1] / (2.0 * params.arm_length)
    need = 2.0 * np.maximum(np.abs(dp), np.abs(dq))
    s = np.where(need > span, span / np.maximum(need, span), 1.0)
    dp *= s
    dq *= s
    m = np.maximum(np.abs(dp), np.abs(dq))
    b = np.clip(thrust / 4.0, lo + m, hi - m)
    y_req = torque[:, 2] / (4.0 * params.torque_ratio)
    y_hi = np.minimum(hi - b - np.abs(dq), b - np.abs(dp) - lo)
    y_lo = -np.minimum(b - np.abs(dq) - lo, hi - b - np.abs(dp))
    y = np.clip(y_req, y_lo, np.maximum(y_hi, y_lo))
    return np.stack((b + dq + y, b + dp - y, b - dq + y, b - dp - y), axis=1)
