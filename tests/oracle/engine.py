"""The NumPy reference of the lockstep whole-swarm simulator (the oracle of the tests).

One loop over physics steps of dt = 1/physics.rate; every array holds the
whole swarm (index 0 the leader). Per physics step: attitude loop -> rate
controller (L1 or baseline) -> allocation -> RK4 of eq. (1)-(7). Every
``physics.rate / control.outer_rate`` steps: a comm tick through the
transport, then the leader's PD trajectory tracking and the followers'
formation law (eq. 27) give desired accelerations, hence thrust and attitude.

How the double integrator of eq. (26)-(27) drives a quadrotor: the formation
law's u_i is the follower's desired horizontal acceleration, the same signal
the PD loop produces for the leader; ``thrust_and_attitude`` turns it into a
thrust vector, the inner loops realise it with a lag of a few tens of ms. In
the horizontal plane (paper) the follower's altitude is held by the PD loop
(kp, kd) at the leader's altitude plus ``formation.altitude_offset``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from skyflock.comms.contracts import SwarmSnapshot, Transport
from skyflock.control import analyse
from skyflock.control.modes import Mode
from skyflock.dynamics import EULER, POS, RATES, VEL
from skyflock.metrics.geometry import min_pairwise_distance, radius_errors
from skyflock.scenarios.model import Scenario
from skyflock.sim.result import Result, close_transport, comm_summary
from skyflock.sim.setup import build_trajectory, initial_state, step_counts
from skyflock.sim.tick_loop import POSITION_LIMIT
from skyflock.sim.transports import make_transport

from .l1 import lyapunov_value
from .rotations import wrap_angle
from .stepper import FollowerGuard, InnerLoop, follower_acceleration_reference, leader_acceleration

Progress = Callable[[float], None]


class Recorder:
    """Decimated time series that grow as they fill (a long run reserves no more than it uses)."""

    def __init__(self, expected: int, shapes: dict, dtypes: dict | None = None) -> None:
        self.n = 0
        cap = max(1, min(expected, 4096))
        dtypes = dtypes or {}
        self.data = {k: np.zeros((cap, *shp), dtype=dtypes.get(k, float))
                     for k, shp in shapes.items()}

    def append(self, **values) -> None:
        if self.n == len(next(iter(self.data.values()))):
            self.data = {k: np.concatenate((a, np.zeros_like(a))) for k, a in self.data.items()}
        for k, v in values.items():
            self.data[k][self.n] = v
        self.n += 1

    def arrays(self) -> dict:
        return {k: a[: self.n] for k, a in self.data.items()}


def simulate(
    s: Scenario, transport: Transport | None = None, progress: Progress | None = None,
) -> Result:
    """Run one scenario to its end (or divergence, or Ctrl-C) with the NumPy reference laws
    and return everything recorded, as ``skyflock.sim.engine.simulate`` does."""
    t_wall = time.perf_counter()
    q = s.vehicle
    n, nf = s.vehicles, s.followers
    dt, steps, outer_div, rec_div = step_counts(s)
    n_rec = steps // rec_div + 1  # samples a complete run records

    traj = build_trajectory(s.leader, s.trajectory_params)
    state = initial_state(s, traj)
    inner = InnerLoop(s, state)
    analysis = analyse(s.l1, q, q.inertia, inner.true_inertia[0])
    modes = np.full(n, Mode.FORMATION, dtype=np.int8)
    modes[0] = Mode.TRACK
    guard = FollowerGuard(nf)
    transport = transport or make_transport(s)

    rec = Recorder(n_rec, {
        "t": (), "x": (n, 12), "ref": (3,), "mode": (n,), "rad": (nf,), "pe": (n,), "v": (n,),
        "att": (n,), "sep": (),
    }, {"mode": np.int8})

    a_des = np.zeros((n, 3))
    ref_pos = state[0, POS].copy()
    min_sep = math.inf
    pe_max = sig_max = sig_rate_max = 0.0
    exit_status = "completed"
    k = 0
    try:
        while True:
            t = k * dt
            if k % outer_div == 0:
                ref = traj.sample(t)
                ref_pos = ref[0]
                snap = SwarmSnapshot(
                    t, state[:, POS], state[:, VEL], a_des.copy(), state[:, EULER],
                    state[:, RATES], modes.copy(),
                )
                view = transport.exchange(snap)
                a_des = np.empty((n, 3))
                a_des[0] = leader_acceleration(s, state[:1], ref)[0]
                modes[1:] = guard.update(s, state[1:, POS], view.leader_age,
                                         1.0 / s.control.outer_rate)
                a_des[1:] = follower_acceleration_reference(s, state[1:], view, guard)
                inner.set_acceleration(state, a_des)
                if nf > 1:
                    min_sep = min(min_sep, min_pairwise_distance(state[1:, POS]))
            # physics up to the next outer tick or record (control only at the very end)
            last = k == steps
            nxt = min((k // outer_div + 1) * outer_div, (k // rec_div + 1) * rec_div, steps)
            after, info = inner.run(state, 1 if last else nxt - k, advance_last=not last)
            pe_max = max(pe_max, info.pe_max)
            sig_max = max(sig_max, info.sigma_max)
            sig_rate_max = max(sig_rate_max, info.sigma_rate_max)
            if k % rec_div == 0:
                vv = np.zeros(n)
                if inner.is_l1:
                    vv = lyapunov_value(
                        inner.design, info.first_x_tilde, info.first_theta_hat,
                        info.first_sigma_hat, np.zeros((n, 3)), info.first_sigma,
                    )
                rec.append(
                    t=t, x=state, ref=ref_pos, mode=modes, rad=radius_errors(state, s.formation),
                    pe=np.max(np.abs(info.first_x_tilde), axis=1),
                    att=np.linalg.norm(wrap_angle(inner.euler_des - state[:, EULER]), axis=1),
                    v=vv, sep=min_pairwise_distance(state[1:, POS]) if nf > 1 else math.inf,
                )
                if progress is not None:
                    progress(t)
            if last:
                break
            state, k = after, nxt
            if not np.all(np.isfinite(state)) or np.max(np.abs(state[:, POS])) > POSITION_LIMIT:
                exit_status = f"diverged: state left the finite range by t={k * dt:.3f} s"
                break
    except KeyboardInterrupt:
        exit_status = f"interrupted at t={k * dt:.3f} s"
    finally:
        stats = close_transport(transport)
    comm = comm_summary(stats, guard.failsafe_time)
    r = rec.arrays()
    return Result(
        comm=comm, scenario=s, times=r["t"], states=r["x"], reference=r["ref"],
        modes=r["mode"], radius_error=r["rad"], prediction_error=r["pe"],
        lyapunov=r["v"], attitude_error=r["att"], separation=r["sep"],
        min_separation_run=min_sep if nf > 1 else math.inf,
        prediction_error_max=pe_max, sigma_max=sig_max, sigma_rate_max=sig_rate_max,
        exit_status=exit_status, analysis=analysis if inner.is_l1 else None,
        wall_time=time.perf_counter() - t_wall,
    )
