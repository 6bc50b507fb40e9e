"""Nonlinear quadrotor model of eq. (1)-(7): the law the simulator runs, written once.

State of one vehicle, 12 numbers, world z-up:
    [0:3]  eta1      position x, y, z            [m]
    [3:6]  eta1_dot  velocity                     [m/s]
    [6:9]  eta2      Euler angles phi, theta, psi [rad] (roll, pitch, yaw; ZYX:
                     J1 = Rz(psi) Ry(theta) Rx(phi) maps body to world, eq. 2)
    [9:12] v2        body rates p, q, r          [rad/s]
A swarm is an array (N, 12), row 0 the leader.

Inputs are the four rotor forces f_i [N], held over a step (zero-order hold, as a motor
command is); :func:`mix` turns them into the body torques, the collective thrust and the
rotor-speed sum of eq. (6)-(7). Every function here is a Numba ``njit`` law over one
vehicle (``skyflock.jit``; small vectors as tuples, ``skyflock.vec3``);
:func:`swarm_derivative` loops it over a swarm.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..jit import njit
from ..vec3 import vec
from .params import QuadrotorParams

Array = NDArray[np.float64]

POS = slice(0, 3)
VEL = slice(3, 6)
EULER = slice(6, 9)
RATES = slice(9, 12)
STATE_DIM = 12


class QuadrotorModel(NamedTuple):
    """Table 1 as the compiled laws read it; :func:`model` builds it from the parameters."""

    mass: float  # m [kg]
    gravity: float  # g [m/s^2]
    drag_translational: float  # k_t [N s/m]
    drag_rotational: float  # k_r [N m s/rad]
    rotor_inertia: float  # I_R [kg m^2]
    thrust_factor: float  # k [N s^2/rad^2], f_i = k Omega_i^2
    arm_length: float  # l [m]
    torque_ratio: float  # c = d / k [m], eq. (7)'s yaw row
    arm_cos: float  # cos of the turn of the rotor layout from eq. (7)'s (params.FRAMES)
    arm_sin: float  # sin of that turn: (1, 0) is eq. (7) itself
    motor_force_min: float  # lower limit of each f_i [N]
    motor_force_max: float  # upper limit of each f_i [N]


def mixer_matrix(params: QuadrotorParams) -> Array:
    """M of eq. (7): [tau_p, tau_q, tau_r, u] = M @ [f1, f2, f3, f4]; with frame "x" its
    roll and pitch rows turned as the rotor layout is (:func:`mix`)."""
    l_, c = params.arm_length, params.torque_ratio
    ca, sa = params.arm_rotation
    plus = np.array([[0.0, l_, 0.0, -l_], [l_, 0.0, -l_, 0.0]])
    turn = np.array([[ca, -sa], [sa, ca]])
    return np.vstack([turn @ plus, [[c, -c, c, -c], [1.0, 1.0, 1.0, 1.0]]])


def model(p: QuadrotorParams) -> QuadrotorModel:
    """The record of ``p`` the laws take."""
    ca, sa = p.arm_rotation
    return QuadrotorModel(
        mass=p.mass, gravity=p.gravity, drag_translational=p.drag_translational,
        drag_rotational=p.drag_rotational, rotor_inertia=p.rotor_inertia,
        thrust_factor=p.thrust_factor, arm_length=p.arm_length, torque_ratio=p.torque_ratio,
        motor_force_min=p.motor_force_min, motor_force_max=p.motor_force_max,
        arm_cos=ca, arm_sin=sa,
    )


@njit(cache=True, inline="always")
def mix(forces, m):
    """Eq. (6)-(7) of the rotor forces f1..f4 [N] (a 4-tuple): returns the body torque
    (tau_p, tau_q, tau_r) [N m], the thrust u [N] and Omega = O1 - O2 + O3 - O4 [rad/s]
    (f_i = k Omega_i^2; a force below zero counts as zero speed).

    The roll and pitch torques of eq. (7)'s layout are turned as the rotors are
    (``m.arm_cos``, ``m.arm_sin``): turning every rotor by an angle about body z turns
    r x f e3 by the same angle (exact for eq. 7's own layout, cos 1 and sin 0)."""
    f1, f2, f3, f4 = forces
    k = 1.0 / m.thrust_factor
    om = (math.sqrt(max(f1, 0.0) * k) - math.sqrt(max(f2, 0.0) * k)
          + math.sqrt(max(f3, 0.0) * k) - math.sqrt(max(f4, 0.0) * k))
    tp, tq = m.arm_length * (f2 - f4), m.arm_length * (f1 - f3)
    ca, sa = m.arm_cos, m.arm_sin
    torque = (ca * tp - sa * tq, sa * tp + ca * tq, m.torque_ratio * (f1 - f2 + f3 - f4))
    return torque, f1 + f2 + f3 + f4, om


SMALL_TURN = 0.05  # [rad] a turn below it has its sine and cosine by their series


@njit(cache=True, inline="always")
def euler_trig(x):
    """(cos phi, sin phi, cos theta, sin theta, cos psi, sin psi) of state ``x`` (12,): the
    rotation of eq. (2) as :func:`derivative_at` reads it."""
    return (math.cos(x[6]), math.sin(x[6]), math.cos(x[7]), math.sin(x[7]),
            math.cos(x[8]), math.sin(x[8]))


@njit(cache=True, inline="always")
def _turn(c, s, d):
    """cos and sin of a + d from those of a (the angle-sum identities). For |d| <
    SMALL_TURN, those of d by their series to d^8: the first term left out is below
    d^9 / 9! < 6e-18, under a rounding of the sum."""
    if abs(d) < SMALL_TURN:
        d2 = d * d
        sd = d * (1.0 - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0) * (1.0 - d2 * (1.0 / 42.0))))
        cd = 1.0 - d2 * 0.5 * (1.0 - d2 * (1.0 / 12.0) * (
            1.0 - d2 * (1.0 / 30.0) * (1.0 - d2 * (1.0 / 56.0))))
    else:
        cd, sd = math.cos(d), math.sin(d)
    return c * cd - s * sd, s * cd + c * sd


@njit(cache=True, inline="always")
def turned_trig(trig, d0, d1, d2):
    """:func:`euler_trig` of the angles turned by (d0, d1, d2) [rad], from ``trig`` of the
    angles: an RK4 stage's angles are the step's own plus a small turn, and this costs a
    fraction of three more sines and cosines."""
    cf, sf = _turn(trig[0], trig[1], d0)
    ct, st = _turn(trig[2], trig[3], d1)
    cp, sp = _turn(trig[4], trig[5], d2)
    return cf, sf, ct, st, cp, sp


@njit(cache=True, inline="always")
def derivative(x, thrust, torque, omega_sum, inertia, wind, m, out):
    """Right-hand side of eq. (1) and (5) with the Euler kinematics, into ``out`` (12,).

    ``x`` (12,) one state; ``thrust`` u [N]; ``torque`` body torque [N m] (Vec3);
    ``omega_sum`` Omega of eq. (6) [rad/s]; ``inertia`` the true diagonal inertia
    [kg m^2] (Vec3; the simulator may make it differ from the model the controller knows);
    ``wind`` the air's velocity [m/s, world] (Vec3): eq. (1)'s drag acts on v - wind.
    """
    derivative_at(x, euler_trig(x), thrust, torque, omega_sum, inertia, wind, m, out)


# long: derivative's inputs and the sines and cosines of x's angles
@njit(cache=True, inline="always")
def derivative_at(x, trig, thrust, torque, omega_sum, inertia, wind, m, out):
    """:func:`derivative` with the sines and cosines of ``x``'s angles given (``trig``, as
    :func:`euler_trig` returns them): a caller that has them saves the six calls."""
    vx, vy, vz = x[3], x[4], x[5]  # every input is read before ``out`` is written
    wx, wy, wz = wind[0], wind[1], wind[2]
    cf, sf, ct, st, cp, sp = trig
    p, q, r = x[9], x[10], x[11]
    ix, iy, iz = inertia[0], inertia[1], inertia[2]
    t0, t1, t2 = torque[0], torque[1], torque[2]
    out[0], out[1], out[2] = vx, vy, vz
    # eq. (1): -g e3 + J1 [0 0 u/m] - (k_t/m) (eta1_dot - wind); J1 e3 is the third column
    # of eq. (2)
    a = thrust / m.mass
    k = m.drag_translational / m.mass
    out[3] = (sp * sf + cp * cf * st) * a - k * (vx - wx)
    out[4] = (-cp * sf + sp * cf * st) * a - k * (vy - wy)
    out[5] = cf * ct * a - k * (vz - wz) - m.gravity
    # Euler kinematics eta2_dot = W(eta2) v2 (|theta| < 90 deg)
    tt = st / ct
    out[6] = p + sf * tt * q + cf * tt * r
    out[7] = cf * q - sf * r
    out[8] = (sf * q + cf * r) / ct
    # eq. (5): I^-1 (-(v2 x I v2) - I_R (v2 x z_e) Omega - k_r v2 + tau), v2 x z_e = (q, -p, 0)
    gr = m.rotor_inertia * omega_sum
    kr = m.drag_rotational
    out[9] = (-(iz - iy) * q * r - gr * q - kr * p + t0) / ix
    out[10] = (-(ix - iz) * r * p + gr * p - kr * q + t1) / iy
    out[11] = (-(iy - ix) * p * q - kr * r + t2) / iz


@njit(cache=True, inline="always")
def _stage(x, k, h, tmp):
    """x + h k into ``tmp``: an RK4 stage's state."""
    for i in range(12):
        tmp[i] = x[i] + h * k[i]


# long: the held rotor inputs (thrust, torque, rotor speed sum) and wind as derivative takes
# them, x's sines and cosines, and the caller's k1 and scratch rows (arrays that alias
# nothing keep the step in registers)
@njit(cache=True, inline="always")
def rk4_step(x, trig, k1, thrust, torque, omega_sum, inertia, wind, m, dt, work):
    """One classical Runge-Kutta 4 step of length dt [s] of :func:`derivative`, in place.

    ``trig`` is :func:`euler_trig` of ``x`` and ``k1`` (12,) the derivative at ``x`` (the
    caller has both: k1 also gives sigma(t)); ``work`` (4, 12) scratch. Inputs (and the
    wind) are held over the step. Each stage's sines and cosines are those of ``x`` turned
    by the stage's angle increment (:func:`turned_trig`).
    """
    k2, k3, k4, tmp = work[0], work[1], work[2], work[3]
    h = 0.5 * dt
    _stage(x, k1, h, tmp)
    derivative_at(tmp, turned_trig(trig, h * k1[6], h * k1[7], h * k1[8]), thrust, torque,
                  omega_sum, inertia, wind, m, k2)
    _stage(x, k2, h, tmp)
    derivative_at(tmp, turned_trig(trig, h * k2[6], h * k2[7], h * k2[8]), thrust, torque,
                  omega_sum, inertia, wind, m, k3)
    _stage(x, k3, dt, tmp)
    derivative_at(tmp, turned_trig(trig, dt * k3[6], dt * k3[7], dt * k3[8]), thrust, torque,
                  omega_sum, inertia, wind, m, k4)
    for i in range(12):
        x[i] = x[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def swarm_derivative(state, forces, inertia, m, out):
    """:func:`derivative` of every row in calm air: state (N, 12), rotor forces (N, 4),
    inertia (N, 3)."""
    for v in range(state.shape[0]):
        f = forces[v]
        torque, thrust, om = mix((f[0], f[1], f[2], f[3]), m)
        derivative(state[v], thrust, torque, om, vec(inertia[v]), (0.0, 0.0, 0.0), m, out[v])


def hover_state(positions: Array, yaw: Array | None = None) -> Array:
    """States at rest at the given positions (N, 3), level, optional yaw (N,)."""
    n = positions.shape[0]
    s = np.zeros((n, STATE_DIM))
    s[:, POS] = positions
    if yaw is not None:
        s[:, 8] = yaw
    return s
