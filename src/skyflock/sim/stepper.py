"""The per-vehicle control and physics steps, shared by the lockstep engine
(whole swarm) and the real-time agent (one vehicle): arrays of any N.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..comms.contracts import SwarmView
from ..control import (
    BaselineRateController,
    L1RateController,
    design,
    position_pd,
    rate_reference,
    thrust_and_attitude,
    true_sigma,
)
from ..control.allocation import allocate
from ..dynamics import EULER, RATES, VEL, RotorInputs, derivative, rk4_step, saturate
from ..formation import formation_acceleration
from ..scenarios.model import Scenario
from .modes import Mode

Array = NDArray[np.float64]
FAILSAFE_MODE = {"hold": Mode.HOLD, "land": Mode.LAND}


def leader_acceleration(s: Scenario, state: Array, ref: tuple[Array, Array, Array]) -> Array:
    """The leader's PD trajectory tracking, rows of (M, 3) for M leader states (M = 1)."""
    p, v, a = ref
    return position_pd(state[:, 0:3], state[:, 3:6], p[None], v[None], a[None], s.control)


@dataclass
class FollowerGuard:
    """Link health -> behaviour for F followers: formation while the leader's data is
    fresher than ``failsafe.timeout``, else hold (or land) where the link was lost."""

    followers: int
    hold_pos: Array = field(init=False)
    lost: NDArray[np.bool_] = field(init=False)
    failsafe_time: float = 0.0  # follower-seconds spent in failsafe

    def __post_init__(self) -> None:
        self.hold_pos = np.zeros((self.followers, 3))
        self.lost = np.zeros(self.followers, dtype=bool)

    def update(self, s: Scenario, fpos: Array, leader_age: Array, dt: float,
               link_down: NDArray[np.bool_] | None = None,
               prm: Array | None = None) -> NDArray[np.int8]:
        """Decide each follower's mode from the leader sample age (and DDS events).

        ``prm``: ``outer_params(s, ...)`` with ``dt`` as its outer period: the compiled
        ``guard_update`` of the lockstep engine does the same, in one call.
        """
        if prm is not None and link_down is None:
            from .outer_kernel import guard_update

            modes = np.empty(len(fpos) + 1, np.int8)
            spent = np.array([self.failsafe_time])
            guard_update(prm, np.ascontiguousarray(fpos, dtype=float),
                         np.ascontiguousarray(leader_age, dtype=float), self.lost, self.hold_pos,
                         modes, spent)
            self.failsafe_time = float(spent[0])
            return modes[1:]
        lost = ~(np.isfinite(leader_age) & (leader_age <= s.failsafe.timeout))
        if link_down is not None:
            lost |= link_down
        entering = lost & ~self.lost
        self.hold_pos[entering] = fpos[entering]
        self.lost = lost
        self.failsafe_time += float(np.count_nonzero(lost)) * dt
        if s.failsafe.action == "land":
            sink = s.failsafe.land_speed * dt
            self.hold_pos[lost, 2] = np.maximum(self.hold_pos[lost, 2] - sink, 0.0)
        return np.where(lost, FAILSAFE_MODE[s.failsafe.action], Mode.FORMATION).astype(np.int8)


def follower_acceleration(s: Scenario, fstate: Array, view: SwarmView, guard: FollowerGuard,
                          prm: Array | None = None) -> Array:
    """Eq. (27) for followers in formation, PD to the held point for those in failsafe.

    Runs the compiled law (``sim/outer_kernel.py``) when Numba is there, else
    :func:`follower_acceleration_reference`; the tests check they agree.
    ``prm``: ``outer_params(s, s.l1.adaptation_rate)``, for a caller that calls every tick.
    """
    from .kernel import HAVE_NUMBA

    if not HAVE_NUMBA:
        return follower_acceleration_reference(s, fstate, view, guard)
    from .neighbours import repulsion_per_receiver
    from .outer_kernel import O_KA, O_KDIM, O_SPACING, follower_law, outer_params

    if prm is None:
        prm = outer_params(s, s.l1.adaptation_rate)
    f = fstate.shape[0]
    pos = np.ascontiguousarray(fstate[:, 0:3], dtype=float)
    peers = np.asarray(view.peer_position, dtype=float)
    if peers.ndim == 2:  # one picture shared by all: row i is follower i itself
        peers = np.broadcast_to(peers[None], (f, *peers.shape))
    rep = np.empty((f, 3))
    repulsion_per_receiver(pos, np.ascontiguousarray(peers), prm[O_SPACING], prm[O_KA],
                           int(prm[O_KDIM]), rep)
    state = np.empty((f + 1, 12))  # the law indexes followers from row 1
    state[1:] = fstate
    a_des = np.empty((f + 1, 3))
    follower_law(prm, state, *(np.ascontiguousarray(a, dtype=float) for a in (
        view.leader_position, view.leader_velocity, view.leader_acceleration)),
        rep, np.ascontiguousarray(guard.lost), np.ascontiguousarray(guard.hold_pos), a_des)
    return a_des[1:]


def follower_acceleration_reference(
    s: Scenario, fstate: Array, view: SwarmView, guard: FollowerGuard,
) -> Array:
    """The readable NumPy form of :func:`follower_acceleration`."""
    fpos, fvel = fstate[:, 0:3], fstate[:, 3:6]
    lost = guard.lost
    lp = np.where(lost[:, None], fpos, view.leader_position)
    lv = np.nan_to_num(view.leader_velocity)
    u = formation_acceleration(
        fpos, fvel, lp, lv, np.nan_to_num(view.leader_acceleration), view.peer_position, s.formation
    )
    if s.formation.plane == "horizontal":
        z_ref = lp[:, 2] + s.formation.altitude_offset
        u[:, 2] = s.control.kp * (z_ref - fpos[:, 2]) + s.control.kd * (lv[:, 2] - fvel[:, 2])
    if np.any(lost):
        zero = np.zeros((int(np.count_nonzero(lost)), 3))
        target_vel = zero.copy()
        if s.failsafe.action == "land":
            target_vel[:, 2] = np.where(guard.hold_pos[lost, 2] > 0.0, -s.failsafe.land_speed, 0.0)
        u[lost] = position_pd(fpos[lost], fvel[lost], guard.hold_pos[lost], target_vel, zero, s.control)
    return u


@dataclass(frozen=True)
class StepInfo:
    """Diagnostics of a run of physics steps (``first_*``: its first step)."""

    first_x_tilde: Array  # (N, 3) prediction error at the first step [rad/s]
    first_theta_hat: Array  # (N, 3) estimates before the first step's update
    first_sigma_hat: Array  # (N, 3)
    first_sigma: Array  # (N, 3) true sigma(t) at the first step
    pe_max: float  # largest |x~|_inf over the run [rad/s]
    sigma_max: float  # largest |sigma| [rad/s^2]
    sigma_rate_max: float  # largest |d sigma/dt| [rad/s^3]


class InnerLoop:
    """Attitude loop -> rate controller -> allocation -> RK4, for N vehicles.

    :meth:`run` advances n physics steps through the compiled kernel
    (``fast=True``, see ``sim/kernel.py``) or through the readable NumPy
    reference (:meth:`control` + :meth:`advance`); both give the same numbers.
    """

    def __init__(self, s: Scenario, state: Array, want_sigma: bool = True, fast: bool = True) -> None:
        q = s.vehicle
        n = state.shape[0]
        self.s = s
        self.dt = 1.0 / s.physics.rate
        self.true_inertia = np.tile(q.inertia * (1.0 + s.uncertainty.inertia), (n, 1))
        self.design = design(s.l1, q.inertia, self.dt)
        if s.control.rate_controller == "l1":
            self.ctrl = L1RateController(self.design)
        else:
            self.ctrl = BaselineRateController(s.l1.reference_pole, q.inertia, q.drag_rotational)
        self.cstate = self.ctrl.initial_state(state[:, RATES])
        self.prev = self.cstate
        self.applied: Array | None = None
        self.disturbance = np.asarray(s.uncertainty.torque) if any(s.uncertainty.torque) else None
        self.yaw = np.full(n, math.radians(s.leader.yaw_deg))
        self.thrust = np.full(n, q.hover_thrust)
        self.euler_des = state[:, EULER].copy()
        self.want_sigma = want_sigma
        self.sigma: Array | None = None
        self.sigma_prev: Array | None = None
        self.inputs: RotorInputs | None = None
        from .kernel import HAVE_NUMBA

        self.fast = fast and HAVE_NUMBA
        if self.fast:
            from .outer_kernel import outer_params

            self._prm, self._mats, self._mix, self._mixinv = self._kernel_params()
            self._outer = outer_params(s, s.l1.adaptation_rate)

    @property
    def is_l1(self) -> bool:
        return isinstance(self.ctrl, L1RateController)

    def set_acceleration(self, state: Array, a_des: Array) -> None:
        """New outer-loop command: thrust and desired attitude for a desired acceleration
        (compiled with ``fast``, ``control.cascade.thrust_and_attitude`` otherwise)."""
        if self.fast:
            from .outer_kernel import thrust_attitude

            thrust, euler_des = np.empty(len(state)), np.empty((len(state), 3))
            thrust_attitude(self._outer, np.ascontiguousarray(state, dtype=float),
                            np.ascontiguousarray(a_des, dtype=float), self.yaw, thrust, euler_des)
            self.thrust, self.euler_des = thrust, euler_des
            return
        self.thrust, self.euler_des = thrust_and_attitude(
            a_des, self.yaw, state[:, VEL], state[:, EULER], self.s.vehicle, self.s.control
        )

    def control(self, state: Array) -> RotorInputs:
        """Run the inner loops on ``state``; remember the rotor inputs for :meth:`advance`."""
        q = self.s.vehicle
        rr = rate_reference(state[:, EULER], self.euler_des, self.s.control)
        self.prev = self.cstate
        self.cstate, tau = self.ctrl.update(self.cstate, state[:, RATES], rr, self.dt, self.applied)
        inputs = RotorInputs.from_forces(saturate(allocate(tau, self.thrust, q), q), q)
        self.applied = inputs.torque
        if self.disturbance is not None:
            inputs = dataclasses.replace(inputs, torque=inputs.torque + self.disturbance)
        if self.want_sigma:
            deriv = derivative(state, inputs, q, self.true_inertia)
            self.sigma = true_sigma(self.design, deriv[:, RATES], self.applied)
        self.inputs = inputs
        return inputs

    def advance(self, state: Array) -> Array:
        """One RK4 step with the inputs of the last :meth:`control`."""
        assert self.inputs is not None
        return rk4_step(state, self.inputs, self.s.vehicle, self.true_inertia, self.dt)

    # -- runs of steps ---------------------------------------------------------------------
    def run(self, state: Array, n: int, advance_last: bool = True) -> tuple[Array, StepInfo]:
        """Advance ``n`` physics steps (the last one only controlled if not ``advance_last``)."""
        if self.fast:
            return self._run_fast(state, n, advance_last)
        return self._run_reference(state, n, advance_last)

    def _run_reference(self, state: Array, n: int, advance_last: bool) -> tuple[Array, StepInfo]:
        first = None
        pe = smax = srate = 0.0
        self.want_sigma = True
        for j in range(n):
            prev_theta = getattr(self.cstate, "theta_hat", np.zeros_like(state[:, 0:3]))
            prev_sigma = getattr(self.cstate, "sigma_hat", np.zeros_like(state[:, 0:3]))
            self.control(state)
            xt = self.cstate.x_tilde
            pe = max(pe, float(np.max(np.abs(xt))))
            smax = max(smax, float(np.max(np.linalg.norm(self.sigma, axis=1))))
            if self.sigma_prev is not None:
                srate = max(srate, float(np.max(np.linalg.norm(self.sigma - self.sigma_prev, axis=1))) / self.dt)
            self.sigma_prev = self.sigma
            if j == 0:
                first = (xt.copy(), prev_theta.copy(), prev_sigma.copy(), self.sigma.copy())
            if j < n - 1 or advance_last:
                state = self.advance(state)
        return state, StepInfo(*first, pe, smax, srate)

    def _run_fast(self, state: Array, n: int, advance_last: bool) -> tuple[Array, StepInfo]:
        from ..control.l1 import BaselineState, L1State
        from .kernel import inner_steps

        nv = state.shape[0]
        state = np.ascontiguousarray(state, dtype=float).copy()
        z = np.zeros((nv, 3))
        c = self.cstate
        l1 = self.is_l1
        x_hat = c.x_hat.copy() if l1 else z.copy()
        theta = c.theta_hat.copy() if l1 else z.copy()
        sig_hat = c.sigma_hat.copy() if l1 else z.copy()
        u_f = c.u.copy() if l1 else z.copy()
        tau_prev = c.tau.copy() if l1 else z.copy()
        applied = self.applied.copy() if self.applied is not None else z.copy()
        sigma_prev = self.sigma_prev.copy() if self.sigma_prev is not None else z.copy()
        f_xt, f_th, f_sh, f_sg, last_xt = (z.copy() for _ in range(5))
        dist = self.disturbance if self.disturbance is not None else np.zeros(3)
        pe, smax, srate = inner_steps(
            state, x_hat, theta, sig_hat, u_f, tau_prev, applied, self.applied is not None,
            np.ascontiguousarray(self.thrust, dtype=float), np.ascontiguousarray(self.euler_des),
            self.true_inertia, np.asarray(dist, dtype=float), self._prm, self._mats, self._mix,
            self._mixinv, n, advance_last, l1, f_xt, f_th, f_sh, f_sg, sigma_prev,
            self.sigma_prev is not None, last_xt,
        )
        if l1:
            self.cstate = L1State(x_hat, theta, sig_hat, u_f, last_xt, tau_prev)
        else:
            self.cstate = BaselineState(z.copy())
        self.applied = applied
        self.sigma_prev = sigma_prev
        self.sigma = sigma_prev
        return state, StepInfo(f_xt, f_th, f_sh, f_sg, pe, smax, srate)

    def _kernel_params(self):
        from ..dynamics.quadrotor import mixer_matrix

        s, q, d = self.s, self.s.vehicle, self.design
        c = s.control
        prm = np.array([
            self.dt, q.mass, q.gravity, q.drag_translational, q.drag_rotational, q.rotor_inertia,
            q.thrust_factor, q.arm_length, q.torque_ratio, q.motor_force_min, q.motor_force_max,
            c.attitude_gain, c.yaw_gain, c.max_rate, c.max_angular_accel, s.l1.adaptation_rate,
            s.l1.theta_bound, s.l1.sigma_bound, s.l1.projection_epsilon, *d.omega,
            *d.filter_decay, s.l1.reference_pole,
        ], dtype=float)
        mats = np.ascontiguousarray(np.stack((d.a_m, d.p, d.k_g, d.phi, d.gam)))
        m = mixer_matrix(q)
        return prm, mats, np.ascontiguousarray(m), np.ascontiguousarray(np.linalg.inv(m))
