"""Attitude conventions, written once.

Frames: world is z-up (eq. 1 has gravity along -z). Attitude is the Euler
triple ``(phi, theta, psi)`` = (roll, pitch, yaw) in radians, ZYX order, so
that ``J1 = Rz(psi) @ Ry(theta) @ Rx(phi)`` maps body to world (eq. 2).
Body rates ``v2 = (p, q, r)`` are in rad/s in the body frame.

Every function takes arrays shaped ``(N, 3)`` and works on the whole swarm.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def rotation_matrix(euler: Array) -> Array:
    """J1(eta2) of eq. (2), shape (N, 3, 3): body -> world."""
    phi, theta, psi = euler[:, 0], euler[:, 1], euler[:, 2]
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    r = np.empty((euler.shape[0], 3, 3))
    r[:, 0, 0] = cp * ct
    r[:, 0, 1] = -sp * cf + cp * st * sf
    r[:, 0, 2] = sp * sf + cp * cf * st
    r[:, 1, 0] = sp * ct
    r[:, 1, 1] = cp * cf + sf * st * sp
    r[:, 1, 2] = -cp * sf + sp * cf * st
    r[:, 2, 0] = -st
    r[:, 2, 1] = ct * sf
    r[:, 2, 2] = cf * ct
    return r


def body_z_axis(euler: Array) -> Array:
    """Third column of J1 (the thrust direction in world), shape (N, 3)."""
    phi, theta, psi = euler[:, 0], euler[:, 1], euler[:, 2]
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    return np.stack((sp * sf + cp * cf * st, -cp * sf + sp * cf * st, cf * ct), axis=1)


def euler_rates(euler: Array, rates: Array) -> Array:
    """d(eta2)/dt from body rates: eta2_dot = W(eta2) v2 (valid for |theta| < 90 deg)."""
    phi, theta = euler[:, 0], euler[:, 1]
    cf, sf = np.cos(phi), np.sin(phi)
    ct, tt = np.cos(theta), np.tan(theta)
    p, q, r = rates[:, 0], rates[:, 1], rates[:, 2]
    return np.stack(
        (p + sf * tt * q + cf * tt * r, cf * q - sf * r, (sf * q + cf * r) / ct), axis=1
    )


def body_rates_from_euler_rates(euler: Array, euler_dot: Array) -> Array:
    """Inverse of :func:`euler_rates`: v2 = W(eta2)^-1 eta2_dot."""
    phi, theta = euler[:, 0], euler[:, 1]
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    dphi, dtheta, dpsi = euler_dot[:, 0], euler_dot[:, 1], euler_dot[:, 2]
    return np.stack(
        (dphi - st * dpsi, cf * dtheta + sf * ct * dpsi, -sf * dtheta + cf * ct * dpsi), axis=1
    )


def wrap_angle(a: Array) -> Array:
    """Wrap angles to [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi
