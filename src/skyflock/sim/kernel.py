"""Compiled fast path of :class:`~skyflock.sim.stepper.InnerLoop` (Numba).

``inner_steps`` runs n physics steps for N vehicles: attitude loop, rate
controller (L1 or baseline), allocation, saturation, RK4, exactly the
operations of the readable NumPy reference (``InnerLoop._run_reference``),
vehicle by vehicle in compiled loops. NumPy's per-call overhead dominates
small swarms (a step of one vehicle is ~100 tiny array operations); here a
vehicle-step is a few hundred floating-point operations. The test suite
checks the two paths agree to 1e-9.
"""

from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - the reference path still works
    HAVE_NUMBA = False

    def njit(*a, **k):  # type: ignore[no-redef]
        def wrap(f):
            return f
        return wrap(a[0]) if a and callable(a[0]) else wrap


@njit(cache=True, fastmath=False)
def _deriv(x, out, thrust, tq0, tq1, tq2, om_sum, mass, g, kt, kr, ir, ix, iy, iz):
    vx, vy, vz = x[3], x[4], x[5]
    cf, sf = math.cos(x[6]), math.sin(x[6])
    ct, st = math.cos(x[7]), math.sin(x[7])
    cp, sp = math.cos(x[8]), math.sin(x[8])
    p, q, r = x[9], x[10], x[11]
    out[0] = vx
    out[1] = vy
    out[2] = vz
    a = thrust / mass
    k = kt / mass
    out[3] = (sp * sf + cp * cf * st) * a - k * vx
    out[4] = (-cp * sf + sp * cf * st) * a - k * vy
    out[5] = cf * ct * a - k * vz - g
    tt = st / ct
    out[6] = p + sf * tt * q + cf * tt * r
    out[7] = cf * q - sf * r
    out[8] = (sf * q + cf * r) / ct
    gr = ir * om_sum
    out[9] = (-(iz - iy) * q * r - gr * q - kr * p + tq0) / ix
    out[10] = (-(ix - iz) * r * p + gr * p - kr * q + tq1) / iy
    out[11] = (-(iy - ix) * p * q - kr * r + tq2) / iz


@njit(cache=True)
def _project(th, y, tmax, eps, out):
    sq = th[0] * th[0] + th[1] * th[1] + th[2] * th[2]
    f = ((eps + 1.0) * sq - tmax * tmax) / (eps * tmax * tmax)
    c = 2.0 * (eps + 1.0) / (eps * tmax * tmax)
    gy = c * (th[0] * y[0] + th[1] * y[1] + th[2] * y[2])
    if f > 0.0 and gy > 0.0:
        gg = c * c * sq
        scale = gy * f / gg if gg > 0.0 else 0.0
        for i in range(3):
            out[i] = y[i] - c * th[i] * scale
    else:
        for i in range(3):
            out[i] = y[i]


@njit(cache=True)
def _clip_ball(th, tmax):
    nrm = math.sqrt(th[0] * th[0] + th[1] * th[1] + th[2] * th[2])
    if nrm > tmax:
        fct = tmax / nrm
        for i in range(3):
            th[i] *= fct


@njit(cache=True)
def _sqrt_ctl(e, gain, accel):
    linear = accel / (gain * gain)
    mag = abs(e)
    if mag > linear:
        s = 1.0 if e > 0 else (-1.0 if e < 0 else 0.0)
        return s * math.sqrt(2.0 * accel * max(mag - 0.5 * linear, 0.0))
    return gain * e


@njit(cache=True)
def inner_steps(
    state, x_hat, theta, sig_hat, u_f, tau_prev, applied, has_applied,
    thrust_cmd, euler_des, inertia, disturbance, prm, mats, mixer, mixer_inv,
    n_steps, advance_last, l1, first_xt, first_theta, first_sigma_hat, first_sigma,
    sigma_prev, has_sigma_prev, last_xt,
):
    """Advance N vehicles by n_steps; returns (pe_max, sigma_max, sigma_rate_max).

    ``prm`` packs the scalars (see ``InnerLoop._kernel_params``), ``mats`` the
    L1 matrices [A_m, P, k_g, phi, gam] (5, 3, 3). Arrays are updated in place.
    """
    (dt, mass, g, kt, kr, ir, kthr, l_arm, ctorq, fmin, fmax, att_gain, yaw_gain, max_rate,
     max_acc, gamma, tb, sb, eps, w0, w1, w2, d0, d1, d2, a_base) = (
        prm[0], prm[1], prm[2], prm[3], prm[4], prm[5], prm[6], prm[7], prm[8], prm[9],
        prm[10], prm[11], prm[12], prm[13], prm[14], prm[15], prm[16], prm[17], prm[18],
        prm[19], prm[20], prm[21], prm[22], prm[23], prm[24], prm[25])
    am, pm, kg, phi, gam = mats[0], mats[1], mats[2], mats[3], mats[4]
    omega = np.array([w0, w1, w2])
    decay = np.array([d0, d1, d2])
    model_i = np.array([1.0 / w0, 1.0 / w1, 1.0 / w2])
    n = state.shape[0]
    pe_max = 0.0
    sig_max = 0.0
    sig_rate_max = 0.0
    rr = np.empty(3)
    xt = np.empty(3)
    px = np.empty(3)
    y = np.empty(3)
    pr = np.empty(3)
    mu = np.empty(3)
    tau = np.empty(3)
    f = np.empty(4)
    w = np.empty(4)
    k1 = np.empty(12)
    k2 = np.empty(12)
    k3 = np.empty(12)
    k4 = np.empty(12)
    tmp = np.empty(12)
    for step in range(n_steps):
        for v in range(n):
            x = state[v]
            ix, iy, iz = inertia[v, 0], inertia[v, 1], inertia[v, 2]
            # attitude loop -> rate reference
            phi_e, th_e = x[6], x[7]
            e0 = (euler_des[v, 0] - x[6] + math.pi) % (2.0 * math.pi) - math.pi
            e1 = (euler_des[v, 1] - x[7] + math.pi) % (2.0 * math.pi) - math.pi
            e2 = (euler_des[v, 2] - x[8] + math.pi) % (2.0 * math.pi) - math.pi
            dphi = _sqrt_ctl(e0, att_gain, max_acc)
            dth = _sqrt_ctl(e1, att_gain, max_acc)
            dpsi = _sqrt_ctl(e2, yaw_gain, max_acc)
            cf, sf = math.cos(phi_e), math.sin(phi_e)
            ct, st = math.cos(th_e), math.sin(th_e)
            rr[0] = dphi - st * dpsi
            rr[1] = cf * dth + sf * ct * dpsi
            rr[2] = -sf * dth + cf * ct * dpsi
            for i in range(3):
                rr[i] = min(max(rr[i], -max_rate), max_rate)
            rates = x[9:12]
            if l1:
                if has_applied:
                    for i in range(3):
                        sh = omega[i] * (applied[v, i] - tau_prev[v, i])
                        y[i] = sh
                    for i in range(3):
                        x_hat[v, i] += gam[i, 0] * y[0] + gam[i, 1] * y[1] + gam[i, 2] * y[2]
                    for i in range(3):
                        u_f[v, i] += applied[v, i] - tau_prev[v, i]
                xn = 0.0
                for i in range(3):
                    xt[i] = x_hat[v, i] - rates[i]
                    xn = max(xn, abs(rates[i]))
                for i in range(3):
                    px[i] = xt[0] * pm[0, i] + xt[1] * pm[1, i] + xt[2] * pm[2, i]
                if step == 0:
                    for i in range(3):
                        first_xt[v, i] = xt[i]
                        first_theta[v, i] = theta[v, i]
                        first_sigma_hat[v, i] = sig_hat[v, i]
                pe_max = max(pe_max, abs(xt[0]), abs(xt[1]), abs(xt[2]))
                for i in range(3):
                    last_xt[v, i] = xt[i]
                gdt = gamma * dt
                for i in range(3):
                    y[i] = -xn * px[i]
                _project(theta[v], y, tb, eps, pr)
                for i in range(3):
                    theta[v, i] += gdt * pr[i]
                _clip_ball(theta[v], tb)
                for i in range(3):
                    y[i] = -px[i]
                _project(sig_hat[v], y, sb, eps, pr)
                for i in range(3):
                    sig_hat[v, i] += gdt * pr[i]
                _clip_ball(sig_hat[v], sb)
                for i in range(3):
                    mu[i] = theta[v, i] * xn + sig_hat[v, i]
                for i in range(3):
                    kgr = rr[0] * kg[i, 0] + rr[1] * kg[i, 1] + rr[2] * kg[i, 2]
                    target = -(mu[i] - kgr) / omega[i]
                    u_f[v, i] = decay[i] * u_f[v, i] + (1.0 - decay[i]) * target
                for i in range(3):
                    y[i] = omega[i] * u_f[v, i] + mu[i]
                for i in range(3):
                    tmp[i] = (x_hat[v, 0] * phi[i, 0] + x_hat[v, 1] * phi[i, 1] + x_hat[v, 2] * phi[i, 2]
                              + y[0] * gam[i, 0] + y[1] * gam[i, 1] + y[2] * gam[i, 2])
                for i in range(3):
                    x_hat[v, i] = tmp[i]
                for i in range(3):
                    amx = rates[0] * am[i, 0] + rates[1] * am[i, 1] + rates[2] * am[i, 2]
                    tau[i] = amx / omega[i] + u_f[v, i]
            else:
                if step == 0:
                    for i in range(3):
                        first_xt[v, i] = 0.0
                        first_theta[v, i] = 0.0
                        first_sigma_hat[v, i] = 0.0
                ixr0, ixr1, ixr2 = model_i[0] * rates[0], model_i[1] * rates[1], model_i[2] * rates[2]
                cr0 = rates[1] * ixr2 - rates[2] * ixr1
                cr1 = rates[2] * ixr0 - rates[0] * ixr2
                cr2 = rates[0] * ixr1 - rates[1] * ixr0
                tau[0] = model_i[0] * (a_base * (rr[0] - rates[0])) + cr0 + kr * rates[0]
                tau[1] = model_i[1] * (a_base * (rr[1] - rates[1])) + cr1 + kr * rates[1]
                tau[2] = model_i[2] * (a_base * (rr[2] - rates[2])) + cr2 + kr * rates[2]
            for i in range(3):
                tau_prev[v, i] = tau[i]
            # allocation (exact inverse of eq. 7 when feasible, else priorities)
            thr = thrust_cmd[v]
            feasible = True
            for i in range(4):
                f[i] = (mixer_inv[i, 0] * tau[0] + mixer_inv[i, 1] * tau[1]
                        + mixer_inv[i, 2] * tau[2] + mixer_inv[i, 3] * thr)
                if f[i] < fmin or f[i] > fmax:
                    feasible = False
            if not feasible:
                span = fmax - fmin
                dp = tau[0] / (2.0 * l_arm)
                dq = tau[1] / (2.0 * l_arm)
                need = 2.0 * max(abs(dp), abs(dq))
                if need > span:
                    sc = span / max(need, span)
                    dp *= sc
                    dq *= sc
                m = max(abs(dp), abs(dq))
                b = min(max(thr / 4.0, fmin + m), fmax - m)
                y_req = tau[2] / (4.0 * ctorq)
                y_hi = min(fmax - b - abs(dq), b - abs(dp) - fmin)
                y_lo = -min(b - abs(dq) - fmin, fmax - b - abs(dp))
                yy = min(max(y_req, y_lo), max(y_hi, y_lo))
                f[0] = b + dq + yy
                f[1] = b + dp - yy
                f[2] = b - dq + yy
                f[3] = b - dp - yy
            om = 0.0
            for i in range(4):
                f[i] = min(max(f[i], fmin), fmax)
                sp_i = math.sqrt(max(f[i], 0.0) / kthr)
                om += sp_i if i % 2 == 0 else -sp_i
            for i in range(4):
                w[i] = mixer[i, 0] * f[0] + mixer[i, 1] * f[1] + mixer[i, 2] * f[2] + mixer[i, 3] * f[3]
            for i in range(3):
                applied[v, i] = w[i]
            t0, t1, t2, thrust = w[0] + disturbance[0], w[1] + disturbance[1], w[2] + disturbance[2], w[3]
            # sigma(t) = x_dot - omega tau (theta = 0), for the bound's assumptions and V
            _deriv(x, k1, thrust, t0, t1, t2, om, mass, g, kt, kr, ir, ix, iy, iz)
            sn = 0.0
            dn = 0.0
            for i in range(3):
                sg = k1[9 + i] - omega[i] * applied[v, i]
                sn += sg * sg
                if has_sigma_prev or step > 0:
                    dd = (sg - sigma_prev[v, i]) / dt
                    dn += dd * dd
                sigma_prev[v, i] = sg
                if step == 0:
                    first_sigma[v, i] = sg
            sig_max = max(sig_max, math.sqrt(sn))
            if has_sigma_prev or step > 0:
                sig_rate_max = max(sig_rate_max, math.sqrt(dn))
            if step == n_steps - 1 and not advance_last:
                continue
            # RK4 with held inputs
            for i in range(12):
                tmp[i] = x[i] + 0.5 * dt * k1[i]
            _deriv(tmp, k2, thrust, t0, t1, t2, om, mass, g, kt, kr, ir, ix, iy, iz)
            for i in range(12):
                tmp[i] = x[i] + 0.5 * dt * k2[i]
            _deriv(tmp, k3, thrust, t0, t1, t2, om, mass, g, kt, kr, ir, ix, iy, iz)
            for i in range(12):
                tmp[i] = x[i] + dt * k3[i]
            _deriv(tmp, k4, thrust, t0, t1, t2, om, mass, g, kt, kr, ir, ix, iy, iz)
            for i in range(12):
                x[i] = x[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        has_applied = True
    return pe_max, sig_max, sig_rate_max
