"""Separation safety filter: control barrier functions on any formation law's command.

``formation.safety = "cbf"`` changes each follower's desired acceleration u_nom (the ring's,
the wedge's or a user law's eq. 27) into the closest acceleration that keeps every pair at
the protected distance d_s = ``safety_fraction`` L (docs/safety.md: the argument, its
assumptions and the parameters). Per follower i and control tick, the quadratic programme

    min |u - u_nom|^2   subject to   n_k . u >= b_k   (one row per pair within range)
                                     lo_a <= u_a <= hi_a   (the acceleration bound)

with, for a pair (i, o) at dp = p_i - p_o, dv = v_i - v_o (in the formation plane), d =
|dp|, n = dp / d, one of two barriers (``safety_barrier``):

- ``"braking"`` (the default): h_b = phi(d - d_s) + n . dv, phi(g) = sqrt(2 a_b g) (linear
  below ``BRAKING_KNEE``): the pair closes no faster than it could stop within its gap at
  a relative braking a_b; h_b' >= -gamma h_b is
  n . (u_i - u_o) >= C = -phi' n.dv - (|dv|^2 - (n.dv)^2) / d - gamma h_b;
- ``"distance"``: h = |dp|^2 - d_s^2 of relative degree 2 and its high-order (exponential)
  condition psi_2 = h'' + (alpha_1 + alpha_2) h' + alpha_1 alpha_2 h >= 0, i.e.
  dp . (u_i - u_o) >= C = -|dv|^2 - (alpha_1 + alpha_2) dp . dv - alpha_1 alpha_2 h / 2.

Two followers each take half: C / 2 (the other's row, written from its side, is the other
half). The leader does not filter: the follower takes the whole row, with the leader's
published acceleration a_L for u_o. Rows are divided by |dp| where needed (unit normals:
multipliers and residuals are accelerations). The bound on axis a is
[min(-a_max, u_nom,a), max(a_max, u_nom,a)]: the filter never asks for more than a_max, nor
takes authority the law already had, and u = u_nom whenever u_nom satisfies every row.

The QP is solved exactly by the dual active-set method of Goldfarb and Idnani (1983) for a
unit Hessian: start at u_nom, add the most violated row, move along its normal projected off
the active rows while dropping rows whose multipliers reach zero; at most ``kdim`` rows are
active, each step is a closed-form projection. When the rows conflict (no u satisfies them
and the bound) the filter keeps the bound and takes the least-squares compromise instead,
min |u - u_nom|^2 + rho sum_k s_k^2 with n_k . u >= b_k - s_k (``SOFT_WEIGHT`` rho), by dual
coordinate ascent (Hildreth), and counts a conflict: opposite rows share the shortfall
rather than one of them being dropped. ``solve`` returns the largest violation left of the
rows as asked (the residual: below ``TOL`` unless there was a conflict or the step cap was
reached).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..jit import njit
from ..vec3 import ZERO, dot
from .potentials import COINCIDENT, FormationParams, finite_vec

MAX_NEIGHBOURS = 24  # followers in one follower's filter: the nearest within range
MAX_ROWS = MAX_NEIGHBOURS + 1 + 6  # + the leader + the bound (two rows per axis)
NEAR_COLUMNS = 7  # a neighbour as the filter reads it: position (3), velocity (3), |dp|^2
TOL = 1e-9  # [m/s^2] a row violated by less than this is satisfied
ZERO_STEP = 1e-12  # |z|^2 below this: the new row's normal lies in the span of the active ones
MAX_STEPS = 200  # active-set steps (adds and drops) of one solve
SOFT_WEIGHT = 100.0  # rho [-]: weight of a barrier row's squared violation against |u - u_nom|^2
SOFT_SWEEPS = 400  # sweeps of the coordinate ascent on the compromise (conflicts only)
BRAKING_KNEE = 0.05  # [m] braking barrier: below this gap beyond d_s, phi is linear


class SafetyGains(NamedTuple):
    """The filter's parameters as the compiled laws read them (:func:`safety_gains`)."""

    enabled: bool  # formation.safety == "cbf"
    distance: float  # d_s [m], the protected distance
    reach: float  # [m] pairs closer than this are constrained
    braking: bool  # formation.safety_barrier == "braking" (else the distance barrier)
    alpha1: float  # [1/s] distance barrier
    alpha2: float  # [1/s] distance barrier
    decel: float  # a_b [m/s^2] braking barrier: the pair's relative braking
    gamma: float  # [1/s] braking barrier
    accel: float  # a_max [m/s^2] per axis
    kdim: int  # 2: the horizontal plane (x, y); 3: 3D


def safety_gains(p: FormationParams) -> SafetyGains:
    return SafetyGains(
        enabled=p.safety == "cbf", distance=p.safety_fraction * p.spacing,
        reach=p.safety_range, braking=p.safety_barrier == "braking", alpha1=p.safety_alpha1,
        alpha2=p.safety_alpha2, decel=p.safety_braking, gamma=p.safety_gamma,
        accel=p.safety_accel, kdim=2 if p.plane == "horizontal" else 3,
    )


@njit(cache=True, inline="always")
def barrier_row(dp, dv, other_acc, share, g):
    """The CBF row n . u_i >= b of a pair (tuple of 4: n, b) [-, m/s^2]: ``dp``, ``dv``
    (Vec3, in the formation plane) position [m] and velocity [m/s] of the follower relative
    to the other vehicle, ``share`` of the pair's condition this follower takes (1/2 with a
    follower, 1 with the leader), ``other_acc`` (Vec3) [m/s^2] the other's acceleration
    taken as known (the leader's; zero for a follower, whose share is in its own filter).
    ``|dp|`` must exceed COINCIDENT."""
    d2 = dot(dp, dp)
    d = math.sqrt(d2)
    if g.braking:
        b = share * braking_bound(d, dot(dp, dv) / d, dot(dv, dv), g) + dot(dp, other_acc) / d
    else:
        b = (share * distance_bound(d2, dot(dp, dv), dot(dv, dv), g) + dot(dp, other_acc)) / d
    return (dp[0] / d, dp[1] / d, dp[2] / d, b)


@njit(cache=True, inline="always")
def distance_bound(d2, pv, v2, g):
    """The distance barrier's pair condition dp . (u_i - u_o) >= C [m^2/s^2] for |dp|^2 =
    ``d2`` [m^2], dp . dv = ``pv`` [m^2/s], |dv|^2 = ``v2`` [m^2/s^2]: psi_2 >= 0 of
    h = |dp|^2 - d_s^2."""
    h = d2 - g.distance * g.distance
    return -(v2 + (g.alpha1 + g.alpha2) * pv + 0.5 * g.alpha1 * g.alpha2 * h)


@njit(cache=True, inline="always")
def braking_bound(d, rate, v2, g):
    """The braking barrier's pair condition n . (u_i - u_o) >= C [m/s^2] (n = dp / |dp|) for
    |dp| = ``d`` [m], |dp|' = n . dv = ``rate`` [m/s], |dv|^2 = ``v2`` [m^2/s^2]:
    h_b = phi(d - d_s) + rate and h_b' >= -gamma h_b, with phi (:func:`braking_room`) the
    closing speed the pair can still stop from within the gap at relative braking a_b."""
    phi, slope = braking_room(d - g.distance, g.decel)
    return -slope * rate - (v2 - rate * rate) / d - g.gamma * (phi + rate)


@njit(cache=True, inline="always")
def braking_room(gap, decel):
    """(phi, phi') of a ``gap`` [m] beyond d_s at relative braking ``decel`` [m/s^2]:
    sqrt(2 a_b gap) from BRAKING_KNEE on, below it the straight line through 0 that meets it
    there (Lipschitz at the boundary, and negative inside it)."""
    if gap >= BRAKING_KNEE:
        phi = math.sqrt(2.0 * decel * gap)
        return phi, decel / phi
    slope = math.sqrt(2.0 * decel / BRAKING_KNEE)
    return slope * gap, slope


@njit(cache=True, inline="always")
def _planar(x, kdim):
    """A Vec3 in the formation plane: its z dropped on the horizontal plane."""
    return (x[0], x[1], x[2] if kdim == 3 else 0.0)


@njit(cache=True, inline="always")
def _put_row(rows, m, dp, dv, other_acc, share, g):
    """Row m of ``rows`` for a pair at dp, dv if it is within range; the rows used after."""
    d2 = dot(dp, dp)
    if not (COINCIDENT * COINCIDENT < d2 < g.reach * g.reach):
        return m
    r = barrier_row(dp, dv, other_acc, share, g)
    for a in range(4):
        rows[m, a] = r[a]
    return m + 1


# long: the follower, its neighbours, what it knows of the leader, the gains and the scratch
# rows: a compiled law takes its arrays one by one
@njit(cache=True)
def safe_acceleration(u_nom, x, near, count, leader, use_leader, g, rows):
    """Follower ``x`` (12,)'s filtered acceleration: (Vec3 [m/s^2], residual [m/s^2],
    conflicts). ``near`` (K, NEAR_COLUMNS): its ``count`` nearest followers as it knows them
    (position, velocity; NaN velocity: taken as 0); ``leader`` = (position, velocity,
    acceleration), Vec3 each, used when ``use_leader`` and its position is finite; ``rows``
    (MAX_ROWS, 4) scratch. No pair within range: u_nom itself."""
    k = g.kdim
    p, v = _planar(x, k), _planar((x[3], x[4], x[5]), k)
    m = 0
    for j in range(count):
        o = near[j]
        ov = finite_vec(_planar((o[3], o[4], o[5]), k))
        dp = (p[0] - o[0], p[1] - o[1], p[2] - (o[2] if k == 3 else 0.0))
        m = _put_row(rows, m, dp, (v[0] - ov[0], v[1] - ov[1], v[2] - ov[2]), ZERO, 0.5, g)
    lp, lv, la = leader
    if use_leader and math.isfinite(lp[0] + lp[1] + lp[2]):
        q, w, acc = _planar(lp, k), finite_vec(_planar(lv, k)), finite_vec(_planar(la, k))
        m = _put_row(rows, m, (p[0] - q[0], p[1] - q[1], p[2] - q[2]),
                     (v[0] - w[0], v[1] - w[1], v[2] - w[2]), acc, 1.0, g)
    if m == 0:
        return (u_nom[0], u_nom[1], u_nom[2]), 0.0, 0
    return solve(u_nom, rows, m, g)


@njit(cache=True, inline="always")
def _box_rows(u_nom, rows, m, g):
    """Rows m.. : lo_a <= u_a <= hi_a on each axis of the plane; the rows used after."""
    for a in range(g.kdim):
        lo, hi = min(-g.accel, u_nom[a]), max(g.accel, u_nom[a])
        for s in range(2):
            r = m + 2 * a + s
            rows[r, 0] = rows[r, 1] = rows[r, 2] = 0.0
            rows[r, a] = 1.0 if s == 0 else -1.0
            rows[r, 3] = lo if s == 0 else -hi
    return m + 2 * g.kdim


@njit(cache=True, inline="always")
def _slack(rows, r, u):
    """n_r . u - b_r: negative when row r is violated."""
    return rows[r, 0] * u[0] + rows[r, 1] * u[1] + rows[r, 2] * u[2] - rows[r, 3]


@njit(cache=True)
def solve(u_nom, rows, m, g):
    """The QP of the module for barrier rows 0..m-1 of ``rows`` (MAX_ROWS, 4): (u (Vec3)
    [m/s^2], residual [m/s^2], conflicts). Rows m.. are overwritten with the bound."""
    ok = True
    for k in range(m):
        ok = ok and (rows[k, 0] * u_nom[0] + rows[k, 1] * u_nom[1] + rows[k, 2] * u_nom[2]
                     >= rows[k, 3] - TOL)
    if ok:  # no barrier row is active: the law's command, untouched
        return (u_nom[0], u_nom[1], u_nom[2]), 0.0, 0
    total = _box_rows(u_nom, rows, m, g)
    u, r, _ = _active_set(u_nom, rows, (m, total), np.zeros(total, np.bool_), 0)
    conflicts = 0
    if r >= 0:  # the rows conflict: the least-squares compromise within the bound
        u = _least_violation(u_nom, rows, m, total)
        conflicts = 1
    for a in range(g.kdim):  # the bound, even at the step cap (a no-op otherwise)
        u[a] = min(max(u[a], min(-g.accel, u_nom[a])), max(g.accel, u_nom[a]))
    res = 0.0
    for k in range(total):
        res = max(res, -_slack(rows, k, u))
    return (u[0], u[1], u[2]), res, conflicts


@njit(cache=True)
def _least_violation(u_nom, rows, m, total):
    """min |u - u_nom|^2 + rho sum_k s_k^2 with n_k . u >= b_k - s_k for the barrier rows and
    the bound kept (rows m..): dual coordinate ascent (Hildreth), whose dual is strictly
    concave in the barrier multipliers, so it converges however the rows conflict."""
    u = np.array([u_nom[0], u_nom[1], u_nom[2]])
    lam = np.zeros(total)
    for _ in range(SOFT_SWEEPS):
        change = 0.0
        for k in range(total):
            soft = 1.0 / SOFT_WEIGHT if k < m else 0.0
            d = max(-lam[k], (-_slack(rows, k, u) - soft * lam[k]) / (1.0 + soft))
            lam[k] += d
            for a in range(3):
                u[a] += d * rows[k, a]
            change = max(change, abs(d))
        if change < TOL:
            break
    return u


@njit(cache=True)
def _active_set(u_nom, rows, sizes, dropped, steps):
    """Goldfarb-Idnani from u_nom over the rows not ``dropped`` (``sizes`` = (barrier rows,
    all rows)): (u (3,), status, steps used so far). status -1: solved (or the step cap);
    r >= 0: barrier row r must be given up (the rows conflict)."""
    m, total = sizes
    u = np.array([u_nom[0], u_nom[1], u_nom[2]])
    lam = np.zeros(total)
    act = np.zeros(3, np.int64)
    basis, tri = np.zeros((3, 3)), np.zeros((3, 3))
    z, r = np.zeros(3), np.zeros(3)
    q = 0
    while steps < MAX_STEPS:
        p, worst = -1, -TOL
        for k in range(total):
            s = _slack(rows, k, u)
            if not dropped[k] and s < worst:
                p, worst = k, s
        if p < 0:
            return u, -1, steps
        while steps < MAX_STEPS:
            steps += 1
            zz = _direction(rows, act, q, p, basis, tri, z, r)
            t1, jb = math.inf, -1
            for j in range(q):
                if r[j] > 0.0 and lam[act[j]] / r[j] < t1:
                    t1, jb = lam[act[j]] / r[j], j
            if zz < ZERO_STEP and jb < 0:  # p cannot be met with the active rows
                return u, _given_up(p, m, act, q, lam), steps
            t2 = -_slack(rows, p, u) / zz if zz >= ZERO_STEP else math.inf
            t = min(t1, t2)
            for a in range(3):
                u[a] += t * z[a]
            for j in range(q):
                lam[act[j]] -= t * r[j]
            lam[p] += t
            if t2 <= t1:  # p is met: it joins the active rows
                act[q] = p
                q += 1
                break
            lam[act[jb]] = 0.0  # a partial step: the blocking row leaves
            for j in range(jb, q - 1):
                act[j] = act[j + 1]
            q -= 1
    return u, -1, steps


@njit(cache=True, inline="always")
def _given_up(p, m, act, q, lam):
    """The barrier row to give up when row p conflicts with the active rows: p itself, or
    (p a bound row) the active barrier row with the largest multiplier."""
    if p < m:
        return p
    best, out = -1.0, -1
    for j in range(q):
        if act[j] < m and lam[act[j]] > best:
            best, out = lam[act[j]], act[j]
    return out


# long: the step of one active-set iteration over the small arrays it fills
@njit(cache=True)
def _direction(rows, act, q, p, basis, tri, z, r):
    """z = n_p projected off the span of the active normals, r with n_p - z = N r (Gram-
    Schmidt N = Q R, then R r = Q^T n_p); returns |z|^2."""
    for a in range(3):
        z[a] = rows[p, a]
    for j in range(q):
        for a in range(3):
            basis[j, a] = rows[act[j], a]
        for i in range(j):
            c = basis[i, 0] * basis[j, 0] + basis[i, 1] * basis[j, 1] + basis[i, 2] * basis[j, 2]
            tri[i, j] = c
            for a in range(3):
                basis[j, a] -= c * basis[i, a]
        nn = math.sqrt(basis[j, 0] ** 2 + basis[j, 1] ** 2 + basis[j, 2] ** 2)
        tri[j, j] = nn
        for a in range(3):
            basis[j, a] /= nn
    for j in range(q):
        c = basis[j, 0] * z[0] + basis[j, 1] * z[1] + basis[j, 2] * z[2]
        r[j] = c
        for a in range(3):
            z[a] -= c * basis[j, a]
    for j in range(q - 1, -1, -1):  # back substitution R r = Q^T n_p
        for i in range(j + 1, q):
            r[j] -= tri[j, i] * r[i]
        r[j] /= tri[j, j]
    return z[0] * z[0] + z[1] * z[1] + z[2] * z[2]
