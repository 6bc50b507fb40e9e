"""Compiled run of many outer ticks (Numba): the whole simulation loop in one call.

``run_ticks`` is ``engine.simulate``'s loop with everything per tick compiled:
at each outer tick the transport step (the ``ideal`` exchange computed here,
or a view handed in by a real transport for one tick), the follower guard,
the leader and follower laws, thrust and attitude, the minimum separation;
between ticks the inner loop (``kernel.inner_steps``) up to the next tick or
record; at each record the decimated sample is written into preallocated
arrays. With the ideal transport one call runs thousands of ticks, so Python
is left only once per chunk (progress, Ctrl-C).

Buffers are grouped in :class:`TickBuffers` (``sim/compiled.py``); the
integer and float counters that survive between calls live in ``ctr`` and
``acc`` (indices ``C_*`` and ``A_*``).
"""

from __future__ import annotations

import math

import numpy as np

from .kernel import inner_steps, njit
from .neighbours import min_distance, repulsion
from .outer_kernel import (
    O_KA,
    O_KDIM,
    O_SILENT_END,
    O_SILENT_START,
    O_SPACING,
    follower_law,
    guard_update,
    leader_law,
    record_after,
    record_before,
    thrust_attitude,
)

C_K, C_REC, C_HAS_APPLIED, C_HAS_SIGMA_PREV, C_HAS_LEADER, C_COUNT = range(6)
A_PE, A_SIGMA, A_SIGMA_RATE, A_MIN_SEP, A_LAST_SEP, A_FAILSAFE, A_COUNT = range(7)
PAUSED, COMPLETED, DIVERGED = 0, 1, 2
POSITION_LIMIT = 1e5  # [m] beyond this a run is declared diverged (as engine.py)


@njit(cache=True)
def _separation(prm, state, fpos, acc, cells, heads, nxt):
    """Smallest follower-follower distance now; the search starts near the last one."""
    for i in range(fpos.shape[0]):
        for a in range(3):
            fpos[i, a] = state[i + 1, a]
    last = acc[A_LAST_SEP]
    h0 = max(1.25 * last, 1e-3 * prm[O_SPACING]) if math.isfinite(last) else prm[O_SPACING]
    sep = min_distance(fpos, int(prm[O_KDIM]), h0, cells, heads, nxt)
    acc[A_LAST_SEP] = sep
    return sep


@njit(cache=True)
def _ideal_view(prm, t, state, a_des, leader, ctr, lp, lv, la, age):
    """The ideal transport: every follower has the leader's newest state (unless silent)."""
    silent = prm[O_SILENT_START] <= t < prm[O_SILENT_END]
    if not silent or ctr[C_HAS_LEADER] == 0:
        leader[0] = t
        for a in range(3):
            leader[1 + a] = state[0, a]
            leader[4 + a] = state[0, 3 + a]
            leader[7 + a] = a_des[0, a]  # what the leader published: its last command
        ctr[C_HAS_LEADER] = 1
    for i in range(age.shape[0]):
        age[i] = t - leader[0]
        for a in range(3):
            lp[i, a] = leader[1 + a]
            lv[i, a] = leader[4 + a]
            la[i, a] = leader[7 + a]


@njit(cache=True)
def run_ticks(
    prm, refs, max_ticks, external, steps, outer_div, rec_div, state, a_des, modes, yaw, thrust,
    euler_des, lost, hold, leader, lp, lv, la, age, rep, fpos, cells, heads, nxt,
    x_hat, theta, sig_hat, u_f, tau_prev, applied, sigma_prev, inertia, disturbance,
    iprm, mats, mixer, mixer_inv, l1, f_xt, f_th, f_sh, f_sg, last_xt,
    ctr, acc, r_t, r_x, r_ref, r_mode, r_rad, r_pe, r_v, r_att, r_sep,
):
    """Run from step ctr[C_K] for at most ``max_ticks`` outer ticks; return the status.

    PAUSED: stopped before the next tick (its view comes from outside, or the
    chunk is full); COMPLETED: the last step was recorded; DIVERGED.
    ``external``: lp/lv/la/age/rep hold a transport's view for the first tick.
    """
    dt = iprm[0]
    nf = state.shape[0] - 1
    kdim = int(prm[O_KDIM])
    ticks = 0
    ref_pos = np.empty(3)
    for a in range(3):
        ref_pos[a] = refs[0, a]
    sep = math.inf
    while True:
        k = ctr[C_K]
        t = k * dt
        if k % outer_div == 0:
            if ticks == max_ticks:
                return PAUSED
            for a in range(3):
                ref_pos[a] = refs[ticks, a]
            if not external or ticks > 0:
                _ideal_view(prm, t, state, a_des, leader, ctr, lp, lv, la, age)
                for i in range(nf):
                    for a in range(3):
                        fpos[i, a] = state[i + 1, a]
                repulsion(fpos, kdim, prm[O_SPACING], prm[O_KA], rep, cells, heads, nxt)
            leader_law(prm, state, refs[ticks], a_des)
            for i in range(nf):
                for a in range(3):
                    fpos[i, a] = state[i + 1, a]
            guard_update(prm, fpos, age, lost, hold, modes, acc[A_FAILSAFE:A_FAILSAFE + 1])
            follower_law(prm, state, lp, lv, la, rep, lost, hold, a_des)
            thrust_attitude(prm, state, a_des, yaw, thrust, euler_des)
            ticks += 1
            if nf > 1:
                sep = _separation(prm, state, fpos, acc, cells, heads, nxt)
                acc[A_MIN_SEP] = min(acc[A_MIN_SEP], sep)
        last = k == steps
        nxt_k = min((k // outer_div + 1) * outer_div, (k // rec_div + 1) * rec_div, steps)
        record = k % rec_div == 0
        n = ctr[C_REC]
        if record:
            r_t[n] = t
            r_x[n] = state
            r_ref[n] = ref_pos
            r_mode[n] = modes
            record_before(prm, state, euler_des, r_rad[n], r_att[n])
            if nf > 1 and k % outer_div != 0:
                sep = _separation(prm, state, fpos, acc, cells, heads, nxt)
            r_sep[n] = sep if nf > 1 else math.inf
        pe, smax, srate = inner_steps(
            state, x_hat, theta, sig_hat, u_f, tau_prev, applied, ctr[C_HAS_APPLIED] != 0,
            thrust, euler_des, inertia, disturbance, iprm, mats, mixer, mixer_inv,
            1 if last else nxt_k - k, not last, l1, f_xt, f_th, f_sh, f_sg, sigma_prev,
            ctr[C_HAS_SIGMA_PREV] != 0, last_xt,
        )
        ctr[C_HAS_APPLIED] = 1
        ctr[C_HAS_SIGMA_PREV] = 1
        acc[A_PE] = max(acc[A_PE], pe)
        acc[A_SIGMA] = max(acc[A_SIGMA], smax)
        acc[A_SIGMA_RATE] = max(acc[A_SIGMA_RATE], srate)
        if record:
            record_after(prm, l1, mats[1], f_xt, f_th, f_sh, f_sg, r_pe[n], r_v[n])
            ctr[C_REC] = n + 1
        if last:
            return COMPLETED
        ctr[C_K] = nxt_k
        for v in range(state.shape[0]):
            for a in range(12):
                if not math.isfinite(state[v, a]):
                    return DIVERGED
            for a in range(3):
                if abs(state[v, a]) > POSITION_LIMIT:
                    return DIVERGED
