"""The physics-rate loop: attitude loop -> rate controller -> allocation -> RK4, N vehicles.

:func:`inner_steps` advances the swarm by n physics steps, vehicle by vehicle, calling the
laws of the role folders (``control.cascade.rate_reference``, ``control.l1.l1_update`` or
``baseline_update``, ``control.allocation.allocate``, ``dynamics.quadrotor.mix``,
``derivative`` and ``rk4_step``); it only iterates, keeps the buffers and the diagnostics
of the L1 bound (prediction error, true sigma(t) and its rate). With ``[sensors]`` the
controllers read the estimate (``InnerBuffers.est``) where they read the state: the IMU
(``dynamics.sensors``) reads each step's start, the filters (``control.estimation``) advance
with it and correct at each source sample. With ``[energy]`` the electrical power of the
forces the motors give, at the true state's airspeed, is drawn from each vehicle's pack
(``dynamics.energy``, ``dynamics.battery``) at every physics step. :class:`InnerLoop` holds
the parameters and buffers for a caller that runs a few steps at a time (the agents, the
tests); the whole-swarm simulation calls :func:`inner_steps` from its compiled tick loop.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..control.allocation import allocate
from ..control.cascade import (
    CascadeGains,
    attitude_error,
    cascade_gains,
    rate_reference,
    thrust_attitude,
)
from ..control.estimation import (
    EstimatorGains,
    estimate_correct,
    estimate_predict,
    estimator_gains,
)
from ..control.l1 import (
    BaselineGains,
    BaselineState,
    L1Design,
    L1Gains,
    L1State,
    L1Vehicle,
    baseline_gains,
    baseline_update,
    design,
    initial_state,
    l1_gains,
    l1_update,
    lyapunov_value,
    true_sigma,
)
from ..control.pid import PidGains, PidState, PidVehicle, pid_gains, pid_initial_state, pid_update
from ..control.plugins import rate_law
from ..dynamics.battery import BatteryModel, battery_model, battery_rows, battery_step
from ..dynamics.energy import EnergyModel, axial_speed, electrical_power, energy_model
from ..dynamics.motors import MotorModel, fault_table, motor_forces, motor_model
from ..dynamics.quadrotor import (
    EULER,
    RATES,
    QuadrotorModel,
    derivative_at,
    euler_trig,
    mix,
    model,
    rk4_step,
)
from ..dynamics.sensors import (
    IMU_STATES,
    SensorModel,
    imu_sample,
    initial_biases,
    sensor_model,
    sensor_rng,
    source_sample,
)
from ..dynamics.wind import WindModel, initial_gusts, rng_states, wind_model, wind_step
from ..jit import boxed, entry, njit, prange, typed_list
from ..plugins import is_spec
from ..scenarios.model import Scenario
from ..vec3 import ZERO, Vec3, add, dot, row, store, store_row, sub, vec

Array = NDArray[np.float64]
RATE_L1, RATE_BASELINE, RATE_PID, RATE_USER = 0, 1, 2, 3
RATE_LAWS = {"l1": RATE_L1, "baseline": RATE_BASELINE, "pid": RATE_PID}
F_APPLIED, F_SIGMA_PREV, F_BAD_TORQUE = range(3)  # the flags: see InnerBuffers
E_POS, E_VEL, E_ATT, E_COUNT = range(4)  # the estimation error sums: see InnerBuffers
SCRATCH_PAD = 16  # [doubles] two cache lines
THREAD_CHUNKS = 64  # runs of consecutive vehicles the threads share out (inner_steps_threads)


class NoUserLaw(NamedTuple):
    """The gains and the state of a run without a user rate controller."""

    unused: float


@njit(cache=True, inline="always")
def user_rate_update(g, s, rates, rate_ref, applied, has_applied):
    """Stands for a user's ``RateLaw.update`` in this module's loop (never called there); the
    loop compiled for a user law (``sim/plugins.py``) has the law's update in its place."""
    return s, (0.0, 0.0, 0.0)


class InnerParams(NamedTuple):
    """Everything the physics-rate loop reads and never changes."""

    quad: QuadrotorModel  # the vehicle the controller knows (Table 1)
    cascade: CascadeGains  # attitude loop gains and limits
    l1: L1Gains  # L1 design (its omega = I_M^-1 also defines sigma(t) for the baseline)
    baseline: BaselineGains  # the non-adaptive rate loop
    pid: PidGains  # the PID rate loop
    rate_law: int  # the rate controller: RATE_L1, RATE_BASELINE, RATE_PID or RATE_USER
    use_l1: bool  # rate_law == RATE_L1 (the L1 diagnostics are recorded)
    disturbance: Vec3  # unmodelled body torque added to the rotors' [N m]
    dt: float  # physics step [s]
    wind: WindModel  # mean wind and gusts (dynamics/wind.py)
    motors: MotorModel  # motor lag and faults (dynamics/motors.py)
    motors_on: bool  # a lag or a fault: the motors' forces differ from the commands
    sensors: SensorModel  # IMU and position source (dynamics/sensors.py); off: ideal
    estimator: EstimatorGains  # the filters the controllers fly on (control/estimation.py)
    energy: EnergyModel  # rotor power (dynamics/energy.py); energy.on: integrated
    battery: BatteryModel  # the pack (dynamics/battery.py)


class InnerBuffers(NamedTuple):
    """The swarm's physics-rate state and commands (arrays updated in place). The state of a
    feature that is off has no rows (:func:`inner_buffers`): gust, rng (no turbulence);
    motor, fault_step, fault_eff (no lag, no fault); est to est_err (no sensors); pid (another
    rate law); battery (energy off)."""

    state: Array  # (N, 12) see dynamics.quadrotor
    inertia: Array  # (N, 3) true inertia [kg m^2]
    thrust: Array  # (N,) collective thrust command [N]
    euler_des: Array  # (N, 3) desired attitude [rad]
    ctrl: L1State  # the L1 state (unused by the others, whose x_tilde stays 0)
    pid: PidState  # the PID state (unused by the others)
    applied: Array  # (N, 3) torque the rotors produced at the last step [N m]
    sigma_prev: Array  # (N, 3) true sigma(t) at the last step [rad/s^2]
    flags: NDArray[np.int64]  # (3,) a step has run (applied is valid), sigma_prev is valid,
    #                           1 + the vehicle whose user rate law gave a non-finite torque
    first_x_tilde: Array  # (N, 3) prediction error at the first step of a call [rad/s]
    first_theta: Array  # (N, 3) thetahat before the first step's update
    first_sigma_hat: Array  # (N, 3) sigmahat before the first step's update
    first_sigma: Array  # (N, 3) true sigma(t) at the first step
    gust: Array  # (N, 5) each vehicle's gust filter states (dynamics/wind.py)
    rng: NDArray[np.uint64]  # (N,) each vehicle's noise generator state
    motor: Array  # (N, 4) each rotor's force reached by its lag [N]
    fault_step: NDArray[np.int64]  # (N, 4) physics step from which a motor is faulty
    fault_eff: Array  # (N, 4) its effectiveness from then on
    clock: NDArray[np.int64]  # (1,) physics steps integrated since t = 0
    est: Array  # (N, 12) the state estimate the controllers see (sensors on)
    bias_hat: Array  # (N, 3) the gyro bias estimate [rad/s]
    imu: Array  # (N, 6) the held IMU sample: gyro [rad/s], accelerometer [m/s^2] (body)
    sensor_bias: Array  # (N, 6) the true gyro and accelerometer biases
    sensor_rng: NDArray[np.uint64]  # (N,) each vehicle's sensor noise generator state
    est_err: Array  # (N, 4) each vehicle's sums over its steps of |p^ - p|^2, |v^ - v|^2,
    #                 |eta2^ - eta2|^2 (wrapped), and their count
    battery: Array  # (N, BATTERY_COLUMNS) each pack's state and sample (dynamics/battery.py)


def user_law(s: Scenario) -> tuple[Any, Any]:
    """(law, gains) of the scenario's user rate controller, or (None, NoUserLaw)."""
    if not is_spec(s.control.rate_controller):
        return None, NoUserLaw(0.0)
    return rate_law(s.control.rate_controller, dict(s.rate_params), s.vehicle,
                    1.0 / s.physics.rate)


def inner_params(s: Scenario) -> InnerParams:
    q = s.vehicle
    dt = 1.0 / s.physics.rate
    law, _ = user_law(s)
    motors = motor_model(s.motors, s.faults.motor, dt)
    return InnerParams(
        quad=model(q), cascade=cascade_gains(s.control),
        l1=l1_gains(design(s.l1, q.inertia, dt)),
        baseline=baseline_gains(s.l1.reference_pole, q.inertia, q.drag_rotational),
        pid=pid_gains(s.pid, q.inertia, dt),
        rate_law=RATE_USER if law is not None else RATE_LAWS[s.control.rate_controller],
        use_l1=s.control.rate_controller == "l1",
        disturbance=tuple(float(t) for t in s.uncertainty.torque), dt=dt,  # type: ignore[arg-type]
        wind=wind_model(s.wind, s.ground.height), motors=motors,
        motors_on=_motors_on(motors),
        sensors=sensor_model(s.sensors, s.physics.rate, q.gravity),
        estimator=estimator_gains(s.sensors, s.physics.rate, q.gravity),
        energy=energy_model(s.energy), battery=battery_model(s.battery),
    )


def _motors_on(m: MotorModel) -> bool:
    """A lag or a fault: the motors' forces differ from the commands."""
    return m.lag > 0.0 or m.faulty


def _rows_on(s: Scenario, n: int) -> tuple[int, int, int, int, int]:
    """The rows each feature's per-vehicle state needs: n where it is on, else 0 (a feature
    that is off keeps none; its arrays are empty and never read). (gusts, motors, sensors,
    PID, energy)."""
    motors = motor_model(s.motors, s.faults.motor, 1.0 / s.physics.rate)
    ng, nm = (n if s.wind.turbulent else 0), (n if _motors_on(motors) else 0)
    ns, ne = (n if s.sensors.enabled else 0), (n if s.energy.enabled else 0)
    return ng, nm, ns, (n if s.control.rate_controller == "pid" else 0), ne


def inner_buffers(s: Scenario, state: Array, first_id: int = 0) -> InnerBuffers:
    """Buffers for the swarm ``state`` (N, 12) at hover thrust and its current attitude; its
    rows are the vehicles ``first_id``, ``first_id + 1``, ... (their gusts and faults). The
    state of a feature that is off (gusts, motor lag and faults, sensors, the PID, energy)
    has no rows."""
    n = state.shape[0]
    z = np.zeros((n, 3))
    ids = np.arange(first_id, first_id + n, dtype=np.int64)
    ng, nm, ns, npid, ne = _rows_on(s, n)
    # each vehicle's streams (NumPy's SeedSequence, 10-20 us a vehicle: 4.5 s for 100,000),
    # drawn only for what uses them
    rng = rng_states(s.wind.seed, ids) if ng else np.zeros(0, dtype=np.uint64)
    fault_step, fault_eff = fault_table(s.faults.motor, ids[:nm], 1.0 / s.physics.rate)
    srng = sensor_rng(s.sensors.seed, ids) if ns else np.zeros(0, dtype=np.uint64)
    return InnerBuffers(
        state=np.array(state, dtype=float), inertia=np.tile(
            s.vehicle.inertia * (1.0 + s.uncertainty.inertia), (n, 1)),
        thrust=np.full(n, s.vehicle.hover_thrust), euler_des=np.array(state[:, EULER]),
        ctrl=initial_state(state[:, RATES]), pid=pid_initial_state(state[:npid, RATES]),
        applied=z.copy(), sigma_prev=z.copy(),
        flags=np.zeros(3, dtype=np.int64), first_x_tilde=z.copy(), first_theta=z.copy(),
        first_sigma_hat=z.copy(), first_sigma=z.copy(), gust=initial_gusts(s.wind, rng),
        rng=rng, motor=np.full((nm, 4), s.vehicle.hover_thrust / 4.0), fault_step=fault_step,
        fault_eff=fault_eff, clock=np.zeros(1, dtype=np.int64),
        est=np.array(state[:ns], dtype=float), bias_hat=np.zeros((ns, 3)),
        imu=np.zeros((ns, IMU_STATES)), sensor_bias=initial_biases(s.sensors, srng),
        sensor_rng=srng, est_err=np.zeros((ns, 4)), battery=battery_rows(s.battery, ne),
    )


def user_rate(s: Scenario, state: Array) -> tuple[Any, Any]:
    """(gains, per-vehicle states) of the scenario's user rate controller for the swarm
    ``state`` (N, 12): the states in a ``numba.typed.List``; without a user law (NoUserLaw,
    one unused float), which types the loop's never-taken branch.

    They travel apart from InnerParams and InnerBuffers, and only into the copies of the loops
    compiled for the law (``sim/plugins.py``): Numba's cache index of a built-in function
    names every type it was compiled for, and an index naming a user's module could not be
    read where that module is not importable."""
    law, gains = user_law(s)
    if law is None:
        return gains, np.zeros(1)
    return gains, typed_list([law.initial(gains, (float(r[9]), float(r[10]), float(r[11])))
                              for r in state])


@njit(cache=True, inline="always")
def _read_l1(x_hat, theta, sigma, u, x_tilde, tau, v):
    return L1Vehicle(row(x_hat, v), row(theta, v), row(sigma, v), row(u, v), row(x_tilde, v),
                     row(tau, v))


@njit(cache=True, inline="always")
def _write_l1(x_hat, theta, sigma, u, x_tilde, tau, v, s):
    store_row(x_hat, v, s.x_hat)
    store_row(theta, v, s.theta_hat)
    store_row(sigma, v, s.sigma_hat)
    store_row(u, v, s.u)
    store_row(x_tilde, v, s.x_tilde)
    store_row(tau, v, s.tau)


@njit(cache=True, inline="always")
def _sigma_terms(g, k1, applied, sigma_prev, v, first, has_prev, first_sigma):
    """True sigma(t) at this step: (|sigma|, |d sigma/dt| or -1 without a previous one)."""
    sigma = true_sigma(g, (k1[9], k1[10], k1[11]), applied)
    d = sub(sigma, row(sigma_prev, v))
    rate = math.sqrt(dot(d, d)) / g.dt if has_prev else -1.0
    store_row(sigma_prev, v, sigma)
    if first:
        store_row(first_sigma, v, sigma)
    return math.sqrt(dot(sigma, sigma)), rate


@njit(cache=True, inline="always")
def _read_pid(integral, accel, rate_prev, tau, v):
    return PidVehicle(row(integral, v), row(accel, v), row(rate_prev, v), row(tau, v))


@njit(cache=True, inline="always")
def _write_pid(integral, accel, rate_prev, tau, v, s):
    store_row(integral, v, s.integral)
    store_row(accel, v, s.accel)
    store_row(rate_prev, v, s.rate_prev)
    store_row(tau, v, s.tau)


@njit(cache=True, inline="always")
def _finite3(t):
    return math.isfinite(t[0]) and math.isfinite(t[1]) and math.isfinite(t[2])


@njit(cache=True, inline="always")
def _first_terms(l1, x_tilde, first_xt, first_th, first_sh, v):
    """The first step's prediction error (L1: this step's; the others have no predictor,
    x~ = 0, and no estimates)."""
    store_row(first_xt, v, row(x_tilde, v) if l1 else ZERO)
    if not l1:
        store_row(first_th, v, ZERO)
        store_row(first_sh, v, ZERO)


@njit(cache=True, inline="always")
def _sense_correct(p, x, rng, est, bias_hat, est_err, v, clock):
    """After the step to physics step ``clock``: vehicle v's source reads its state ``x``
    if a sample is due, its estimate is corrected, and its error sums ``est_err[v]`` grow."""
    if clock % p.sensors.source_div == 0:
        pos, vel, att = source_sample(p.sensors, x, rng, v)
        estimate_correct(p.estimator, est, bias_hat, v, pos, vel, att)
    e, err, sp, sv, sa = est[v], est_err[v], 0.0, 0.0, 0.0
    for a in range(3):
        dp, dv = e[a] - x[a], e[3 + a] - x[3 + a]
        da = (e[6 + a] - x[6 + a] + math.pi) % (2.0 * math.pi) - math.pi
        sp, sv, sa = sp + dp * dp, sv + dv * dv, sa + da * da
    err[E_POS] += sp
    err[E_VEL] += sv
    err[E_ATT] += sa
    err[E_COUNT] += 1.0


@njit(cache=True)
def _scratch():
    """The laws' scratch (the state x (12,), k1 (12,), work (4, 12)), aliasing no input, in
    one buffer padded by SCRATCH_PAD doubles on each side: another thread's scratch,
    allocated just before or after, never shares a cache line with it (that measured as
    slow as one thread)."""
    buf = np.empty(2 * SCRATCH_PAD + 72)
    x = buf[SCRATCH_PAD:SCRATCH_PAD + 12]
    k1 = buf[SCRATCH_PAD + 12:SCRATCH_PAD + 24]
    work = buf[SCRATCH_PAD + 24:SCRATCH_PAD + 72].reshape((4, 12))
    return x, k1, work


# long: the physics steps of a run of vehicles (controller on the estimate, allocation,
# motors, wind, energy, RK4, sensors) in one loop, every array taken out of the records once
# at its top (see the docstring)
@njit(cache=True)
def vehicles_steps(p, b, rate_user, vehicles, n_steps, advance_last, start, out):
    """The ``n_steps`` physics steps of each vehicle v in ``range(*vehicles)``, one vehicle
    after the other (the last step only controlled, not integrated, unless
    ``advance_last``). ``start`` = (a step has run before, sigma_prev holds the last step's,
    the physics step ``clock``) at the first; ``out`` = (diag (N, 3): each vehicle's largest
    |x~|_inf [rad/s], |sigma| [rad/s^2] and |d sigma/dt| [rad/s^3] of the steps; stopped
    (N,): the step at which its user rate law gave a non-finite torque (it stops there),
    else ``n_steps``).

    The records' arrays are taken out once, here, for the whole run of vehicles: an array
    read out of a tuple inside the loop is reference-counted at every use, which measured
    ten times slower (and with threads, every count is an atomic operation on a cache line
    both cores share).
    """
    state, inertia, thrust, euler_des = b.state, b.inertia, b.thrust, b.euler_des
    applied, sigma_prev = b.applied, b.sigma_prev
    x_hat, theta, sigma, u, x_tilde, tau_l1 = b.ctrl
    integral, accel, rate_prev, tau_pid = b.pid
    user_gains, user = rate_user
    first_xt, first_th, first_sh, first_sg = (b.first_x_tilde, b.first_theta,
                                              b.first_sigma_hat, b.first_sigma)
    gust, rng, motor, fault_step, fault_eff = b.gust, b.rng, b.motor, b.fault_step, b.fault_eff
    est, bias_hat, imu, sbias, srng = b.est, b.bias_hat, b.imu, b.sensor_bias, b.sensor_rng
    sensing, battery, est_err = p.sensors.on, b.battery, b.est_err
    had_applied, had_sigma, clock = start
    diags, stopped = out
    x, k1, work = _scratch()
    for v in range(vehicles[0], vehicles[1]):
        # x is the thread's scratch row, written back after the steps, and the diagnostics
        # are scalars: a view of a swarm array counts a reference on the array at each use,
        # and with threads those counts are atomic operations on one cache line both cores
        # write (measured as slow as one thread)
        x[:] = state[v]
        stopped[v] = n_steps
        pe_max = sig_max = sig_rate_max = 0.0
        seen = est[v] if sensing else x  # what the controllers know of the state
        for step in range(n_steps):
            first, has_applied = step == 0, had_applied or step > 0
            integrate = advance_last or step < n_steps - 1
            applied_v, rates = row(applied, v), (seen[9], seen[10], seen[11])
            tx = euler_trig(x)  # the model's and, without sensors, the controller's
            rr = rate_reference(seen, euler_trig(seen) if sensing else tx, row(euler_des, v),
                                p.cascade)
            if p.rate_law == RATE_L1:
                if first:
                    store_row(first_th, v, row(theta, v))
                    store_row(first_sh, v, row(sigma, v))
                c, tau = l1_update(p.l1, _read_l1(x_hat, theta, sigma, u, x_tilde, tau_l1, v),
                                   rates, rr, applied_v, has_applied)
                _write_l1(x_hat, theta, sigma, u, x_tilde, tau_l1, v, c)
                pe_max = max(pe_max, abs(c.x_tilde[0]), abs(c.x_tilde[1]), abs(c.x_tilde[2]))
            elif p.rate_law == RATE_PID:
                pc, tau = pid_update(p.pid, _read_pid(integral, accel, rate_prev, tau_pid, v),
                                     rates, rr, applied_v, has_applied)
                _write_pid(integral, accel, rate_prev, tau_pid, v, pc)
            elif p.rate_law == RATE_USER:
                us, tau = user_rate_update(user_gains, user[v], rates, rr, applied_v, has_applied)
                user[v] = us
                if not _finite3(tau):
                    stopped[v] = step  # stop here: the run says which and when
                    break
            else:
                tau = baseline_update(p.baseline, rates, rr)
            if first:
                _first_terms(p.rate_law == RATE_L1, x_tilde, first_xt, first_th, first_sh, v)
            cmd = allocate(tau, thrust[v], p.quad)
            applied_v, thr, om = mix(cmd, p.quad)  # what the controller knows it asked
            store_row(applied, v, applied_v)
            given, forces = applied_v, cmd
            if p.motors_on:  # what the motors give
                forces = motor_forces(p.motors, cmd, motor, v, clock + step, fault_step, fault_eff,
                                      integrate)
                given, thr, om = mix(forces, p.quad)
            torque, iv = add(given, p.disturbance), row(inertia, v)
            wind = wind_step(p.wind, gust, rng, v, x, p.dt, integrate)  # gusts advanced
            if p.energy.on:  # the power of the forces given, drawn from the pack
                power = electrical_power(p.energy, forces, axial_speed(x, wind))
                battery_step(p.battery, battery, v, power, p.dt, integrate, first)
            derivative_at(x, tx, thr, torque, om, iv, wind, p.quad, k1)
            sn, dn = _sigma_terms(p.l1, k1, applied_v, sigma_prev, v, first, had_sigma or not first,
                                  first_sg)
            sig_max, sig_rate_max = max(sig_max, sn), max(sig_rate_max, dn)
            if integrate:
                if sensing:  # the IMU reads the step's start, the estimate moves with it
                    if (clock + step) % p.sensors.imu_div == 0:
                        imu_sample(p.sensors, x, (k1[3], k1[4], k1[5]), sbias, imu, srng, v)
                    estimate_predict(p.estimator, est, bias_hat, imu, v)
                rk4_step(x, tx, k1, thr, torque, om, iv, wind, p.quad, p.dt, work)
                if sensing:
                    _sense_correct(p, x, srng, est, bias_hat, est_err, v, clock + step + 1)
        state[v] = x
        diags[v, 0], diags[v, 1], diags[v, 2] = pe_max, sig_max, sig_rate_max


@njit(cache=True)
def _steps_start(b):
    """Per-vehicle scratch of a call of :func:`inner_steps`: the diagnostics (N, 3), the
    step each vehicle stopped at (N,), and the ``start`` of :func:`vehicles_steps`."""
    n = b.state.shape[0]
    start = (b.flags[F_APPLIED] != 0, b.flags[F_SIGMA_PREV] != 0, b.clock[0])
    return np.zeros((n, 3)), np.empty(n, dtype=np.int64), start


@njit(cache=True)
def _steps_end(b, n_steps, advance_last, diag, stopped):
    """After every vehicle's steps: the flags and clock advance, a user law's non-finite
    torque is reported (the vehicle that gave one first, at the earliest step), and the
    call's largest |x~|_inf, |sigma| and |d sigma/dt| are returned."""
    b.flags[F_APPLIED] = 1
    b.flags[F_SIGMA_PREV] = 1
    b.clock[0] += n_steps if advance_last else n_steps - 1
    first = n_steps
    for v in range(stopped.shape[0]):
        if stopped[v] < first:
            first = stopped[v]
            b.flags[F_BAD_TORQUE] = v + 1  # the run stops here and says which and when
    if stopped.shape[0] == 0:
        return 0.0, 0.0, 0.0
    return diag[:, 0].max(), diag[:, 1].max(), diag[:, 2].max()


@njit(cache=True)
def inner_steps(p, b, rate_user, n_steps, advance_last):
    """Advance the swarm by ``n_steps`` physics steps (the last one only controlled, not
    integrated, unless ``advance_last``) on one thread; returns the largest |x~|_inf
    [rad/s], |sigma| [rad/s^2] and |d sigma/dt| [rad/s^3] of the steps. ``rate_user``:
    (gains, states) of a user rate controller (``user_rate``).

    Between two outer ticks the vehicles are independent: each runs its steps alone
    (:func:`vehicles_steps`) and writes only its own rows, so :func:`inner_steps_threads`,
    the same loop spread over threads, gives the same states bit for bit.
    """
    diag, stopped, start = _steps_start(b)
    vehicles_steps(p, b, rate_user, (0, stopped.shape[0]), n_steps, advance_last, start,
                    (diag, stopped))
    return _steps_end(b, n_steps, advance_last, diag, stopped)


@njit(cache=False, parallel=True)  # parallel: not cached (skyflock.jit)
def inner_steps_threads(p, b, rate_user, n_steps, advance_last):
    """:func:`inner_steps` with the vehicles spread over Numba's threads (``prange``), in
    THREAD_CHUNKS runs of consecutive vehicles."""
    diag, stopped, start = _steps_start(b)
    # a parallel loop cannot take records nested in records (Numba 0.68 refuses them as
    # arguments of the threads' function): it takes them boxed in one-item typed lists
    pb, bb, ub = boxed(p), boxed(b), boxed(rate_user)
    n = stopped.shape[0]
    chunks = min(n, THREAD_CHUNKS)
    for c in prange(chunks):
        c64 = np.int64(c)  # unsigned here: the laws index with int64
        vehicles_steps(pb[0], bb[0], ub[0], (c64 * n // chunks, (c64 + 1) * n // chunks),
                        n_steps, advance_last, start, (diag, stopped))
    return _steps_end(b, n_steps, advance_last, diag, stopped)


@njit(cache=True)
def set_acceleration(p, state, a_des, yaw, thrust, euler_des):
    """The outer loop's command for each row: thrust and desired attitude from a_des (N, 3)."""
    for v in range(state.shape[0]):
        thrust[v], e = thrust_attitude(vec(a_des[v]), yaw[v], state[v], p.quad, p.cascade)
        store(euler_des[v], e)


@njit(cache=True)
def l1_terms(p, first_xt, first_th, first_sh, first_sg, n, pe, lyap):
    """Row n of the records ``pe`` (|x~|_inf) and ``lyap`` (V of eq. 14 with theta = 0 and
    the true sigma) from a call's first-step diagnostics (N, 3)."""
    for v in range(first_xt.shape[0]):
        xt = row(first_xt, v)
        pe[n, v] = max(abs(xt[0]), abs(xt[1]), abs(xt[2]))
        lyap[n, v] = 0.0
        if p.use_l1:
            lyap[n, v] = lyapunov_value(p.l1, xt, row(first_th, v), row(first_sh, v), ZERO,
                                        row(first_sg, v))


@njit(cache=True)
def attitude_errors(state, euler_des, n, att):
    """Row n of the record ``att``: each vehicle's attitude tracking error [rad]."""
    for v in range(state.shape[0]):
        att[n, v] = attitude_error(state[v], euler_des[v])


def estimation_errors(err: Array) -> dict[str, float]:
    """The RMS errors of the estimates over every vehicle and step, from the sums
    ``InnerBuffers.est_err`` (N, 4): position [m], velocity [m/s] (norms of the 3-vectors)
    and attitude [rad] (of the Euler angle errors)."""
    err = np.asarray(err, dtype=float).reshape(-1, E_COUNT + 1).sum(axis=0)
    n = max(float(err[E_COUNT]), 1.0)
    return {"position_error_rms": math.sqrt(err[E_POS] / n),
            "velocity_error_rms": math.sqrt(err[E_VEL] / n),
            "attitude_error_rms": math.sqrt(err[E_ATT] / n)}


class StepInfo(NamedTuple):
    """Diagnostics of a run of physics steps (``first_*``: its first step)."""

    first_x_tilde: Array  # (N, 3) prediction error at the first step [rad/s]
    first_theta_hat: Array  # (N, 3) estimates before the first step's update
    first_sigma_hat: Array  # (N, 3)
    first_sigma: Array  # (N, 3) true sigma(t) at the first step
    pe_max: float  # largest |x~|_inf over the run [rad/s]
    sigma_max: float  # largest |sigma| [rad/s^2]
    sigma_rate_max: float  # largest |d sigma/dt| [rad/s^3]


class InnerLoop:
    """:func:`inner_steps` with its parameters and buffers, for N vehicles (an agent: 1)."""

    def __init__(self, s: Scenario, state: Array, first_id: int = 0) -> None:
        """``state`` (N, 12): the vehicles ``first_id``, ``first_id + 1``, ..."""
        self.s = s
        self.dt = 1.0 / s.physics.rate
        from .plugins import loops_for  # the loops module builds on this one

        self.params = inner_params(s)
        self._steps = loops_for(s).inner_steps
        self._design = design(s.l1, s.vehicle.inertia, self.dt)
        self.buffers = inner_buffers(s, state, first_id)
        self.rate_user = user_rate(s, state)
        self.yaw = np.full(state.shape[0], math.radians(s.leader.yaw_deg))
        self._run: Any = None  # the compiled steps and command for these buffers' types
        self._set: Any = None

    @property
    def is_l1(self) -> bool:
        return self.params.use_l1

    @property
    def design(self) -> L1Design:
        """The L1 design (matrices) the gains come from."""
        return self._design

    @property
    def true_inertia(self) -> Array:
        return self.buffers.inertia

    @property
    def euler_des(self) -> Array:
        return self.buffers.euler_des

    @property
    def thrust(self) -> Array:
        return self.buffers.thrust

    @property
    def cstate(self) -> L1State | PidState | BaselineState:
        """The rate controller's state (a copy)."""
        if self.params.rate_law == RATE_L1:
            return L1State(*(a.copy() for a in self.buffers.ctrl))
        if self.params.rate_law == RATE_PID:
            return PidState(*(a.copy() for a in self.buffers.pid))
        return BaselineState(np.zeros_like(self.buffers.ctrl.x_tilde))

    def seen(self, state: Array) -> Array:
        """What the controllers know of ``state`` (N, 12): the estimate with sensors on (a
        copy), else ``state`` itself."""
        return self.buffers.est.copy() if self.params.sensors.on else state

    def set_acceleration(self, state: Array, a_des: Array) -> None:
        """New outer-loop command: thrust and desired attitude for a desired acceleration."""
        b = self.buffers
        args = (self.params, np.ascontiguousarray(state, dtype=float),
                np.ascontiguousarray(a_des, dtype=float), self.yaw, b.thrust, b.euler_des)
        if self._set is None:  # the same types at every call: Numba's dispatch only once
            self._set = entry(set_acceleration, *args)
        self._set(*args)

    def run(self, state: Array, n: int, advance_last: bool = True) -> tuple[Array, StepInfo]:
        """Advance ``n`` physics steps from ``state`` (the last one only controlled if not
        ``advance_last``); returns the new state and the steps' diagnostics."""
        b = self.buffers
        b.state[:] = state
        args = (self.params, b, self.rate_user, int(n), bool(advance_last))
        if self._run is None:
            self._run = entry(self._steps, *args)
        pe, smax, srate = self._run(*args)
        info = StepInfo(b.first_x_tilde.copy(), b.first_theta.copy(), b.first_sigma_hat.copy(),
                        b.first_sigma.copy(), pe, smax, srate)
        return b.state.copy(), info
