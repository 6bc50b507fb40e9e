"""Quadrotor model, eq. (1)-(7): mixer, rotations, derivative, RK4, allocation."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import example, given
from laws import RotorInputs, allocate, derivative, mix, rk4_step
from numpy.testing import assert_allclose
from oracle.dynamics import motor_speeds, unmix
from oracle.rotations import (
    body_rates_from_euler_rates,
    body_z_axis,
    euler_rates,
    rotation_matrix,
)
from strategies import (
    attitudes_and_rates,
    euler_angles,
    fast,
    rotor_forces,
    wrenches,
)

from skyflock.dynamics import (
    QuadrotorParams,
    euler_trig,
    hover_state,
    mixer_matrix,
    turned_trig,
)

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing

P = QuadrotorParams()


def _inertia(n: int, params: QuadrotorParams = P) -> np.ndarray:
    return np.tile(params.inertia, (n, 1))


def _hover_forces(n: int) -> np.ndarray:
    return np.full((n, 4), P.mass * P.gravity / 4.0)


# --- parameters / hover -------------------------------------------------------------

def test_default_params_are_table_1():
    """QuadrotorParams defaults are the paper's Table 1 values."""
    got = (P.mass, P.gravity, P.drag_translational, P.drag_rotational, P.drag_factor,
           P.inertia_x, P.inertia_y, P.inertia_z, P.arm_length, P.rotor_inertia)
    want = (0.52, 9.8, 0.95, 0.105, 7.5e-7, 0.0069, 0.0069, 0.0129, 0.205, 3.36e-5)
    assert_allclose(got, want, rtol=0, atol=0)
    assert_allclose(P.hover_thrust, 0.52 * 9.8, rtol=1e-15)
    assert_allclose(P.torque_ratio, 7.5e-7 / 3.13e-5, rtol=1e-15)


@pytest.mark.parametrize("n", [1, 5])
def test_hover_forces_mix_to_weight_and_zero_torque(n):
    """Four rotor forces m g / 4 give thrust m g and zero torques."""
    torque, thrust = mix(_hover_forces(n), P)
    assert torque.shape == (n, 3) and thrust.shape == (n,)
    assert_allclose(thrust, np.full(n, P.mass * P.gravity), rtol=1e-15)
    assert_allclose(torque, np.zeros((n, 3)), atol=1e-12)


@pytest.mark.parametrize("n", [1, 5])
def test_hover_state_derivative_is_zero(n):
    """A level vehicle at rest under hover forces has zero linear and angular acceleration."""
    rng = np.random.default_rng(1)
    state = hover_state(rng.uniform(-5, 5, (n, 3)), yaw=rng.uniform(-3, 3, n))
    inputs = RotorInputs.from_forces(_hover_forces(n), P)
    assert_allclose(inputs.omega_sum, np.zeros(n), atol=1e-12)
    dx = derivative(state, inputs, P, _inertia(n))
    assert_allclose(dx, np.zeros((n, 12)), atol=1e-12)


def test_hover_state_layout():
    """hover_state puts positions in 0:3, yaw in 8 and zeros everywhere else."""
    s = hover_state(np.array([[1.0, 2.0, 3.0]]), yaw=np.array([0.7]))
    want = np.zeros((1, 12))
    want[0, :3] = [1.0, 2.0, 3.0]
    want[0, 8] = 0.7
    assert_allclose(s, want, atol=0)


# --- rotations ----------------------------------------------------------------------

@fast(80)
@given(euler_angles)
def test_rotation_matrix_is_orthonormal(eul):
    """J1 is a proper rotation: R R^T = I and det R = +1."""
    r = rotation_matrix(eul)
    eye = np.broadcast_to(np.eye(3), r.shape)
    assert_allclose(r @ np.swapaxes(r, 1, 2), eye, atol=1e-12)
    assert_allclose(np.linalg.det(r), np.ones(len(eul)), atol=1e-12)


@fast(80)
@given(euler_angles)
def test_rotation_matrix_third_column_is_body_z(eul):
    """The third column of J1 is body_z_axis (the thrust direction)."""
    assert_allclose(rotation_matrix(eul)[:, :, 2], body_z_axis(eul), atol=1e-14)


@fast(50)
@given(euler_angles)
def test_rotation_matrix_is_zyx_product(eul):
    """J1 = Rz(psi) Ry(theta) Rx(phi), built independently."""
    def rx(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rz(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    want = np.array([rz(e[2]) @ ry(e[1]) @ rx(e[0]) for e in eul])
    assert_allclose(rotation_matrix(eul), want, atol=1e-14)


@fast(80)
@given(attitudes_and_rates())
def test_body_rates_from_euler_rates_inverts_euler_rates(data):
    """W^-1 (W v2) = v2 and W (W^-1 eta2_dot) = eta2_dot."""
    eul, rates = data
    back = body_rates_from_euler_rates(eul, euler_rates(eul, rates))
    # W has entries up to 1/cos(89 deg) ~ 57, so round-off scales with it
    assert_allclose(back, rates, rtol=1e-9, atol=1e-9)
    fwd = euler_rates(eul, body_rates_from_euler_rates(eul, rates))
    assert_allclose(fwd, rates, rtol=1e-9, atol=1e-9)


def test_euler_rates_known_value():
    """At roll 90 deg, pitch 0 a body yaw rate r shows up as -pitch rate (theta_dot = -r)."""
    eul = np.array([[np.pi / 2, 0.0, 0.3]])
    got = euler_rates(eul, np.array([[0.0, 0.0, 2.0]]))
    assert_allclose(got, [[0.0, -2.0, 0.0]], atol=1e-15)


# --- mixer -------------------------------------------------------------------------

@fast(80)
@given(rotor_forces(-10.0, 10.0))
def test_unmix_inverts_mix(forces):
    """unmix(mix(f)) = f."""
    tau, u = mix(forces, P)
    assert_allclose(unmix(tau, u, P), forces, rtol=1e-12, atol=1e-12)


@fast(80)
@given(wrenches())
def test_mix_inverts_unmix(w):
    """mix(unmix(tau, u)) = (tau, u)."""
    tau, u = w
    tau2, u2 = mix(unmix(tau, u, P), P)
    assert_allclose(tau2, tau, rtol=1e-12, atol=1e-12)
    assert_allclose(u2, u, rtol=1e-12, atol=1e-12)


def test_mixer_rows_eq_7():
    """Single-rotor forces produce the eq. (7) torques: arm l on roll/pitch, c = d/k on yaw."""
    l_, c = P.arm_length, P.torque_ratio
    tau, u = mix(np.eye(4), P)
    assert_allclose(tau, [[0, l_, c], [l_, 0, -c], [0, -l_, c], [-l_, 0, -c]], atol=1e-15)
    assert_allclose(u, np.ones(4), atol=1e-15)
    assert_allclose(mixer_matrix(P)[2, 0], 7.5e-7 / 3.13e-5, rtol=1e-15)


# --- allocation ---------------------------------------------------------------------

@fast(100)
@given(rotor_forces())
@example(np.array([[3.1, 0.4, 0.1, 0.4]]))  # feasible, yet allocate returns 6 N of thrust
def test_allocate_equals_unmix_inside_limits(forces):
    """For a request whose exact inverse lies within [f_min, f_max], allocate is that inverse."""
    tau, u = mix(forces, P)
    exact = unmix(tau, u, P)
    lo, hi = P.motor_force_min, P.motor_force_max
    feasible = np.all((exact >= lo) & (exact <= hi), axis=1)
    got = allocate(tau, u, P)
    assert_allclose(got[feasible], exact[feasible], atol=1e-9)


@fast(100)
@given(wrenches())
def test_allocate_respects_motor_limits(w):
    """Whatever torque and thrust are asked for, every allocated force lies in [f_min, f_max]."""
    tau, u = w
    got = allocate(tau, u, P)
    lo, hi = P.motor_force_min, P.motor_force_max
    assert np.all(got >= lo - 1e-12) and np.all(got <= hi + 1e-12), got


def test_allocate_keeps_roll_pitch_direction_when_saturated():
    """A roll/pitch request too large for the motors is scaled down with its direction kept."""
    tau = np.array([[3.0, -1.5, 0.0]])
    got = allocate(tau, np.array([P.hover_thrust]), P)
    tau2, _ = mix(got, P)
    assert abs(tau2[0, 0]) < 3.0
    assert_allclose(tau2[0, 1] / tau2[0, 0], -0.5, rtol=1e-12)


# --- translational dynamics: free fall -------------------------------------------------

def _free_fall_exact(t):
    m, g, kt = P.mass, P.gravity, P.drag_translational
    tc = m / kt
    vz = -g * tc * (1.0 - np.exp(-t / tc))
    z = -g * tc * t + g * tc**2 * (1.0 - np.exp(-t / tc))
    return z, vz


@pytest.mark.parametrize("n", [1, 5])
def test_free_fall_matches_closed_form(n):
    """Zero rotor forces: z(t), vz(t) follow v' = -g - (k_t/m) v (RK4, dt = 1e-3, 0.5 s)."""
    state = hover_state(np.zeros((n, 3)))
    inputs = RotorInputs.from_forces(np.zeros((n, 4)), P)
    inertia = _inertia(n)
    dt, steps = 1e-3, 500
    zs, vs = [], []
    for _ in range(steps):
        state = rk4_step(state, inputs, P, inertia, dt)
        zs.append(state[:, 2].copy())
        vs.append(state[:, 5].copy())
    t = dt * np.arange(1, steps + 1)
    z_ex, v_ex = _free_fall_exact(t)
    assert_allclose(np.array(zs), np.tile(z_ex[:, None], (1, n)), rtol=1e-6)
    assert_allclose(np.array(vs), np.tile(v_ex[:, None], (1, n)), rtol=1e-6)
    # nothing else moves
    assert_allclose(state[:, [0, 1, 3, 4]], 0.0, atol=0)
    assert_allclose(state[:, 6:], 0.0, atol=0)


def test_free_fall_terminal_velocity():
    """After 20 s of free fall vz = -m g / k_t within 1e-6 relative."""
    state = hover_state(np.zeros((1, 3)))
    inputs = RotorInputs.from_forces(np.zeros((1, 4)), P)
    dt = 0.05  # RK4's fixed point of this linear ODE is the exact terminal velocity
    for _ in range(400):
        state = rk4_step(state, inputs, P, _inertia(1), dt)
    assert_allclose(state[0, 5], -P.mass * P.gravity / P.drag_translational, rtol=1e-6)


# --- RK4 order -------------------------------------------------------------------------

def test_rk4_is_fourth_order_on_tumbling_vehicle():
    """The RK4 error against a fine-step reference shrinks ~16x per halving of dt."""
    f = np.array([[1.9, 0.6, 1.1, 1.6]])  # unequal: roll, pitch and yaw torques, gyro Omega != 0
    inputs = RotorInputs.from_forces(f, P)
    s0 = np.zeros((1, 12))
    s0[0, 3:6] = [1.0, -0.5, 2.0]
    s0[0, 6:9] = [0.3, -0.2, 0.5]
    s0[0, 9:12] = [4.0, -3.0, 6.0]
    t_end = 0.4

    def run(dt):
        s = s0.copy()
        for _ in range(round(t_end / dt)):
            s = rk4_step(s, inputs, P, _inertia(1), dt)
        return s

    ref = run(t_end / 1600)
    errs = [np.max(np.abs(run(dt) - ref)) for dt in (0.04, 0.02, 0.01)]
    assert errs[-1] > 1e-9  # well above the reference's own error and round-off
    for coarse, fine in itertools.pairwise(errs):
        assert 10.0 < coarse / fine < 22.0, errs


# --- rotational dynamics, eq. (5) ------------------------------------------------------

def _eq5(rates, inertia, forces, params):
    """I^-1 (-(v2 x I v2) - I_R (v2 x e3) Omega - k_r v2 + tau), written independently."""
    tau, _ = mix(forces, params)
    om = np.sqrt(forces / params.thrust_factor)
    omega = om[:, 0] - om[:, 1] + om[:, 2] - om[:, 3]
    e3 = np.array([0.0, 0.0, 1.0])
    gyro = params.rotor_inertia * np.cross(rates, e3) * omega[:, None]
    drag = params.drag_rotational * rates
    return (-np.cross(rates, inertia * rates) - gyro - drag + tau) / inertia


def test_pure_yaw_rate_with_unequal_rotors():
    """Pure yaw rate, unequal rotor speeds: angular acceleration is eq. (5); no gyro term."""
    forces = np.array([[1.6, 1.0, 1.4, 1.1]])
    inputs = RotorInputs.from_forces(forces, P)
    assert abs(inputs.omega_sum[0]) > 10.0  # rotor speeds really are unequal
    state = hover_state(np.zeros((1, 3)))
    state[0, 11] = 2.5
    dx = derivative(state, inputs, P, _inertia(1))
    assert_allclose(dx[:, 9:], _eq5(state[:, 9:], _inertia(1), forces, P), rtol=1e-12, atol=1e-12)
    tau, _ = mix(forces, P)
    want_r = (tau[0, 2] - P.drag_rotational * 2.5) / P.inertia_z
    assert_allclose(dx[0, 11], want_r, rtol=1e-12)


@pytest.mark.parametrize("inertia_row", [(0.0069, 0.0069, 0.0129), (0.0069, 0.0101, 0.0129)])
def test_gyroscopic_terms_match_eq5(inertia_row):
    """Roll, pitch and yaw rates, unequal rotors: derivative's angular accelerations are eq. (5)."""
    rng = np.random.default_rng(7)
    n = 6
    forces = rng.uniform(0.3, 3.5, (n, 4))
    rates = rng.uniform(-6.0, 6.0, (n, 3))
    inertia = np.tile(np.array(inertia_row), (n, 1))
    state = hover_state(np.zeros((n, 3)))
    state[:, 9:] = rates
    state[:, 6:9] = rng.uniform(-0.5, 0.5, (n, 3))
    dx = derivative(state, RotorInputs.from_forces(forces, P), P, inertia)
    want = _eq5(rates, inertia, forces, P)
    assert_allclose(dx[:, 9:], want, rtol=1e-12, atol=1e-12)
    # the rotor gyro term is not negligible here, so the check exercises it
    zero_ir = QuadrotorParams(rotor_inertia=0.0)
    no_gyro = derivative(state, RotorInputs.from_forces(forces, zero_ir), zero_ir, inertia)
    assert np.max(np.abs(no_gyro[:, 9:11] - dx[:, 9:11])) > 1e-2


def test_translational_acceleration_is_thrust_along_body_z():
    """Eq. (1): v' = -g e3 + (u/m) J1 e3 - (k_t/m) v for a tilted, moving vehicle."""
    rng = np.random.default_rng(3)
    n = 4
    state = np.zeros((n, 12))
    state[:, 3:6] = rng.uniform(-3, 3, (n, 3))
    state[:, 6:9] = rng.uniform(-0.8, 0.8, (n, 3))
    state[:, 9:] = rng.uniform(-2, 2, (n, 3))
    forces = rng.uniform(0.5, 3.0, (n, 4))
    inputs = RotorInputs.from_forces(forces, P)
    dx = derivative(state, inputs, P, _inertia(n))
    _, u = mix(forces, P)
    want = (u / P.mass)[:, None] * body_z_axis(state[:, 6:9]) - (
        P.drag_translational / P.mass
    ) * state[:, 3:6]
    want[:, 2] -= P.gravity
    assert_allclose(dx[:, 3:6], want, rtol=1e-12, atol=1e-12)
    assert_allclose(dx[:, 0:3], state[:, 3:6], atol=0)
    assert_allclose(dx[:, 6:9], euler_rates(state[:, 6:9], state[:, 9:]), rtol=1e-12, atol=1e-12)


def test_motor_speeds_from_forces():
    """Omega_i = sqrt(f_i / k); negative forces count as zero."""
    got = motor_speeds(np.array([[P.thrust_factor * 400.0**2, 0.0, -1.0, 4.0]]), P)
    assert_allclose(got, [[400.0, 0.0, 0.0, np.sqrt(4.0 / P.thrust_factor)]], rtol=1e-14)


# --- one vehicle and five identical vehicles ---------------------------------------------

def test_single_and_identical_swarm_agree():
    """N = 1 and N = 5 identical rows agree for mix, unmix, allocate, derivative and rk4."""
    f1 = np.array([[1.9, 0.6, 1.1, 1.6]])
    f5 = np.tile(f1, (5, 1))
    s1 = np.array([[0.1, 0.2, 3.0, 1.0, -0.5, 0.2, 0.3, -0.2, 0.5, 1.0, -2.0, 0.7]])
    s5 = np.tile(s1, (5, 1))
    t1, u1 = mix(f1, P)
    t5, u5 = mix(f5, P)
    assert_allclose(t5, np.tile(t1, (5, 1)), atol=0)
    assert_allclose(u5, np.tile(u1, 5), atol=0)
    assert_allclose(unmix(t5, u5, P), np.tile(unmix(t1, u1, P), (5, 1)), atol=0)
    assert_allclose(allocate(t5, u5, P), np.tile(allocate(t1, u1, P), (5, 1)), atol=0)
    i1, i5 = RotorInputs.from_forces(f1, P), RotorInputs.from_forces(f5, P)
    d1 = derivative(s1, i1, P, _inertia(1))
    assert np.max(np.abs(d1)) > 1.0
    assert_allclose(derivative(s5, i5, P, _inertia(5)), np.tile(d1, (5, 1)), atol=0)
    r1 = rk4_step(s1, i1, P, _inertia(1), 0.01)
    assert_allclose(rk4_step(s5, i5, P, _inertia(5), 0.01), np.tile(r1, (5, 1)), atol=0)


def test_fast_inner_loop_matches_numpy_reference() -> None:
    """The compiled inner loop and the NumPy oracle agree to 1e-9 over 2,000 steps."""
    from oracle.stepper import InnerLoop as ReferenceLoop

    from skyflock.jit import HAVE_NUMBA
    from skyflock.scenarios import load
    from skyflock.sim.inner_loop import InnerLoop
    from skyflock.sim.setup import build_trajectory, initial_state

    assert HAVE_NUMBA
    cases = [[], ["control.rate_controller='baseline'"],
             ["uncertainty.inertia=1.0", "uncertainty.torque=[0.05, 0.03, 0.01]"]]
    for over in cases:
        s = load("paper-fig3", over)
        x0 = initial_state(s, build_trajectory(s.leader))
        ref, fast = ReferenceLoop(s, x0), InnerLoop(s, x0)
        xa, xb = x0.copy(), x0.copy()
        rng = np.random.default_rng(3)
        for _ in range(200):
            acc = rng.normal(size=(len(x0), 3)) * 3.0  # saturating commands included
            ref.set_acceleration(xa, acc)
            fast.set_acceleration(xb, acc)
            xa, ia = ref.run(xa, 10)
            xb, ib = fast.run(xb, 10)
            np.testing.assert_allclose(xb, xa, rtol=0, atol=1e-9)
            np.testing.assert_allclose(ib.first_x_tilde, ia.first_x_tilde, rtol=0, atol=1e-9)
            # sigma includes the adaptive torque, where Gamma dt = 1000 turns 1e-12 rounding
            # differences of the prediction error into ~1e-9 relative ones: compare at 1e-7
            np.testing.assert_allclose(ib.first_sigma, ia.first_sigma, rtol=1e-7, atol=1e-7)
            assert abs(ib.pe_max - ia.pe_max) <= 1e-9
        if ref.is_l1:
            for name in ("x_hat", "u", "tau"):
                np.testing.assert_allclose(getattr(fast.cstate, name), getattr(ref.cstate, name),
                                           rtol=1e-9, atol=1e-9)
            for name in ("theta_hat", "sigma_hat"):  # the same Gamma amplification
                np.testing.assert_allclose(getattr(fast.cstate, name), getattr(ref.cstate, name),
                                           rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize("scale", [1e-9, 1e-3, 0.049, 0.051, 0.5, 3.0])
def test_turned_trig_is_the_sine_and_cosine_of_the_turned_angles(scale: float) -> None:
    """An RK4 stage's sines and cosines, from the step's own turned by the stage's increment
    (series below SMALL_TURN, libm above), agree with libm's of the sum to a few roundings."""
    rng = np.random.default_rng(7)
    angles = rng.uniform(-np.pi, np.pi, (200, 3))
    turns = rng.uniform(-scale, scale, (200, 3))
    for a, d in zip(angles, turns, strict=True):
        x = np.zeros(12)
        x[6:9] = a
        got = np.array(turned_trig(euler_trig(x), d[0], d[1], d[2]))
        want = np.array([f(a[i] + d[i]) for i in range(3) for f in (np.cos, np.sin)])
        assert_allclose(got, want, rtol=0, atol=2e-15)
