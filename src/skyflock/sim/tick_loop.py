"""The whole simulation loop, compiled: outer ticks, physics steps between them, records.

:func:`run_ticks` runs from the current step for at most ``max_ticks`` outer ticks. At each
outer tick: the transport step (the ``ideal`` exchange computed here, or a view a real
transport handed in for one tick), the follower guard, the leader and follower laws
(``sim/outer_loop.py``), thrust and attitude, the minimum separation; between ticks the
physics-rate loop (``sim/inner_loop.py``) up to the next tick or record; at each record the
decimated sample is written into preallocated arrays. With the ideal transport one call runs
thousands of ticks, so Python is left only once per chunk (progress, Ctrl-C).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..control.failsafe import guard_update
from ..control.modes import Mode
from ..dynamics.battery import SAMPLE
from ..formation.potentials import radius_error
from ..jit import njit
from .inner_loop import (
    F_BAD_TORQUE,
    InnerParams,
    attitude_errors,
    inner_steps,
    inner_steps_threads,
    l1_terms,
    set_acceleration,
)
from .neighbours import min_distance, near, repulsion
from .outer_loop import OuterParams, filter_commands, follower_commands, leader_command

Array = NDArray[np.float64]
PAUSED, COMPLETED, DIVERGED, BAD_TORQUE, GROUND_COLLISION = 0, 1, 2, 3, 4
SAMPLE_START = SAMPLE.start  # the battery sample's first column (a constant Numba reads)
POSITION_LIMIT = 1e5  # [m] beyond this a run is declared diverged
LAND = int(Mode.LAND)
# [m/s] a follower in failsafe "land" touching the ground slower than this has landed; faster
# (or any other vehicle below the ground) has crashed
TOUCHDOWN_SPEED = 1.0


class TickParams(NamedTuple):
    """The loop's fixed parameters."""

    inner: InnerParams
    outer: OuterParams
    steps: int  # physics steps of the whole run
    outer_div: int  # physics steps per outer tick
    rec_div: int  # physics steps per record
    silent_start: float  # the ideal transport's leader is silent in [start, end) [s]
    silent_end: float
    ground: float  # z of the ground plane [m]; -inf: no ground
    threads: bool  # the physics steps on Numba's threads (the same states as on one)


class OuterBuffers(NamedTuple):
    """The control-rate state of the swarm and the loop's counters (updated in place)."""

    a_des: Array  # (N, 3) desired accelerations [m/s^2]
    modes: NDArray[np.int8]  # (N,) control.modes.Mode
    yaw: Array  # (N,) heading command [rad]
    lost: NDArray[np.bool_]  # (F,) follower in failsafe
    hold: Array  # (F, 3) failsafe hold point [m]
    leader: Array  # (10,) ideal transport: stamp, position, velocity, acceleration last sent
    lp: Array  # (F, 3) leader position each follower knows [m]
    lv: Array  # (F, 3) [m/s]
    la: Array  # (F, 3) [m/s^2]
    age: Array  # (F,) age of that knowledge [s]
    rep: Array  # (F, 3) summed repulsion [m/s^2]
    fpos: Array  # (F, 3) follower positions (scratch)
    fstate: Array  # (F, 6) follower positions and velocities (scratch of the safety filter)
    near: Array  # (F, K, 7) each follower's nearest followers (formation.safety: NEAR_COLUMNS)
    near_count: NDArray[np.int64]  # (F,) how many of them
    rows: Array  # (MAX_ROWS, 4) the safety filter's constraint rows (scratch)
    safety: Array  # (2,) [largest QP residual [m/s^2], conflicts] of the safety filter
    cells: NDArray[np.int64]  # neighbour grid buffers (sim.neighbours.Grid)
    heads: NDArray[np.int64]
    nxt: NDArray[np.int64]
    step: NDArray[np.int64]  # (4,) [next physics step, records written, leader sent once,
    #                          1 + the vehicle that hit the ground (0: none)]
    totals: Array  # (6,) [max |x~|, max |sigma|, max |sigma'|, min sep, last sep, failsafe s]


class Records(NamedTuple):
    """Decimated samples, (R, ...) arrays; row ``step[1]`` is the next to write."""

    t: Array  # (R,) [s]
    x: Array  # (R, N, 12)
    ref: Array  # (R, 3) leader reference position [m]
    mode: NDArray[np.int8]  # (R, N)
    rad: Array  # (R, F) radius errors [m]
    pe: Array  # (R, N) |x~|_inf [rad/s]
    v: Array  # (R, N) V of eq. (14)
    att: Array  # (R, N) attitude tracking error [rad]
    sep: Array  # (R,) closest follower pair [m]
    age: Array  # (R, F) age of the leader data each follower flew on [s]
    bat: Array  # (R, N, 5) SoC, energy [J], power [W], voltage [V], current [A] (energy
    #             on; (R, N, 0) off): dynamics.battery.SAMPLE_NAMES

S_STEP, S_REC, S_HAS_LEADER, S_GROUNDED = range(4)
T_PE, T_SIGMA, T_SIGMA_RATE, T_MIN_SEP, T_LAST_SEP, T_FAILSAFE = range(6)


@njit(cache=True)
def _follower_positions(state, fpos):
    for i in range(fpos.shape[0]):
        for a in range(3):
            fpos[i, a] = state[i + 1, a]


@njit(cache=True)
def _separation(p, state, ob):
    """Smallest follower-follower distance now; the search starts near the last one."""
    _follower_positions(state, ob.fpos)
    last = ob.totals[T_LAST_SEP]
    spacing = p.outer.formation.spacing
    h0 = max(1.25 * last, 1e-3 * spacing) if math.isfinite(last) else spacing
    sep = min_distance(ob.fpos, p.outer.formation.kdim, h0, ob.cells, ob.heads, ob.nxt)
    ob.totals[T_LAST_SEP] = sep
    return sep


@njit(cache=True)
def _ideal_view(p, t, state, ob):
    """The ideal transport: every follower has the leader's newest state (unless silent)."""
    silent = p.silent_start <= t < p.silent_end
    ld = ob.leader
    if not silent or ob.step[S_HAS_LEADER] == 0:
        ld[0] = t
        for a in range(3):
            ld[1 + a] = state[0, a]
            ld[4 + a] = state[0, 3 + a]
            ld[7 + a] = ob.a_des[0, a]  # what the leader published: its last command
        ob.step[S_HAS_LEADER] = 1
    for i in range(ob.age.shape[0]):
        ob.age[i] = t - ld[0]
        for a in range(3):
            ob.lp[i, a] = ld[1 + a]
            ob.lv[i, a] = ld[4 + a]
            ob.la[i, a] = ld[7 + a]
    _follower_positions(state, ob.fpos)
    fg = p.outer.formation
    repulsion(ob.fpos, fg.kdim, fg.spacing, fg.repulsion_gain, ob.rep, ob.cells, ob.heads, ob.nxt)
    sg = p.outer.safety
    if sg.enabled:
        for i in range(ob.fstate.shape[0]):
            for a in range(6):
                ob.fstate[i, a] = state[i + 1, a]
        near(ob.fstate, sg.kdim, sg.reach, ob.cells, ob.heads, ob.nxt, ob.near, ob.near_count)


@njit(cache=True)
def _outer_tick(p, user, ref, state, ib, ob):
    """The laws of one outer tick on what the controllers know of the swarm, ``state`` (N, 12):
    leader PD, guard, followers, thrust and attitude; ``user`` = (formation gains, position
    gains) of user laws."""
    shape_gains, position_gains = user
    leader_command(p.outer, position_gains, state[0], ref, ob.a_des[0])
    _follower_positions(state, ob.fpos)
    guard_update(p.outer.failsafe, ob.fpos, ob.age, ob.lost, ob.hold, ob.modes,
                 ob.totals[T_FAILSAFE:T_FAILSAFE + 1])
    follower_commands(p.outer, shape_gains, state, 1, (ob.lp, ob.lv, ob.la), ob.rep,
                      (ob.lost, ob.hold), ob.a_des)
    if p.outer.safety.enabled:
        filter_commands(p.outer.safety, state, (ob.near, ob.near_count), (ob.lp, ob.lv, ob.la),
                        ob.lost, ob.rows, ob.a_des, ob.safety)
    set_acceleration(p.inner, state, ob.a_des, ob.yaw, ib.thrust, ib.euler_des)


@njit(cache=True, inline="always")
def user_formation_error(g, i, x, leader):
    """Stands for a user's ``FormationLaw.error`` in this module's loop (never called there);
    the loops compiled for a user law (``sim/plugins.py``) have the law's error instead."""
    return 0.0


@njit(cache=True)
def _record_before(p, user, n, sample, ib, ob, rec):
    """Record n, taken before its physics step: ``sample`` = (t, reference position, closest
    pair) and the state, modes, formation errors (``user``: a user formation law's gains)."""
    t, ref_pos, sep = sample
    state = ib.state
    rec.t[n] = t
    rec.x[n] = state
    rec.ref[n] = ref_pos
    rec.mode[n] = ob.modes
    rad, o = rec.rad, p.outer
    for i in range(rad.shape[1]):
        if o.formation_user:
            rad[n, i] = user_formation_error(user, i + 1, state[i + 1], state[0])
        else:
            rad[n, i] = radius_error(state[i + 1], i + 1, state[0], o.formation)
    attitude_errors(state, ib.euler_des, n, rec.att)
    rec.sep[n] = sep
    rec.age[n] = ob.age


@njit(cache=True)
def _record_after(p, n, ib, rec):
    """The L1 terms of the recorded step: |x~|_inf and V of eq. (14) (theta = 0, true sigma);
    the battery's sample (energy on)."""
    l1_terms(p.inner, ib.first_x_tilde, ib.first_theta, ib.first_sigma_hat, ib.first_sigma, n,
             rec.pe, rec.v)
    bat, b0 = rec.bat, SAMPLE_START
    for v in range(bat.shape[1]):
        for j in range(bat.shape[2]):
            bat[n, v, j] = ib.battery[v, b0 + j]


@njit(cache=True)
def _finite(state):
    for v in range(state.shape[0]):
        for a in range(12):
            if not math.isfinite(state[v, a]):
                return False
        for a in range(3):
            if abs(state[v, a]) > POSITION_LIMIT:
                return False
    return True


@njit(cache=True)
def crashed(state, modes, ground):
    """1 + the first vehicle below the ground plane that has not landed on it, or 0."""
    for v in range(state.shape[0]):
        if state[v, 2] < ground:
            landing = modes[v] == LAND and state[v, 5] > -TOUCHDOWN_SPEED
            if not landing:
                return v + 1
    return 0


@njit(cache=True)
def _totals(ob, pe, smax, srate):
    ob.totals[T_PE] = max(ob.totals[T_PE], pe)
    ob.totals[T_SIGMA] = max(ob.totals[T_SIGMA], smax)
    ob.totals[T_SIGMA_RATE] = max(ob.totals[T_SIGMA_RATE], srate)


@njit(cache=False)  # on the way to a parallel loop: not cached (skyflock.jit)
def _physics(p, ib, rate_user, n_steps, advance_last):
    """The physics steps to the next tick or record: on Numba's threads (``p.threads``) or
    on this one, the same states either way."""
    if p.threads:
        return inner_steps_threads(p.inner, ib, rate_user, n_steps, advance_last)
    return inner_steps(p.inner, ib, rate_user, n_steps, advance_last)


@njit(cache=True, nogil=True)  # nogil: the outputs' libraries import in a thread meanwhile
def run_ticks(p, user, refs, max_ticks, external, ib, ob, rec):
    """Run from step ``ob.step[S_STEP]`` for at most ``max_ticks`` outer ticks (``refs``
    (max_ticks, 9): the leader's reference at each); return the status.

    PAUSED: stopped before the next tick (its view comes from outside, or the chunk is
    full); COMPLETED: the last step was recorded; DIVERGED; BAD_TORQUE: a user rate law
    gave a non-finite torque (``ib.flags``: which vehicle); GROUND_COLLISION: a vehicle went
    below the ground plane (``ob.step[S_GROUNDED]``: which). ``external``: lp/lv/la/age/rep
    of ``ob`` hold a transport's view for the first tick. ``user`` = (rate gains, rate
    states, formation gains, position gains) of user laws (``plugins.user_laws``).
    """
    rate_gains, rate_states, shape_gains, position_gains = user
    dt, nf = p.inner.dt, ib.state.shape[0] - 1
    ticks = 0
    ref_pos = refs[0, 0:3].copy()
    sep = math.inf
    while True:
        k = ob.step[S_STEP]
        t = k * dt
        if k % p.outer_div == 0:
            if ticks == max_ticks:
                return PAUSED
            ref_pos[:] = refs[ticks, 0:3]
            seen = ib.est if p.inner.sensors.on else ib.state  # the estimate, with sensors
            if not external or ticks > 0:
                _ideal_view(p, t, seen, ob)
            _outer_tick(p, (shape_gains, position_gains), refs[ticks], seen, ib, ob)
            ticks += 1
            if nf > 1:
                sep = _separation(p, ib.state, ob)
                ob.totals[T_MIN_SEP] = min(ob.totals[T_MIN_SEP], sep)
        last = k == p.steps
        nxt_k = min((k // p.outer_div + 1) * p.outer_div, (k // p.rec_div + 1) * p.rec_div,
                    p.steps)
        record = k % p.rec_div == 0
        n = ob.step[S_REC]
        if record:
            if nf > 1 and k % p.outer_div != 0:
                sep = _separation(p, ib.state, ob)
            _record_before(p, shape_gains, n, (t, ref_pos, sep if nf > 1 else math.inf), ib, ob,
                           rec)
        pe, smax, srate = _physics(p, ib, (rate_gains, rate_states), 1 if last else nxt_k - k,
                                   not last)
        _totals(ob, pe, smax, srate)
        if ib.flags[F_BAD_TORQUE] != 0:
            return BAD_TORQUE
        if record:
            _record_after(p, n, ib, rec)
            ob.step[S_REC] = n + 1
        if last:
            return COMPLETED
        ob.step[S_STEP] = nxt_k
        if not _finite(ib.state):
            return DIVERGED
        hit = crashed(ib.state, ob.modes, p.ground)
        if hit:
            ob.step[S_GROUNDED] = hit
            return GROUND_COLLISION
