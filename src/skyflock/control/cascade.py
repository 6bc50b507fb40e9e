"""Outer loops: position PD -> thrust and desired attitude -> body-rate reference.

Position loop (paper: kp = kd = 10):
    a_des = kp (p_ref - p) + kd (v_ref - v) + a_ref
Thrust and attitude from a_des, compensating gravity and the known drag k_t:
    F = m (a_des + g e3) + k_t v,   u = F . (J1 e3),   J1_des e3 = F / |F|
with the tilt of F limited to ``max_tilt``. Attitude loop: a square-root controller on each
Euler-angle error e (linear, gain k, for small errors; sqrt(2 alpha |e|) beyond, so the rate
it asks for can be stopped with the angular acceleration alpha the rotors can give), turned
into body rates with W(eta2)^-1 and limited to ``max_rate``. A plain proportional attitude
loop with saturating rotors falls into a pitch limit cycle when the true inertia is twice the
model's; the square-root shape does not. The rate loop (L1 or baseline) then tracks that
reference.

The laws are pure ``njit`` functions of one vehicle (3-vectors as tuples, ``skyflock.vec3``,
and the 12-number state of ``dynamics.quadrotor``) with their gains in one
:class:`CascadeGains` record.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

from ..jit import njit
from ..vec3 import add, scale, sub


@dataclass(frozen=True)
class CascadeParams:
    """Gains and limits of the outer loops."""

    kp: float = 10.0  # position gain [1/s^2], paper
    kd: float = 10.0  # velocity gain [1/s], paper
    max_tilt_deg: float = 35.0  # limit on the tilt of the thrust vector [deg]
    attitude_gain: float = 15.0  # roll/pitch angle -> rate gain [1/s]
    yaw_gain: float = 5.0  # yaw angle -> rate gain [1/s]
    max_rate: float = 3.0  # limit on each body-rate reference [rad/s]
    max_angular_accel: float = 20.0  # alpha of the square-root attitude loop [rad/s^2]


class CascadeGains(NamedTuple):
    """:class:`CascadeParams` as the compiled laws read them (:func:`cascade_gains`)."""

    kp: float  # [1/s^2]
    kd: float  # [1/s]
    tan_max_tilt: float  # tan(max_tilt) [-]
    attitude_gain: float  # [1/s]
    yaw_gain: float  # [1/s]
    max_rate: float  # [rad/s]
    max_angular_accel: float  # [rad/s^2]


def cascade_gains(p: CascadeParams) -> CascadeGains:
    return CascadeGains(
        kp=p.kp, kd=p.kd, tan_max_tilt=math.tan(math.radians(p.max_tilt_deg)),
        attitude_gain=p.attitude_gain, yaw_gain=p.yaw_gain, max_rate=p.max_rate,
        max_angular_accel=p.max_angular_accel,
    )


@njit(cache=True, inline="always")
def position_pd(pos, vel, pos_ref, vel_ref, acc_ref, g):
    """Desired acceleration [m/s^2] of the PD loop with feed-forward (all Vec3)."""
    return add(add(scale(g.kp, sub(pos_ref, pos)), scale(g.kd, sub(vel_ref, vel))), acc_ref)


@njit(cache=True, inline="always")
def thrust_attitude(a_des, yaw, x, quad, g):
    """Collective thrust u [N] and desired Euler angles (Vec3) [rad] for the desired
    acceleration ``a_des`` (Vec3) [m/s^2] and heading ``yaw`` [rad] of a vehicle in state
    ``x`` (12,)."""
    m = quad.mass
    f0 = m * a_des[0] + quad.drag_translational * x[3]
    f1 = m * a_des[1] + quad.drag_translational * x[4]
    f2 = max(m * a_des[2] + quad.drag_translational * x[5] + m * quad.gravity,
             0.05 * m * quad.gravity)
    horiz = math.hypot(f0, f1)
    h_max = f2 * g.tan_max_tilt
    if horiz > h_max:
        s = h_max / (horiz if horiz > 0.0 else 1.0)
        f0 *= s
        f1 *= s
    cf, sf = math.cos(x[6]), math.sin(x[6])
    ct, st = math.cos(x[7]), math.sin(x[7])
    cp, sp = math.cos(x[8]), math.sin(x[8])
    thrust = max(f0 * (sp * sf + cp * cf * st) + f1 * (-cp * sf + sp * cf * st) + f2 * cf * ct,
                 0.0)  # F . (J1 e3)
    nrm = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    fn0, fn1, fn2 = f0 / nrm, f1 / nrm, f2 / nrm
    c, s = math.cos(yaw), math.sin(yaw)
    a1 = c * fn0 + s * fn1  # sin(theta) cos(phi)
    a2 = s * fn0 - c * fn1  # sin(phi)
    return thrust, (math.asin(min(max(a2, -1.0), 1.0)), math.atan2(a1, fn2), yaw)


@njit(cache=True, inline="always")
def wrap_angle(a):
    """``a`` [rad] wrapped to [-pi, pi): ``a`` itself when it is in that range already (the
    modulo, a call of Numba's floor-modulo helper, measured 8 % of a physics step)."""
    if -math.pi <= a < math.pi:
        return a
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True, inline="always")
def sqrt_controller(e, gain, accel):
    """k e near zero, sign(e) sqrt(2 alpha (|e| - alpha/(2 k^2))) beyond alpha/k^2."""
    linear = accel / (gain * gain)
    mag = abs(e)
    if mag > linear:
        s = 1.0 if e > 0 else (-1.0 if e < 0 else 0.0)
        return s * math.sqrt(2.0 * accel * max(mag - 0.5 * linear, 0.0))
    return gain * e


@njit(cache=True, inline="always")
def rate_reference(x, trig, euler_des, g):
    """Body-rate reference (Vec3) [rad/s] from the attitude error of state ``x`` (12,) to
    ``euler_des`` (3,): square-root attitude loop, W(eta2)^-1, clipped to +-max_rate.
    ``trig``: (cos phi, sin phi, cos theta, sin theta, ...) of ``x``'s angles
    (``dynamics.quadrotor.euler_trig``, which the caller also gives the model)."""
    acc = g.max_angular_accel
    dphi = sqrt_controller(wrap_angle(euler_des[0] - x[6]), g.attitude_gain, acc)
    dth = sqrt_controller(wrap_angle(euler_des[1] - x[7]), g.attitude_gain, acc)
    dpsi = sqrt_controller(wrap_angle(euler_des[2] - x[8]), g.yaw_gain, acc)
    cf, sf, ct, st = trig[0], trig[1], trig[2], trig[3]
    lim = g.max_rate
    return (min(max(dphi - st * dpsi, -lim), lim),
            min(max(cf * dth + sf * ct * dpsi, -lim), lim),
            min(max(-sf * dth + cf * ct * dpsi, -lim), lim))


@njit(cache=True, inline="always")
def attitude_error(x, euler_des):
    """|wrap(eta2_des - eta2)| [rad] of state ``x``: the attitude tracking error recorded."""
    s2 = 0.0
    for a in range(3):
        e = wrap_angle(euler_des[a] - x[6 + a])
        s2 += e * e
    return math.sqrt(s2)


@dataclass(frozen=True)
class PdParams:
    """The built-in PD's gains: those of [control] (kp, kd)."""

    kp: float = 10.0  # [1/s^2]
    kd: float = 10.0  # [1/s]


@njit(cache=True, inline="always")
def pd_accel(g, x, pos_ref, vel_ref, acc_ref):
    """:func:`position_pd` in the ``PositionLaw`` form."""
    return position_pd((x[0], x[1], x[2]), (x[3], x[4], x[5]), pos_ref, vel_ref, acc_ref, g)


class PdLaw:
    """The built-in PD position loop as a ``control.contracts.PositionLaw``."""

    Params = PdParams

    @staticmethod
    def gains(params: PdParams, vehicle: object, cascade: CascadeParams) -> CascadeGains:
        return cascade_gains(dataclasses.replace(cascade, kp=params.kp, kd=params.kd))

    accel = staticmethod(pd_accel)
