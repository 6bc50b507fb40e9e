"""The compiled simulation path: ``engine.simulate(..., fast=True)``.

Sets up the buffers of ``tick_kernel.run_ticks`` (the whole loop in Numba),
runs it in chunks and turns the records into a :class:`Result`. With the
``ideal`` transport a chunk is many outer ticks (about ``CHUNK_VEHICLE_STEPS``
vehicle-steps, a few tens of ms), so progress and Ctrl-C are seen between
chunks; any other transport (DDS) is asked for a view at every tick, in
Python, and the kernel runs one tick per call.

Records go into preallocated arrays at ``output.record_rate``, grown (doubled,
up to what a complete run records) between kernel calls when the next call
could fill them, so a long run reserves no more than it is about to use.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from ..comms.contracts import SwarmSnapshot, Transport
from ..comms.ideal import IdealTransport
from ..control import analyse
from ..dynamics import EULER, POS, RATES, VEL
from ..scenarios.model import Scenario
from ..trajectories import Trajectory
from .modes import Mode
from .neighbours import Grid, repulsion_per_receiver
from .outer_kernel import O_KA, O_KDIM, O_SILENT_END, O_SILENT_START, O_SPACING, outer_params
from .result import Result, close_transport, comm_summary
from .setup import step_counts
from .stepper import InnerLoop
from .tick_kernel import (
    A_COUNT,
    A_FAILSAFE,
    A_LAST_SEP,
    A_MIN_SEP,
    A_PE,
    A_SIGMA,
    A_SIGMA_RATE,
    C_COUNT,
    C_K,
    C_REC,
    COMPLETED,
    DIVERGED,
    run_ticks,
)

Array = NDArray[np.float64]
CHUNK_VEHICLE_STEPS = 200_000  # vehicle-steps per kernel call with the ideal transport


@dataclass
class TickBuffers:
    """Every array ``run_ticks`` reads or updates, in its argument order (after the scalars)."""

    state: Array  # (N, 12) the swarm, see dynamics.quadrotor
    a_des: Array  # (N, 3) desired accelerations [m/s^2]
    modes: NDArray[np.int8]  # (N,) sim.modes.Mode
    yaw: Array  # (N,) heading command [rad]
    thrust: Array  # (N,) collective thrust command [N]
    euler_des: Array  # (N, 3) desired attitude [rad]
    lost: NDArray[np.bool_]  # (F,) follower in failsafe
    hold: Array  # (F, 3) failsafe hold point [m]
    leader: Array  # (10,) ideal transport: stamp, position, velocity, acceleration last sent
    lp: Array  # (F, 3) leader position each follower knows [m]
    lv: Array  # (F, 3) [m/s]
    la: Array  # (F, 3) [m/s^2]
    age: Array  # (F,) [s]
    rep: Array  # (F, 3) summed repulsion [m/s^2]
    fpos: Array  # (F, 3) follower positions (scratch)
    cells: NDArray[np.int64]  # neighbour grid buffers (sim.neighbours.Grid)
    heads: NDArray[np.int64]
    nxt: NDArray[np.int64]
    x_hat: Array  # (N, 3) L1 state predictor [rad/s]
    theta: Array  # (N, 3) L1 estimates
    sig_hat: Array  # (N, 3)
    u_f: Array  # (N, 3) L1 filter state
    tau_prev: Array  # (N, 3) last commanded torque [N m]
    applied: Array  # (N, 3) last applied torque [N m]
    sigma_prev: Array  # (N, 3) last true sigma [rad/s^2]
    inertia: Array  # (N, 3) true inertia [kg m^2]
    disturbance: Array  # (3,) unmodelled torque [N m]
    iprm: Array  # inner-loop scalars (InnerLoop._kernel_params)
    mats: Array  # L1 matrices
    mixer: Array
    mixer_inv: Array
    l1: bool
    f_xt: Array  # (N, 3) first-step diagnostics of a kernel call
    f_th: Array
    f_sh: Array
    f_sg: Array
    last_xt: Array
    ctr: NDArray[np.int64]  # tick_kernel.C_*
    acc: Array  # tick_kernel.A_*
    r_t: Array  # records, (R, ...)
    r_x: Array
    r_ref: Array
    r_mode: NDArray[np.int8]
    r_rad: Array
    r_pe: Array
    r_v: Array
    r_att: Array
    r_sep: Array

    def args(self) -> tuple:
        return tuple(getattr(self, f.name) for f in fields(self))


def _buffers(s: Scenario, state: Array, inner: InnerLoop, n_rec: int) -> TickBuffers:
    n, nf = s.vehicles, s.followers
    z = np.zeros((n, 3))
    c = inner.cstate
    l1 = inner.is_l1
    grid = Grid(nf)
    modes = np.full(n, Mode.FORMATION, dtype=np.int8)
    modes[0] = Mode.TRACK
    f3 = np.zeros((nf, 3))
    return TickBuffers(
        state=np.ascontiguousarray(state, dtype=float).copy(), a_des=z.copy(), modes=modes,
        yaw=inner.yaw.copy(), thrust=inner.thrust.astype(float), euler_des=inner.euler_des.copy(),
        lost=np.zeros(nf, dtype=bool), hold=f3.copy(), leader=np.zeros(10), lp=f3.copy(),
        lv=f3.copy(), la=f3.copy(), age=np.zeros(nf), rep=f3.copy(), fpos=f3.copy(),
        cells=grid.cells, heads=grid.heads, nxt=grid.nxt,
        x_hat=c.x_hat.copy() if l1 else z.copy(), theta=c.theta_hat.copy() if l1 else z.copy(),
        sig_hat=c.sigma_hat.copy() if l1 else z.copy(), u_f=c.u.copy() if l1 else z.copy(),
        tau_prev=c.tau.copy() if l1 else z.copy(), applied=z.copy(), sigma_prev=z.copy(),
        inertia=inner.true_inertia, disturbance=np.asarray(
            inner.disturbance if inner.disturbance is not None else np.zeros(3), dtype=float),
        iprm=inner._prm, mats=inner._mats, mixer=inner._mix, mixer_inv=inner._mixinv, l1=l1,
        f_xt=z.copy(), f_th=z.copy(), f_sh=z.copy(), f_sg=z.copy(), last_xt=z.copy(),
        ctr=np.zeros(C_COUNT, dtype=np.int64),
        acc=np.array([math.inf if i in (A_MIN_SEP, A_LAST_SEP) else 0.0 for i in range(A_COUNT)]),
        r_t=np.empty(n_rec), r_x=np.empty((n_rec, n, 12)), r_ref=np.empty((n_rec, 3)),
        r_mode=np.empty((n_rec, n), dtype=np.int8), r_rad=np.empty((n_rec, nf)),
        r_pe=np.empty((n_rec, n)), r_v=np.empty((n_rec, n)), r_att=np.empty((n_rec, n)),
        r_sep=np.empty(n_rec),
    )


RECORDS = ("r_t", "r_x", "r_ref", "r_mode", "r_rad", "r_pe", "r_v", "r_att", "r_sep")


RESERVE_BYTES = 64 * 2**20  # records reserved at once before growing by doubling


def _reserve(b: TickBuffers, need: int, most: int) -> None:
    """Make the record arrays hold at least ``need`` of at most ``most`` rows, keeping what
    they hold: up to ``RESERVE_BYTES`` at once, then doubling."""
    cap = len(b.r_t)
    if need <= cap:
        return
    row = sum(getattr(b, r).itemsize * int(np.prod(getattr(b, r).shape[1:])) for r in RECORDS)
    rows = min(most, max(need, 2 * cap, RESERVE_BYTES // row))
    for name in RECORDS:
        old = getattr(b, name)
        new = np.empty((rows, *old.shape[1:]), dtype=old.dtype)
        new[:cap] = old
        setattr(b, name, new)


def _references(traj: Trajectory, k0: int, ticks: int, outer_div: int, steps: int, dt: float) -> Array:
    """(ticks, 9) leader reference p, v, a at the ticks from step k0 (rows past the end: last)."""
    out = np.empty((ticks, 9))
    for j in range(ticks):
        k = min(k0 + j * outer_div, steps)
        p, v, a = traj.sample(k * dt)
        out[j, 0:3], out[j, 3:6], out[j, 6:9] = p, v, a
    return out


def _external_view(b: TickBuffers, transport: Transport, t: float, prm: Array) -> None:
    """Ask a real transport for this tick's view and put it where the kernel reads it."""
    st = b.state
    snap = SwarmSnapshot(t, st[:, POS], st[:, VEL], b.a_des.copy(), st[:, EULER], st[:, RATES],
                         b.modes.copy())
    view = transport.exchange(snap)
    b.lp[:], b.lv[:], b.la[:] = view.leader_position, view.leader_velocity, view.leader_acceleration
    b.age[:] = view.leader_age
    peers = np.asarray(view.peer_position, dtype=float)
    if peers.ndim == 2:  # one picture shared by all: row i is follower i itself
        peers = np.broadcast_to(peers[None], (len(peers), len(peers), 3))
    b.fpos[:] = st[1:, POS]
    repulsion_per_receiver(b.fpos, np.ascontiguousarray(peers), prm[O_SPACING], prm[O_KA],
                           int(prm[O_KDIM]), b.rep)


def simulate_compiled(
    s: Scenario, traj: Trajectory, state: Array, transport: Transport, progress, t_wall: float,
) -> Result:
    """Run ``s`` from ``state`` through the compiled kernels (see the module docstring)."""
    q = s.vehicle
    n, nf = s.vehicles, s.followers
    dt, steps, outer_div, rec_div = step_counts(s)
    inner = InnerLoop(s, state, fast=True)
    analysis = analyse(s.l1, q, q.inertia, inner.true_inertia[0])
    n_rec = steps // rec_div + 1
    b = _buffers(s, state, inner, 0)
    prm = outer_params(s, s.l1.adaptation_rate)
    ideal = isinstance(transport, IdealTransport)
    if ideal:
        silent = transport.leader_silent or (math.inf, math.inf)
        prm[O_SILENT_START], prm[O_SILENT_END] = silent[0], silent[1]
    chunk = max(1, CHUNK_VEHICLE_STEPS // (n * outer_div)) if ideal else 1
    exit_status = "completed"
    try:
        while True:
            k = int(b.ctr[C_K])
            if not ideal:
                _external_view(b, transport, k * dt, prm)
            refs = _references(traj, k, chunk, outer_div, steps, dt)
            _reserve(b, min(n_rec, int(b.ctr[C_REC]) + chunk * outer_div // rec_div + 2), n_rec)
            status = run_ticks(prm, refs, chunk, not ideal, steps, outer_div, rec_div, *b.args())
            if progress is not None and b.ctr[C_REC] > 0:
                progress(float(b.r_t[b.ctr[C_REC] - 1]))
            if status == COMPLETED:
                break
            if status == DIVERGED:
                exit_status = f"diverged: state left the finite range by t={b.ctr[C_K] * dt:.3f} s"
                break
    except KeyboardInterrupt:
        exit_status = f"interrupted at t={b.ctr[C_K] * dt:.3f} s"
    finally:
        stats = close_transport(transport)
    comm = comm_summary(stats, float(b.acc[A_FAILSAFE]))
    r = int(b.ctr[C_REC])
    return Result(
        comm=comm, scenario=s, times=b.r_t[:r], states=b.r_x[:r], reference=b.r_ref[:r],
        modes=b.r_mode[:r], radius_error=b.r_rad[:r], prediction_error=b.r_pe[:r],
        lyapunov=b.r_v[:r], attitude_error=b.r_att[:r], separation=b.r_sep[:r],
        min_separation_run=float(b.acc[A_MIN_SEP]) if nf > 1 else math.inf,
        prediction_error_max=float(b.acc[A_PE]), sigma_max=float(b.acc[A_SIGMA]),
        sigma_rate_max=float(b.acc[A_SIGMA_RATE]), exit_status=exit_status,
        analysis=analysis if inner.is_l1 else None, wall_time=time.perf_counter() - t_wall,
    )
