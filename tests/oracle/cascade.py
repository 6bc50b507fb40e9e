"""Outer loops: position PD -> thrust and desired attitude -> body-rate reference.

Position loop (paper: kp = kd = 10):
    a_des = kp (p_ref - p) + kd (v_ref - v) + a_ref
Thrust and attitude from a_des, compensating gravity and the known drag k_t:
    F = m (a_des + g e3) + k_t v,   u = F . (J1 e3),   J1_des e3 = F / |F|
with the tilt of F limited to ``max_tilt``. Attitude loop: a square-root
controller on each Euler-angle error e (linear, gain k, for small errors;
sqrt(2 alpha |e|) beyond, so the rate it asks for can be stopped with the
angular acceleration alpha the rotors can give), turned into body rates with
W(eta2)^-1 and limited to ``max_rate``. A plain proportional attitude loop
with saturating rotors falls into a pitch limit cycle when the true inertia
is twice the model's; the square-root shape does not. The rate loop (L1 or
baseline) then tracks that reference.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from skyflock.control.cascade import CascadeParams
from skyflock.dynamics.params import QuadrotorParams

from .rotations import body_rates_from_euler_rates, body_z_axis, wrap_angle

Array = NDArray[np.float64]


def position_pd(
    pos: Array, vel: Array, pos_ref: Array, vel_ref: Array, acc_ref: Array, prm: CascadeParams
) -> Array:
    """Desired acceleration (N, 3) [m/s^2] of the PD loop with feed-forward."""
    return prm.kp * (pos_ref - pos) + prm.kd * (vel_ref - vel) + acc_ref


def thrust_and_attitude(
    a_des: Array, yaw_des: Array, vel: Array, euler: Array, quad: QuadrotorParams,
    prm: CascadeParams,
) -> tuple[Array, Array]:
    """Collective thrust u (N,) [N] and desired Euler angles (N, 3) [rad]."""
    f = quad.mass * a_des + quad.drag_translational * vel
    f[:, 2] += quad.mass * quad.gravity
    f[:, 2] = np.maximum(f[:, 2], 0.05 * quad.mass * quad.gravity)
    horiz = np.hypot(f[:, 0], f[:, 1])
    h_max = f[:, 2] * math.tan(math.radians(prm.max_tilt_deg))
    scale = np.where(horiz > h_max, h_max / np.where(horiz > 0.0, horiz, 1.0), 1.0)
    f[:, 0] *= scale
    f[:, 1] *= scale
    thrust = np.maximum(np.einsum("ij,ij->i", f, body_z_axis(euler)), 0.0)
    fn = f / np.linalg.norm(f, axis=1, keepdims=True)
    c, s = np.cos(yaw_des), np.sin(yaw_des)
    a1 = c * fn[:, 0] + s * fn[:, 1]  # sin(theta) cos(phi)
    a2 = s * fn[:, 0] - c * fn[:, 1]  # sin(phi)
    phi = np.arcsin(np.clip(a2, -1.0, 1.0))
    theta = np.arctan2(a1, fn[:, 2])
    return thrust, np.stack((phi, theta, yaw_des), axis=1)


def rate_reference(euler: Array, euler_des: Array, prm: CascadeParams) -> Array:
    """Body-rate reference (N, 3) [rad/s] from the attitude error."""
    err = wrap_angle(euler_des - euler)
    gains = np.array([prm.attitude_gain, prm.attitude_gain, prm.yaw_gain])
    rates = body_rates_from_euler_rates(euler, sqrt_controller(err, gains, prm.max_angular_accel))
    return np.clip(rates, -prm.max_rate, prm.max_rate)


def sqrt_controller(err: Array, gain: Array, accel: float) -> Array:
    """k e near zero, sign(e) sqrt(2 alpha (|e| - alpha/(2 k^2))) beyond alpha/k^2."""
    linear = accel / gain**2
    mag = np.abs(err)
    far = np.sqrt(2.0 * accel * np.maximum(mag - 0.5 * linear, 0.0))
    return np.where(mag > linear, np.sign(err) * far, gain * err)
