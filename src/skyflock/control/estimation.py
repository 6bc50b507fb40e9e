"""State estimation from the sensors (``dynamics.sensors``): what the controllers fly on.

Two filters per vehicle, both advanced at the physics rate on the held IMU samples and
corrected at each sample of the position source:

* **Position and velocity**: per world axis the linear model p' = v, v' = a with the input
  a = J1(eta2_hat) f_m - g e3 (the accelerometer's specific force turned into the world frame
  by the estimated attitude), corrected by the source's position (mocap) or position and
  velocity (gnss) with the **steady-state Kalman gain**: the solution of the discrete
  algebraic Riccati equation (``scipy.linalg.solve_discrete_are``) of the model sampled at
  the source's rate, its process noise the accelerometer's white noise held over each IMU
  sample (exact for that hold), its measurement noise the source's. A steady-state gain
  is the Kalman filter after its start transient; the filter starts at the true state.
  The accelerometer bias is not estimated: a bias b shifts the estimate by a steady
  offset (docs/realism.md).
* **Attitude**: the gyro (minus its estimated bias) integrated through the Euler kinematics
  eta2' = W(eta2) (omega_m - b_hat), corrected at each source sample towards the measured
  attitude (mocap: all three angles; gnss: the compass yaw) by a complementary filter with
  time constant tau: eta2_hat += (1 - e^(-T/tau)) e, b_hat -= (T / (4 tau^2)) W^-1 e, e the
  angle error (a critically damped second-order error loop, poles at -1/(2 tau)). With
  gnss, roll and pitch are the gyro's integral alone (no gravity reference: a quadrotor's
  accelerometer reads its thrust, not the vertical); their error grows with the gyro's
  bias and noise.

The rate loop flies on omega_m - b_hat, the attitude and position loops on the estimate.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ..dynamics.sensors import SensorParams
from ..jit import njit
from .cascade import wrap_angle

Array = NDArray[np.float64]


class EstimatorGains(NamedTuple):
    """The filters' constant gains (:func:`estimator_gains`)."""

    dt: float  # physics step [s]
    gnss: bool  # the source reads velocity and yaw
    kpp: float  # position innovation -> position [-]
    kvp: float  # position innovation -> velocity [1/s]
    kpv: float  # velocity innovation -> position [s] (gnss)
    kvv: float  # velocity innovation -> velocity [-] (gnss)
    att_gain: float  # 1 - e^(-T/tau) [-]
    bias_gain: float  # T / (4 tau^2) [1/s]
    gravity: float  # [m/s^2]


def translational_model(p: SensorParams) -> tuple[Array, Array, Array, Array]:
    """(Phi, Q, H, R) of one axis sampled at the source's rate: Phi (2, 2), Q (2, 2) the
    accelerometer noise held over each of the IMU samples in a source period, H (m, 2), R
    (m, m) (m = 1 for mocap, 2 for gnss)."""
    r = p.resolved()
    ti = 1.0 / r.imu_rate
    m = max(1, round(r.imu_rate / r.source_rate))
    phi_i = np.array([[1.0, ti], [0.0, 1.0]])
    g = np.array([[0.5 * ti * ti], [ti]])
    var = r.accel_noise ** 2 * r.imu_rate  # per IMU sample [m^2/s^4]
    q, f = np.zeros((2, 2)), np.eye(2)
    for _ in range(m):
        q += f @ g @ g.T @ f.T * var
        f = phi_i @ f
    if r.source == "gnss":
        return f, q, np.eye(2), np.diag([r.position_noise ** 2, r.velocity_noise ** 2])
    return f, q, np.array([[1.0, 0.0]]), np.array([[r.position_noise ** 2]])


def steady_state(p: SensorParams) -> tuple[Array, Array]:
    """(K (2, m), P+ (2, 2)): the steady-state Kalman gain of one axis and the covariance
    of the (position, velocity) estimate just after a source sample."""
    phi, q, h, r = translational_model(p)
    prior = scipy.linalg.solve_discrete_are(phi.T, h.T, q, r)
    k = prior @ h.T @ np.linalg.inv(h @ prior @ h.T + r)
    return k, (np.eye(2) - k @ h) @ prior


def estimator_gains(p: SensorParams, physics_rate: float, gravity: float) -> EstimatorGains:
    r = p.resolved()
    t = 1.0 / r.source_rate
    tau = r.attitude_time_constant
    k = steady_state(r)[0] if r.enabled else np.zeros((2, 2))
    gnss = r.source == "gnss"
    return EstimatorGains(
        dt=1.0 / physics_rate, gnss=gnss, kpp=float(k[0, 0]), kvp=float(k[1, 0]),
        kpv=float(k[0, 1]) if gnss else 0.0, kvv=float(k[1, 1]) if gnss else 0.0,
        att_gain=-math.expm1(-t / tau), bias_gain=t / (4.0 * tau * tau), gravity=gravity)


@njit(cache=True, inline="always")
def estimate_predict(g, est, bias_hat, imu, v):
    """Advance vehicle v's estimate ``est[v]`` (12,) by one physics step on its held IMU
    sample ``imu[v]`` (gyro, accelerometer) and its gyro bias estimate ``bias_hat[v]``."""
    e, b, s = est[v], bias_hat[v], imu[v]
    wp, wq, wr = s[0] - b[0], s[1] - b[1], s[2] - b[2]
    cf, sf = math.cos(e[6]), math.sin(e[6])
    ct, st = math.cos(e[7]), math.sin(e[7])
    cp, sp = math.cos(e[8]), math.sin(e[8])
    f0, f1, f2 = s[3], s[4], s[5]  # J1(eta2_hat) f: the specific force in the world frame
    ax = cp * ct * f0 + (cp * st * sf - sp * cf) * f1 + (sp * sf + cp * cf * st) * f2
    ay = sp * ct * f0 + (sp * st * sf + cp * cf) * f1 + (-cp * sf + sp * cf * st) * f2
    az = -st * f0 + ct * sf * f1 + cf * ct * f2 - g.gravity
    dt = g.dt
    e[0] += (e[3] + 0.5 * ax * dt) * dt
    e[1] += (e[4] + 0.5 * ay * dt) * dt
    e[2] += (e[5] + 0.5 * az * dt) * dt
    e[3] += ax * dt
    e[4] += ay * dt
    e[5] += az * dt
    tt = st / ct
    d6 = wp + sf * tt * wq + cf * tt * wr
    d7 = cf * wq - sf * wr
    d8 = (sf * wq + cf * wr) / ct
    e[6] += d6 * dt
    e[7] += d7 * dt
    e[8] = wrap_angle(e[8] + d8 * dt)
    e[9], e[10], e[11] = wp, wq, wr


@njit(cache=True, inline="always")
def estimate_correct(g, est, bias_hat, v, pos, vel, att):
    """Correct vehicle v's estimate with a source sample: ``pos`` [m], ``vel`` [m/s] (gnss),
    ``att`` [rad] Euler angles (mocap) or (0, 0, yaw) (gnss)."""
    e, b = est[v], bias_hat[v]
    for a in range(3):
        ip = pos[a] - e[a]
        iv = vel[a] - e[3 + a] if g.gnss else 0.0
        e[a] += g.kpp * ip + g.kpv * iv
        e[3 + a] += g.kvp * ip + g.kvv * iv
    e0 = 0.0 if g.gnss else wrap_angle(att[0] - e[6])
    e1 = 0.0 if g.gnss else wrap_angle(att[1] - e[7])
    e2 = wrap_angle(att[2] - e[8])
    cf, sf = math.cos(e[6]), math.sin(e[6])
    ct, st = math.cos(e[7]), math.sin(e[7])
    k = g.bias_gain  # the error as body rates: W(eta2)^-1 e
    if not g.gnss:
        b[0] -= k * (e0 - st * e2)
        b[1] -= k * (cf * e1 + sf * ct * e2)
    b[2] -= k * (-sf * e1 + cf * ct * e2)  # gnss: the yaw alone tells only this axis' bias
    e[6] += g.att_gain * e0
    e[7] += g.att_gain * e1
    e[8] = wrap_angle(e[8] + g.att_gain * e2)
