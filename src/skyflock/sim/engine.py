"""Lockstep whole-swarm simulator.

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

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np

from ..comms.contracts import SwarmSnapshot, Transport
from ..control import (
    BaselineRateController,
    L1RateController,
    analyse,
    design,
    lyapunov_value,
    position_pd,
    rate_reference,
    thrust_and_attitude,
    true_sigma,
)
from ..control.allocation import allocate
from ..dynamics import EULER, POS, RATES, VEL, RotorInputs, derivative, rk4_step, saturate
from ..dynamics.rotations import wrap_angle
from ..formation import formation_acceleration
from ..metrics.geometry import min_pairwise_distance, radius_errors
from ..scenarios.model import Scenario
from .modes import Mode
from .result import Result
from .setup import build_trajectory, initial_state
from .transports import make_transport

Progress = Callable[[float], None]
FAILSAFE_MODE = {"hold": Mode.HOLD, "land": Mode.LAND}
POSITION_LIMIT = 1e5  # [m] beyond this a run is declared diverged


def simulate(
    s: Scenario, transport: Transport | None = None, progress: Progress | None = None
) -> Result:
    """Run one scenario to its end (or divergence, or Ctrl-C) and return everything recorded."""
    t_wall = time.perf_counter()
    q = s.vehicle
    n, nf = s.vehicles, s.followers
    dt = 1.0 / s.physics.rate
    steps = int(round(s.duration * s.physics.rate))
    outer_div = int(round(s.physics.rate / s.control.outer_rate))
    rec_div = max(1, int(round(s.physics.rate / s.output.record_rate)))
    n_rec = steps // rec_div + 1

    model_inertia = q.inertia
    true_inertia = np.tile(model_inertia * (1.0 + s.uncertainty.inertia), (n, 1))
    l1d = design(s.l1, model_inertia, dt)
    analysis = analyse(s.l1, q, model_inertia, true_inertia[0])
    if s.control.rate_controller == "l1":
        ctrl = L1RateController(l1d)
    else:
        ctrl = BaselineRateController(s.l1.reference_pole, model_inertia, q.drag_rotational)
    disturbance = np.asarray(s.uncertainty.torque) if any(s.uncertainty.torque) else None
    traj = build_trajectory(s.leader)
    state = initial_state(s, traj)
    cstate = ctrl.initial_state(state[:, RATES])
    yaw = np.full(n, math.radians(s.leader.yaw_deg))
    modes = np.full(n, Mode.FORMATION, dtype=np.int8)
    modes[0] = Mode.TRACK
    horizontal = s.formation.plane == "horizontal"
    hold_pos = np.zeros((nf, 3))
    in_failsafe = np.zeros(nf, dtype=bool)
    failsafe_time = 0.0  # follower-seconds spent in failsafe
    transport = transport or make_transport(s)

    rec_t = np.zeros(n_rec)
    rec_x = np.zeros((n_rec, n, 12))
    rec_ref = np.zeros((n_rec, 3))
    rec_mode = np.zeros((n_rec, n), dtype=np.int8)
    rec_rad = np.zeros((n_rec, nf))
    rec_pe = np.zeros((n_rec, n))
    rec_v = np.zeros((n_rec, n))
    rec_att = np.zeros((n_rec, n))
    rec_sep = np.zeros(n_rec)

    applied = None
    thrust = np.full(n, q.hover_thrust)
    euler_des = state[:, EULER].copy()
    a_des = np.zeros((n, 3))
    ref_pos = state[0, POS].copy()
    min_sep = math.inf
    pe_max = 0.0
    sig_max = 0.0
    sig_rate_max = 0.0
    sig_prev = None
    exit_status = "completed"
    r_i = 0
    k = 0
    try:
        for k in range(steps + 1):
            t = k * dt
            if k % outer_div == 0:
                ref_pos, ref_vel, ref_acc = traj.sample(t)
                snap = SwarmSnapshot(
                    t, state[:, POS], state[:, VEL], a_des.copy(), state[:, EULER],
                    state[:, RATES], modes.copy(),
                )
                view = transport.exchange(snap)
                a_des = np.empty((n, 3))
                a_des[0] = position_pd(
                    state[:1, POS], state[:1, VEL], ref_pos[None], ref_vel[None],
                    ref_acc[None], s.control,
                )[0]
                fpos, fvel = state[1:, POS], state[1:, VEL]
                lost = ~(np.isfinite(view.leader_age) & (view.leader_age <= s.failsafe.timeout))
                entering = lost & ~in_failsafe
                hold_pos[entering] = fpos[entering]
                in_failsafe = lost
                failsafe_time += float(np.count_nonzero(lost)) / s.control.outer_rate
                modes[1:] = np.where(lost, FAILSAFE_MODE[s.failsafe.action], Mode.FORMATION)
                lp = np.where(lost[:, None], fpos, view.leader_position)
                u = formation_acceleration(
                    fpos, fvel, lp, np.nan_to_num(view.leader_velocity),
                    np.nan_to_num(view.leader_acceleration), view.peer_position, s.formation,
                )
                if horizontal:
                    z_ref = lp[:, 2] + s.formation.altitude_offset
                    u[:, 2] = (
                        s.control.kp * (z_ref - fpos[:, 2])
                        + s.control.kd * (np.nan_to_num(view.leader_velocity[:, 2]) - fvel[:, 2])
                    )
                if np.any(lost):
                    u[lost] = _failsafe_acceleration(fpos[lost], fvel[lost], hold_pos[lost], s)
                    if s.failsafe.action == "land":
                        hold_pos[lost, 2] = np.maximum(
                            hold_pos[lost, 2] - s.failsafe.land_speed / s.control.outer_rate, 0.0)
                a_des[1:] = u
                thrust, euler_des = thrust_and_attitude(
                    a_des, yaw, state[:, VEL], state[:, EULER], q, s.control
                )
                if nf > 1:
                    min_sep = min(min_sep, min_pairwise_distance(fpos))
            rates = state[:, RATES]
            rr = rate_reference(state[:, EULER], euler_des, s.control)
            prev = cstate
            cstate, tau = ctrl.update(cstate, rates, rr, dt, applied)
            forces = saturate(allocate(tau, thrust, q), q)
            inputs = RotorInputs.from_forces(forces, q)
            applied = inputs.torque
            if disturbance is not None:
                inputs = dataclasses.replace(inputs, torque=inputs.torque + disturbance)
            pe = float(np.max(np.abs(cstate.x_tilde)))
            pe_max = max(pe_max, pe)
            deriv = derivative(state, inputs, q, true_inertia)
            sigma = true_sigma(l1d, deriv[:, RATES], applied)  # disturbance included
            sig_max = max(sig_max, float(np.max(np.linalg.norm(sigma, axis=1))))
            if sig_prev is not None:
                rate_now = np.linalg.norm(sigma - sig_prev, axis=1) / dt
                sig_rate_max = max(sig_rate_max, float(np.max(rate_now)))
            sig_prev = sigma
            if k % rec_div == 0 and r_i < n_rec:
                rec_t[r_i] = t
                rec_x[r_i] = state
                rec_ref[r_i] = ref_pos
                rec_mode[r_i] = modes
                rec_rad[r_i] = radius_errors(state, s.formation)
                rec_pe[r_i] = np.max(np.abs(cstate.x_tilde), axis=1)
                rec_att[r_i] = np.linalg.norm(wrap_angle(euler_des - state[:, EULER]), axis=1)
                if isinstance(ctrl, L1RateController):
                    rec_v[r_i] = lyapunov_value(
                        l1d, cstate.x_tilde, prev.theta_hat, prev.sigma_hat,
                        np.zeros_like(sigma), sigma,
                    )
                rec_sep[r_i] = min_pairwise_distance(state[1:, POS]) if nf > 1 else math.inf
                r_i += 1
                if progress is not None:
                    progress(t)
            if k == steps:
                break
            state = rk4_step(state, inputs, q, true_inertia, dt)
            if not np.all(np.isfinite(state)) or np.max(np.abs(state[:, POS])) > POSITION_LIMIT:
                exit_status = f"diverged: state left the finite range at t={t + dt:.3f} s"
                break
    except KeyboardInterrupt:
        exit_status = f"interrupted at t={k * dt:.3f} s"
    finally:
        stats = transport.statistics() if hasattr(transport, "statistics") else {}
        transport.close()
    comm = dict(stats, failsafe_time=failsafe_time) if stats or failsafe_time else {}
    return Result(
        comm=comm,
        scenario=s, times=rec_t[:r_i], states=rec_x[:r_i], reference=rec_ref[:r_i],
        modes=rec_mode[:r_i], radius_error=rec_rad[:r_i], prediction_error=rec_pe[:r_i],
        lyapunov=rec_v[:r_i], attitude_error=rec_att[:r_i], separation=rec_sep[:r_i],
        min_separation_run=min_sep if nf > 1 else math.inf,
        prediction_error_max=pe_max, sigma_max=sig_max, sigma_rate_max=sig_rate_max,
        exit_status=exit_status, analysis=analysis if s.control.rate_controller == "l1" else None,
        wall_time=time.perf_counter() - t_wall,
    )


def _failsafe_acceleration(pos: np.ndarray, vel: np.ndarray, hold: np.ndarray, s: Scenario) -> np.ndarray:
    """PD to the held point (hold: where the link was lost; land: that point sinking)."""
    zero = np.zeros_like(pos)
    target_vel = zero.copy()
    if s.failsafe.action == "land":
        target_vel[:, 2] = np.where(hold[:, 2] > 0.0, -s.failsafe.land_speed, 0.0)
    return position_pd(pos, vel, hold, target_vel, zero, s.control)
