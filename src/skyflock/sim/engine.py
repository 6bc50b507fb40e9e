"""Lockstep whole-swarm simulator: :func:`simulate` runs a scenario to its end.

One loop over physics steps of dt = 1/physics.rate; every array holds the whole swarm
(index 0 the leader). Per physics step: attitude loop -> rate controller (L1 or baseline)
-> allocation -> RK4 of eq. (1)-(7). Every ``physics.rate / control.outer_rate`` steps: a
comm tick through the transport, then the leader's PD trajectory tracking and the
followers' formation law (eq. 27) give desired accelerations, hence thrust and attitude.
The loop is compiled (``sim/tick_loop.py``) and run in chunks: with the ``ideal``
transport a chunk is many outer ticks (about ``CHUNK_VEHICLE_STEPS`` vehicle-steps, a few
tens of ms), so progress and Ctrl-C are seen between chunks; any other transport (DDS) is
asked for a view at every tick, in Python, and the loop runs one tick per call.

How the double integrator of eq. (26)-(27) drives a quadrotor: the formation law's u_i is
the follower's desired horizontal acceleration, the same signal the PD loop produces for
the leader; ``control.cascade.thrust_attitude`` turns it into a thrust vector, the inner
loops realise it with a lag of a few tens of ms. In the horizontal plane (paper) the
follower's altitude is held by the PD loop (kp, kd) at the leader's altitude plus
``formation.altitude_offset``.

Records go into preallocated arrays at ``output.record_rate``, grown (doubled, up to what a
complete run records) between calls when the next call could fill them, so a long run
reserves no more than it is about to use.
"""

from __future__ import annotations

import functools
import math
import os
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import signals
from ..comms.contracts import SwarmSnapshot, Transport
from ..comms.ideal import IdealTransport
from ..control import analyse
from ..control.modes import Mode
from ..dynamics import EULER, POS, RATES, VEL
from ..dynamics.battery import SAMPLE_NAMES
from ..jit import compiling_once
from ..scenarios.model import Scenario
from ..trajectories import Trajectory
from .inner_loop import (
    F_BAD_TORQUE,
    InnerBuffers,
    estimation_errors,
    inner_buffers,
    inner_params,
)
from .neighbours import Grid, near_per_receiver, repulsion_per_receiver
from .outer_loop import SafetyBuffers, outer_params, peer_states
from .plugins import Loops, loops_for, threads_for, user_laws
from .result import Result, close_transport, comm_summary
from .ros2_link import run_bridge
from .setup import build_trajectory, initial_state, step_counts
from .tick_loop import (
    BAD_TORQUE,
    COMPLETED,
    DIVERGED,
    GROUND_COLLISION,
    S_GROUNDED,
    S_REC,
    S_STEP,
    T_FAILSAFE,
    T_LAST_SEP,
    T_MIN_SEP,
    T_PE,
    T_SIGMA,
    T_SIGMA_RATE,
    OuterBuffers,
    Records,
    TickParams,
)
from .transports import make_transport

Array = NDArray[np.float64]
Progress = Callable[[float], None]
Checkpoint = Callable[[Result], None]
CHUNK_VEHICLE_STEPS = 200_000  # vehicle-steps per call with the ideal transport
RESERVE_BYTES = 64 * 2**20  # records reserved at once before growing by doubling


def _memory_bytes() -> int:
    """This machine's physical memory [bytes] (0 where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return 0


WHOLE_RUN_BYTES = _memory_bytes() // 2  # a run's records up to this: reserved in one go


def _outer_buffers(s: Scenario) -> OuterBuffers:
    n, nf = s.vehicles, s.followers
    grid = Grid(nf)
    modes = np.full(n, Mode.FORMATION, dtype=np.int8)
    modes[0] = Mode.TRACK
    f3 = np.zeros((nf, 3))
    totals = np.zeros(6)
    totals[T_MIN_SEP] = totals[T_LAST_SEP] = math.inf
    sb = SafetyBuffers(nf if s.formation.safety == "cbf" else 0)  # 1.3 kB a follower: if used
    return OuterBuffers(
        a_des=np.zeros((n, 3)), modes=modes, yaw=np.full(n, math.radians(s.leader.yaw_deg)),
        lost=np.zeros(nf, dtype=bool), hold=f3.copy(), leader=np.zeros(10), lp=f3.copy(),
        lv=f3.copy(), la=f3.copy(), age=np.zeros(nf), rep=f3.copy(), fpos=f3.copy(),
        fstate=np.zeros((len(sb.count), 6)), near=sb.near, near_count=sb.count, rows=sb.rows,
        safety=sb.stats,
        cells=grid.cells, heads=grid.heads, nxt=grid.nxt,
        step=np.zeros(4, dtype=np.int64), totals=totals,
    )


def _records(rows: int, n: int, nf: int, battery: int) -> Records:
    """Empty records of ``rows`` samples; ``battery``: the battery sample's columns (0: off)."""
    return Records(
        t=np.empty(rows), x=np.empty((rows, n, 12)), ref=np.empty((rows, 3)),
        mode=np.empty((rows, n), dtype=np.int8), rad=np.empty((rows, nf)),
        pe=np.empty((rows, n)), v=np.empty((rows, n)), att=np.empty((rows, n)),
        sep=np.empty(rows), age=np.empty((rows, nf)), bat=np.empty((rows, n, battery)),
    )


def _reserve(rec: Records, need: int, most: int) -> Records:
    """Records holding at least ``need`` of at most ``most`` rows, keeping what ``rec`` holds.

    The whole run's ``most`` rows at once when they take at most WHOLE_RUN_BYTES: the arrays
    are ``np.empty``, whose pages the OS backs only as the run writes them, so a run that
    ends early uses no more memory, and nothing is copied (growing the records of a
    1,000-follower run at 100 Hz, 136 MB, cost it 0.2-0.6 s of 2.7-3.8 s:
    ``benchmarks.reserveprofile``). A bigger run: up to ``RESERVE_BYTES`` at once, then
    doubling."""
    cap = len(rec.t)
    if need <= cap:
        return rec
    row = sum(a.itemsize * int(np.prod(a.shape[1:])) for a in rec)
    first = most if most * row <= WHOLE_RUN_BYTES else RESERVE_BYTES // row
    rows = min(most, max(need, 2 * cap, first))
    grown: list[Any] = []  # each column keeps its own dtype
    for old in rec:
        new = np.empty((rows, *old.shape[1:]), dtype=old.dtype)
        new[:cap] = old
        grown.append(new)
    return Records(*grown)


def _references(traj: Trajectory, k0: int, ticks: int, outer_div: int, steps: int,
                dt: float) -> Array:
    """(ticks, 9) leader reference p, v, a at the ticks from step k0 (rows past the end: last)."""
    out = np.empty((ticks, 9))
    for j in range(ticks):
        k = min(k0 + j * outer_div, steps)
        p, v, a = traj.sample(k * dt)
        out[j, 0:3], out[j, 3:6], out[j, 6:9] = p, v, a
    return out


def _external_view(ib: InnerBuffers, ob: OuterBuffers, transport: Transport, t: float,
                   p: TickParams) -> None:
    """Ask a real transport for this tick's view and put it where the loop reads it."""
    st = ib.est if p.inner.sensors.on else ib.state  # what the vehicles know of themselves
    snap = SwarmSnapshot(t, st[:, POS], st[:, VEL], ob.a_des.copy(), st[:, EULER],
                         st[:, RATES], ob.modes.copy())
    view = transport.exchange(snap)
    ob.lp[:], ob.lv[:] = view.leader_position, view.leader_velocity
    ob.la[:], ob.age[:] = view.leader_acceleration, view.leader_age
    peers = np.asarray(view.peer_position, dtype=float)
    if peers.ndim == 2:  # one picture shared by all: row i is follower i itself
        peers = np.broadcast_to(peers[None], (len(peers), len(peers), 3))
    ob.fpos[:] = st[1:, POS]
    fg = p.outer.formation
    repulsion_per_receiver(ob.fpos, np.ascontiguousarray(peers), fg.spacing,
                           fg.repulsion_gain, fg.kdim, ob.rep)
    sg = p.outer.safety
    if sg.enabled:
        near_per_receiver(ob.fpos, peer_states(peers, view.peer_velocity, len(peers)), sg.kdim,
                          sg.reach, ob.near, ob.near_count)


def _compile_once(loops: Loops, p: TickParams, user: tuple, traj: Trajectory, ideal: bool,
                  buffers: tuple[InnerBuffers, OuterBuffers, Records]) -> None:
    """Compile (or load) the run's loop with the run's own argument types, one process at a
    time (``jit.compiling_once``): the call asks for no tick (``max_ticks`` = 0), so it
    returns at once and changes nothing. One tick of references gives it their type (a
    chunk's, sampled in Python, took 12 ms: a fifth of a 30 s paper run)."""
    refs = _references(traj, 0, 1, p.outer_div, p.steps, p.inner.dt)
    with compiling_once(loops.name):
        loops.run_ticks(p, user, refs, 0, not ideal, *buffers)


def _set_up(s: Scenario, transport: Transport,
            traj: Trajectory) -> tuple[TickParams, InnerBuffers, OuterBuffers, Records, Loops,
                                       tuple[Any, Any, Any, Any]]:
    """The loop's parameters, the run's buffers and records, the loops and the user's laws."""
    p = _tick_params(s, transport)
    ib, ob = inner_buffers(s, initial_state(s, traj)), _outer_buffers(s)
    rec = _records(0, s.vehicles, s.followers, len(SAMPLE_NAMES) if s.energy.enabled else 0)
    return p, ib, ob, rec, loops_for(s, p.threads), user_laws(s, ib.state)


def warm(s: Scenario) -> None:
    """Load (or compile) the one-thread loop a run of ``s`` flies, and fly nothing: a
    process that forks its workers (a sweep's pool) does it once, so that each worker starts
    with the loop loaded. Numba's threads are not started (they would not survive a fork)."""
    s = replace(s, physics=replace(s.physics, threads=1))
    traj = build_trajectory(s.leader, s.trajectory_params)
    p, ib, ob, rec, loops, user = _set_up(s, IdealTransport(s.followers), traj)
    _compile_once(loops, p, user, traj, True, (ib, ob, rec))


def _tick_params(s: Scenario, transport: Transport) -> TickParams:
    _, steps, outer_div, rec_div = step_counts(s)
    silent = s.faults.leader_silent or (math.inf, math.inf)
    if isinstance(transport, IdealTransport):
        silent = transport.leader_silent or (math.inf, math.inf)
    return TickParams(inner=inner_params(s), outer=outer_params(s), steps=steps,
                      outer_div=outer_div, rec_div=rec_div, silent_start=float(silent[0]),
                      silent_end=float(silent[1]),
                      ground=s.ground.height if s.ground.enabled else -math.inf,
                      threads=threads_for(s) > 1)


def _bad_torque(s: Scenario, ib: InnerBuffers, t: float) -> str:
    v = int(ib.flags[F_BAD_TORQUE]) - 1
    return (f"stopped: control.rate_controller {s.control.rate_controller!r} gave a "
            f"non-finite torque for vehicle {v} at t={t:.3f} s")


def _result(s: Scenario, ib: InnerBuffers, ob: OuterBuffers, rec: Records, stats: dict,
            exit_status: str, t_wall: float) -> Result:
    q = s.vehicle
    analysis = analyse(s.l1, q, q.inertia, ib.inertia[0])
    r = int(ob.step[S_REC])
    tot = ob.totals
    return Result(
        comm=comm_summary(stats, float(tot[T_FAILSAFE])), scenario=s, times=rec.t[:r],
        states=rec.x[:r], reference=rec.ref[:r], modes=rec.mode[:r], radius_error=rec.rad[:r],
        prediction_error=rec.pe[:r], lyapunov=rec.v[:r], attitude_error=rec.att[:r],
        separation=rec.sep[:r], leader_age=rec.age[:r], battery=rec.bat[:r],
        min_separation_run=float(tot[T_MIN_SEP]) if s.followers > 1 else math.inf,
        prediction_error_max=float(tot[T_PE]), sigma_max=float(tot[T_SIGMA]),
        sigma_rate_max=float(tot[T_SIGMA_RATE]), exit_status=exit_status,
        analysis=analysis if s.control.rate_controller == "l1" else None,
        wall_time=time.perf_counter() - t_wall,
        safety=({"qp_residual_max": float(ob.safety[0]), "conflicts": int(ob.safety[1])}
                if s.formation.safety == "cbf" else {}),
        estimation=estimation_errors(ib.est_err) if s.sensors.enabled else {},
    )


class _Checkpoints:
    """Calls ``write`` with the run so far every ``every`` s of wall time, and at least ten
    times its own cost apart (a checkpoint of a big run takes a while)."""

    def __init__(self, write: Checkpoint | None, every: float) -> None:
        self.write, self.every = write, every
        self.due = time.perf_counter() + every

    def maybe(self, partial: Callable[[], Result]) -> None:
        if self.write is None or time.perf_counter() < self.due:
            return
        c0 = time.perf_counter()
        self.write(partial())
        self.due = time.perf_counter() + max(self.every, 10.0 * (time.perf_counter() - c0))


def _ending(s: Scenario, status: int, ib: InnerBuffers, t: float, grounded: int) -> str | None:
    """The exit status a chunk that ended with ``status`` at time ``t`` [s] gives the run
    (a stop signal first), or None when the run goes on; ``grounded``: the vehicle that hit
    the ground plane, if one did."""
    if (stop := signals.requested()) is not None:
        return f"interrupted by {stop.name} at t={t:.3f} s"
    if status == BAD_TORQUE:
        return _bad_torque(s, ib, t)
    if status == GROUND_COLLISION:
        z = ib.state[grounded, 2]
        return (f"ground collision: vehicle {grounded} at z={z:.3f} m below the ground plane "
                f"z={s.ground.height:g} m at t={t:.3f} s")
    if status == DIVERGED:
        return f"diverged: state left the finite range by t={t:.3f} s"
    return None


def simulate(s: Scenario, transport: Transport | None = None,
             progress: Progress | None = None, checkpoint: Checkpoint | None = None,
             checkpoint_every: float = 30.0) -> Result:
    """Run one scenario to its end (or divergence, a ground collision, a stop signal) and
    return everything recorded; ``checkpoint`` gets the run so far (``exit_status``
    "running: ...") every ``checkpoint_every`` s of wall time."""
    t_wall = time.perf_counter()
    traj = build_trajectory(s.leader, s.trajectory_params)
    transport = transport or make_transport(s)
    p, ib, ob, rec, loops, user = _set_up(s, transport, traj)
    dt, n_rec = p.inner.dt, p.steps // p.rec_div + 1
    ideal = isinstance(transport, IdealTransport)
    chunk = max(1, CHUNK_VEHICLE_STEPS // (s.vehicles * p.outer_div)) if ideal else 1
    ros = run_bridge(s, dds_domain_open=not ideal)
    chunk = ros.every if ros is not None and ideal else chunk  # a chunk per ROS 2 message
    exit_status = "completed"
    checkpoints = _Checkpoints(checkpoint, checkpoint_every)
    _compile_once(loops, p, user, traj, ideal, (ib, ob, rec))
    try:
        while True:
            k = int(ob.step[S_STEP])
            if not ideal:
                _external_view(ib, ob, transport, k * dt, p)
            if ros is not None:
                ros.tick(k // p.outer_div, k * dt, traj, ib.state, ob.modes)
            refs = _references(traj, k, chunk, p.outer_div, p.steps, dt)
            rec = _reserve(rec, min(n_rec, int(ob.step[S_REC]) + chunk * p.outer_div
                                    // p.rec_div + 2), n_rec)
            status = loops.run_ticks(p, user, refs, chunk, not ideal, ib, ob, rec)
            if progress is not None and ob.step[S_REC] > 0:
                progress(float(rec.t[ob.step[S_REC] - 1]))
            checkpoints.maybe(functools.partial(
                _result, s, ib, ob, rec, {},
                f"running: checkpoint at t={ob.step[S_STEP] * dt:.3f} s", t_wall))
            if status == COMPLETED:
                break
            ending = _ending(s, status, ib, ob.step[S_STEP] * dt, int(ob.step[S_GROUNDED]) - 1)
            if ending is not None:
                exit_status = ending
                break
    except KeyboardInterrupt:
        exit_status = f"interrupted by SIGINT at t={ob.step[S_STEP] * dt:.3f} s"
    finally:
        ros_stats = ros.close() if ros is not None else None
        stats = close_transport(transport)
    res = _result(s, ib, ob, rec, stats, exit_status, t_wall)
    if ros_stats is not None:
        res.comm["ros2"] = ros_stats  # metrics.json's comms: messages sent, QoS mismatches
    return res
