"""Compiled outer loop (Numba): one comm tick of the swarm, vehicle by vehicle.

The same operations, in the same order, as the readable NumPy reference that
``engine.simulate(..., fast=False)`` runs: the follower guard
(``stepper.FollowerGuard.update``), the leader's PD tracking
(``stepper.leader_acceleration``), the formation law of eq. (27)
(``stepper.follower_acceleration`` over ``formation.formation_acceleration``),
thrust and desired attitude (``control.cascade.thrust_and_attitude``) and the
quantities a record holds (``metrics.geometry.radius_errors``, ``V`` of
eq. (14)). The tests check the two paths give the same states to 1e-9.

Scalars travel in one float array whose layout :func:`outer_params` defines
(``O_*`` indices), so the kernels keep short signatures.
"""

from __future__ import annotations

import math

import numpy as np

from ..scenarios.model import Scenario
from .kernel import njit
from .modes import Mode

(O_KP, O_KD, O_MASS, O_G, O_KT, O_TAN_TILT, O_RADIUS, O_SPACING, O_KC, O_KA, O_DAMP,
 O_RELATIVE, O_KDIM, O_HORIZONTAL, O_ALT_OFFSET, O_TIMEOUT, O_LAND, O_LAND_SPEED, O_FAILSAFE_MODE,
 O_DT_OUTER, O_GAMMA, O_SILENT_START, O_SILENT_END, O_COUNT) = range(24)
FORMATION = int(Mode.FORMATION)


def outer_params(s: Scenario, adaptation_rate: float) -> np.ndarray:
    """The scalars of the outer loop, laid out by the ``O_*`` indices."""
    q, c, f, fs = s.vehicle, s.control, s.formation, s.failsafe
    silent = s.faults.leader_silent or (math.inf, math.inf)
    prm = np.zeros(O_COUNT)
    prm[O_KP], prm[O_KD] = c.kp, c.kd
    prm[O_MASS], prm[O_G], prm[O_KT] = q.mass, q.gravity, q.drag_translational
    prm[O_TAN_TILT] = math.tan(math.radians(c.max_tilt_deg))
    prm[O_RADIUS], prm[O_SPACING] = f.radius, f.spacing
    prm[O_KC], prm[O_KA], prm[O_DAMP] = f.center_gain, f.repulsion_gain, f.damping
    prm[O_RELATIVE] = 1.0 if f.damping_mode == "relative" else 0.0
    prm[O_HORIZONTAL] = 1.0 if f.plane == "horizontal" else 0.0
    prm[O_KDIM] = 2.0 if f.plane == "horizontal" else 3.0
    prm[O_ALT_OFFSET] = f.altitude_offset
    prm[O_TIMEOUT], prm[O_LAND_SPEED] = fs.timeout, fs.land_speed
    prm[O_LAND] = 1.0 if fs.action == "land" else 0.0
    prm[O_FAILSAFE_MODE] = float(Mode.LAND if fs.action == "land" else Mode.HOLD)
    prm[O_DT_OUTER] = 1.0 / c.outer_rate
    prm[O_GAMMA] = adaptation_rate
    prm[O_SILENT_START], prm[O_SILENT_END] = silent[0], silent[1]
    return prm


@njit(cache=True)
def _nan_to_num(x):
    if math.isnan(x):
        return 0.0
    if math.isinf(x):
        return 1.7976931348623157e308 if x > 0 else -1.7976931348623157e308
    return x


@njit(cache=True)
def guard_update(prm, fpos, age, lost, hold, modes, failsafe_time):
    """FollowerGuard.update: formation while the leader's data is fresh, else hold/land."""
    dt = prm[O_DT_OUTER]
    count = 0
    for i in range(fpos.shape[0]):
        now_lost = not (math.isfinite(age[i]) and age[i] <= prm[O_TIMEOUT])
        if now_lost and not lost[i]:
            for a in range(3):
                hold[i, a] = fpos[i, a]
        lost[i] = now_lost
        if now_lost:
            count += 1
    failsafe_time[0] += float(count) * dt
    for i in range(fpos.shape[0]):
        if lost[i] and prm[O_LAND] > 0.0:
            hold[i, 2] = max(hold[i, 2] - prm[O_LAND_SPEED] * dt, 0.0)
        modes[i + 1] = int(prm[O_FAILSAFE_MODE]) if lost[i] else FORMATION


@njit(cache=True)
def leader_law(prm, state, ref, a_des):
    """Leader PD tracking with feed-forward; ref = (p, v, a) as 9 numbers."""
    for a in range(3):
        a_des[0, a] = (prm[O_KP] * (ref[a] - state[0, a]) + prm[O_KD] * (ref[3 + a] - state[0, 3 + a])
                       + ref[6 + a])


@njit(cache=True)
def follower_law(prm, state, lp_in, lv_in, la_in, rep, lost, hold, a_des):
    """Eq. (27) for followers in formation (``rep``: the summed repulsion), PD to the held
    point for those in failsafe; writes rows 1.. of ``a_des``."""
    kdim = int(prm[O_KDIM])
    kp, kd = prm[O_KP], prm[O_KD]
    lp = np.empty(3)
    lv = np.empty(3)
    la = np.empty(3)
    diff = np.empty(3)
    for i in range(rep.shape[0]):
        x = state[i + 1]
        for a in range(3):
            lp[a] = x[a] if lost[i] else lp_in[i, a]
            lv[a] = _nan_to_num(lv_in[i, a])
            la[a] = _nan_to_num(la_in[i, a])
        u = a_des[i + 1]
        d2 = 0.0
        for a in range(kdim):
            diff[a] = x[a] - lp[a]
            d2 += diff[a] * diff[a]
        d = math.sqrt(d2)
        coef = -prm[O_KC] * (d - prm[O_RADIUS]) / d if d > 1e-9 else 0.0
        for a in range(3):
            u[a] = 0.0
        for a in range(kdim):
            u[a] = diff[a] * coef
            u[a] += rep[i, a]
            if prm[O_RELATIVE] > 0.0:
                u[a] += -prm[O_DAMP] * (x[3 + a] - lv[a]) + la[a]
            else:
                u[a] += -prm[O_DAMP] * x[3 + a]
        if prm[O_HORIZONTAL] > 0.0:
            z_ref = lp[2] + prm[O_ALT_OFFSET]
            u[2] = kp * (z_ref - x[2]) + kd * (lv[2] - x[5])
        if lost[i]:
            tv_z = 0.0
            if prm[O_LAND] > 0.0 and hold[i, 2] > 0.0:
                tv_z = -prm[O_LAND_SPEED]
            for a in range(3):
                tv = tv_z if a == 2 else 0.0
                u[a] = kp * (hold[i, a] - x[a]) + kd * (tv - x[3 + a]) + 0.0


@njit(cache=True)
def thrust_attitude(prm, state, a_des, yaw, thrust, euler_des):
    """Collective thrust and desired Euler angles for each vehicle's desired acceleration."""
    m, g, kt = prm[O_MASS], prm[O_G], prm[O_KT]
    f = np.empty(3)
    for v in range(state.shape[0]):
        x = state[v]
        for a in range(3):
            f[a] = m * a_des[v, a] + kt * x[3 + a]
        f[2] += m * g
        f[2] = max(f[2], 0.05 * m * g)
        horiz = math.hypot(f[0], f[1])
        h_max = f[2] * prm[O_TAN_TILT]
        if horiz > h_max:
            scale = h_max / (horiz if horiz > 0.0 else 1.0)
            f[0] *= scale
            f[1] *= scale
        cf, sf = math.cos(x[6]), math.sin(x[6])
        ct, st = math.cos(x[7]), math.sin(x[7])
        cp, sp = math.cos(x[8]), math.sin(x[8])
        zb0 = sp * sf + cp * cf * st
        zb1 = -cp * sf + sp * cf * st
        zb2 = cf * ct
        thrust[v] = max(f[0] * zb0 + f[1] * zb1 + f[2] * zb2, 0.0)
        nrm = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        fn0, fn1, fn2 = f[0] / nrm, f[1] / nrm, f[2] / nrm
        c, s = math.cos(yaw[v]), math.sin(yaw[v])
        a1 = c * fn0 + s * fn1
        a2 = s * fn0 - c * fn1
        euler_des[v, 0] = math.asin(min(max(a2, -1.0), 1.0))
        euler_des[v, 1] = math.atan2(a1, fn2)
        euler_des[v, 2] = yaw[v]


@njit(cache=True)
def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def record_before(prm, state, euler_des, rad, att):
    """Radius errors (followers) and attitude tracking errors of a recorded sample."""
    kdim = int(prm[O_KDIM])
    for i in range(rad.shape[0]):
        d2 = 0.0
        for a in range(kdim):
            e = state[i + 1, a] - state[0, a]
            d2 += e * e
        rad[i] = math.sqrt(d2) - prm[O_RADIUS]
    for v in range(state.shape[0]):
        s2 = 0.0
        for a in range(3):
            e = _wrap(euler_des[v, a] - state[v, 6 + a])
            s2 += e * e
        att[v] = math.sqrt(s2)


@njit(cache=True)
def record_after(prm, l1, pmat, first_xt, first_theta, first_sig_hat, first_sigma, pe, lyap):
    """|x~|_inf and V of eq. (14) (theta = 0, the true sigma) at a recorded step."""
    for v in range(first_xt.shape[0]):
        pe[v] = max(abs(first_xt[v, 0]), abs(first_xt[v, 1]), abs(first_xt[v, 2]))
        if not l1:
            lyap[v] = 0.0
            continue
        quad = 0.0
        for i in range(3):
            for j in range(3):
                quad += first_xt[v, i] * pmat[i, j] * first_xt[v, j]
        th = 0.0
        sg = 0.0
        for i in range(3):
            th += first_theta[v, i] * first_theta[v, i]
            e = first_sig_hat[v, i] - first_sigma[v, i]
            sg += e * e
        lyap[v] = quad + (th + sg) / prm[O_GAMMA]
