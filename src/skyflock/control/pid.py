"""PID body-rate controller in the form of PX4's multicopter rate controller.

PX4 (``src/lib/rate_control/rate_control.cpp``) computes, per axis,

    torque = P e + I_int - D w_dot_f + FF r,      e = r - w

with ``w_dot_f`` the angular acceleration (the derivative of the measured rate, not of the
error, so a step in the reference does not kick the D term) through a first-order low-pass
filter, and then advances the integral *after* the output, with three guards:

* anti-windup from the allocator: while the torque the rotors produced fell short of the
  torque asked for in one direction (saturation), errors that would push further that way
  are not integrated;
* the I-term factor max(0, 1 - (e / 400 deg/s)^2), which slows integration during large
  rate errors (flips) so that the integral does not bounce back afterwards;
* the integral is clamped to +-``integrator_limit``.

skyflock's gains are per unit of model inertia: the law computes an angular acceleration
[rad/s^2] and the torque is I_M times it, so the defaults carry over between vehicles. The
defaults put P at the L1 reference model's pole (100 rad/s) and the integral's zero a decade
below it. The law is one ``njit`` step of one vehicle (:func:`pid_update`), state in a
:class:`PidVehicle` record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..dynamics.params import QuadrotorParams
from ..jit import njit
from ..vec3 import Vec3

Array = NDArray[np.float64]
I_FACTOR_RATE = math.radians(400.0)  # [rad/s] the rate error scale of PX4's I-term factor


@dataclass(frozen=True)
class PidParams:
    """Gains of the PID rate controller, per axis (roll, pitch, yaw): the ``[pid]`` table."""

    kp: tuple[float, float, float] = (100.0, 100.0, 100.0)  # P [1/s]
    ki: tuple[float, float, float] = (1000.0, 1000.0, 1000.0)  # I [1/s^2]
    kd: tuple[float, float, float] = (0.01, 0.01, 0.01)  # D on the measured rate [-]
    kff: tuple[float, float, float] = (0.0, 0.0, 0.0)  # feed-forward of the reference [1/s]
    integrator_limit: tuple[float, float, float] = (50.0, 50.0, 50.0)  # |I_int| [rad/s^2]
    derivative_cutoff: float = 30.0  # low-pass of the angular acceleration [Hz] (PX4: 30)


class PidGains(NamedTuple):
    """:class:`PidParams` with the model inertia and the step, as the law reads them."""

    kp: Vec3  # [1/s]
    ki: Vec3  # [1/s^2]
    kd: Vec3  # [-]
    kff: Vec3  # [1/s]
    integrator_limit: Vec3  # [rad/s^2]
    derivative_alpha: float  # 1 - exp(-2 pi f_c dt): the low-pass step [-]
    model_inertia: Vec3  # I_M diagonal [kg m^2]
    dt: float  # [s]


def _vec(t: tuple[float, ...]) -> Vec3:
    return (float(t[0]), float(t[1]), float(t[2]))


def pid_gains(p: PidParams, model_inertia: Array, dt: float) -> PidGains:
    return PidGains(
        kp=_vec(p.kp), ki=_vec(p.ki), kd=_vec(p.kd), kff=_vec(p.kff),
        integrator_limit=_vec(p.integrator_limit),
        derivative_alpha=1.0 - math.exp(-2.0 * math.pi * p.derivative_cutoff * dt),
        model_inertia=_vec(tuple(model_inertia)), dt=float(dt),
    )


class PidVehicle(NamedTuple):
    """What the PID rate controller remembers of one vehicle (3-vectors)."""

    integral: Vec3  # I_int [rad/s^2]
    accel: Vec3  # filtered angular acceleration w_dot_f [rad/s^2]
    rate_prev: Vec3  # the measured rate of the last step [rad/s]
    tau: Vec3  # torque asked for at the last step [N m]


class PidState(NamedTuple):
    """:class:`PidVehicle` of a swarm: row v of each (N, 3) array is vehicle v's."""

    integral: Array
    accel: Array
    rate_prev: Array
    tau: Array


def pid_initial_state(rates: Array) -> PidState:
    z = np.zeros_like(rates, dtype=float)
    return PidState(z.copy(), z.copy(), np.array(rates, dtype=float), z.copy())


@njit(cache=True, inline="always")
def _axis(g, s, a, rates, rate_ref, applied, has_applied):
    """Axis ``a``: (torque [N m], new integral, new filtered acceleration)."""
    w, r = rates[a], rate_ref[a]
    raw = (w - s.rate_prev[a]) / g.dt if has_applied else 0.0
    acc = s.accel[a] + g.derivative_alpha * (raw - s.accel[a])
    e = r - w
    out = g.kp[a] * e + s.integral[a] - g.kd[a] * acc + g.kff[a] * r
    if has_applied and applied[a] < s.tau[a] - 1e-12:  # asked for more than was produced
        e = min(e, 0.0)
    elif has_applied and applied[a] > s.tau[a] + 1e-12:  # asked for less than was produced
        e = max(e, 0.0)
    fac = e / I_FACTOR_RATE
    integ = s.integral[a] + max(0.0, 1.0 - fac * fac) * g.ki[a] * e * g.dt
    lim = g.integrator_limit[a]
    return g.model_inertia[a] * out, min(max(integ, -lim), lim), acc


@njit(cache=True, inline="always")
def pid_update(g, s, rates, rate_ref, applied, has_applied):
    """One PID rate-control step -> (new PidVehicle, torque to ask for [N m]).

    ``rates`` measured body rates, ``rate_ref`` their reference [rad/s]; ``applied`` the
    torque the rotors produced at the last step [N m] (its shortfall drives the anti-windup;
    used when ``has_applied``). All vectors are Vec3.
    """
    t0, i0, a0 = _axis(g, s, 0, rates, rate_ref, applied, has_applied)
    t1, i1, a1 = _axis(g, s, 1, rates, rate_ref, applied, has_applied)
    t2, i2, a2 = _axis(g, s, 2, rates, rate_ref, applied, has_applied)
    tau = (t0, t1, t2)
    return PidVehicle((i0, i1, i2), (a0, a1, a2), rates, tau), tau


class PidLaw:
    """The PID rate controller as a ``control.contracts.RateLaw``."""

    Params = PidParams

    @staticmethod
    def gains(params: PidParams, vehicle: QuadrotorParams, dt: float) -> PidGains:
        return pid_gains(params, vehicle.inertia, dt)

    @staticmethod
    def initial(gains: PidGains, rates: Vec3) -> PidVehicle:
        z = (0.0, 0.0, 0.0)
        return PidVehicle(z, z, rates, z)

    update = staticmethod(pid_update)
