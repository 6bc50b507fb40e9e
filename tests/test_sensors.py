"""Sensors and state estimation: the noise against its stated density, the bias walk, the
filter against its Riccati value, the swarm flying on the estimate, and the keys' checks."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from skyflock.control.estimation import (
    estimate_correct,
    estimate_predict,
    estimator_gains,
    steady_state,
)
from skyflock.dynamics.sensors import (
    IMU_STATES,
    SensorParams,
    imu_sample,
    imu_series,
    sensor_model,
    sensor_rng,
    source_sample,
)
from skyflock.jit import njit
from skyflock.scenarios import ScenarioError, load
from skyflock.sim.engine import simulate
from skyflock.sim.inner_loop import InnerLoop
from skyflock.sim.setup import build_trajectory, initial_state

pytestmark = pytest.mark.parallel  # no DDS, no agents, no wall-clock timing

RATE = 1000.0  # [Hz] physics
G = 9.8


def _hover(tilt: float = 0.0, rates: tuple = (0.1, -0.2, 0.05)) -> np.ndarray:
    x = np.zeros(12)
    x[2], x[6], x[7] = 5.0, tilt, -0.5 * tilt
    x[9:12] = rates
    return x


def test_imu_noise_has_the_stated_density() -> None:
    """Gyro and accelerometer samples at 1 kHz: sample std = density sqrt(rate) within 3 %,
    normal (Kolmogorov-Smirnov, the tail beyond 3 sigma), means = the true rate and the
    specific force R^T g e3 of a tilted hover."""
    p = SensorParams(enabled=True, gyro_noise=1e-3, accel_noise=4e-3)
    m = sensor_model(p, RATE, G)
    x, n, vehicles = _hover(0.3), 20_000, 4
    out = np.empty((n, vehicles, IMU_STATES))
    imu_series(m, x, np.zeros(3), np.zeros((vehicles, IMU_STATES)),
               sensor_rng(0, np.arange(vehicles)), n, out)
    std = out.reshape(-1, IMU_STATES).std(axis=0)
    assert np.allclose(std[0:3], 1e-3 * math.sqrt(RATE), rtol=0.03)
    assert np.allclose(std[3:6], 4e-3 * math.sqrt(RATE), rtol=0.03)
    mean = out.reshape(-1, IMU_STATES).mean(axis=0)
    z = ((out[:, :, 0:3] - x[9:12]) / (1e-3 * math.sqrt(RATE))).ravel()
    assert stats.kstest(z[:200_000], "norm").pvalue > 1e-3
    assert np.mean(np.abs(z) > 3.0) == pytest.approx(2.0 * stats.norm.sf(3.0), rel=0.15)
    cf, sf, ct, st = math.cos(0.3), math.sin(0.3), math.cos(-0.15), math.sin(-0.15)
    assert np.allclose(mean[0:3], x[9:12], atol=5 * 1e-3 * math.sqrt(RATE / (n * vehicles)))
    assert np.allclose(mean[3:6], (-st * G, ct * sf * G, cf * ct * G), atol=2e-3)


def test_bias_random_walk_grows_as_sqrt_t() -> None:
    """The gyro bias walk over 400 vehicles: its spread at 0.5 s and 2 s is
    gyro_bias_walk sqrt(t) within 10 %, on top of the initial bias spread gyro_bias."""
    p = SensorParams(enabled=True, gyro_noise=1e-9, gyro_bias_walk=0.02, accel_noise=1e-9)
    m = sensor_model(p, RATE, G)
    vehicles, n = 400, 2000
    out = np.empty((n, vehicles, IMU_STATES))
    x = _hover()
    imu_series(m, x, np.zeros(3), np.zeros((vehicles, IMU_STATES)),
               sensor_rng(3, np.arange(vehicles)), n, out)
    bias = out[:, :, 0:3] - x[9:12]
    for t in (0.5, 2.0):
        spread = bias[round(t * RATE) - 1].std()
        assert spread == pytest.approx(0.02 * math.sqrt(t), rel=0.1)


@njit(cache=False)
def _filter_errors(m, g, x, n, rng, after, sbias):
    """Run the IMU, source and filter of each vehicle (the rows of ``rng``) held at state
    ``x`` for ``n`` steps; the (position, velocity) errors of axis 0 just after each source
    sample from step ``after`` on, (samples, vehicles, 2); ``sbias`` (V, 6) the IMU biases."""
    nv = rng.shape[0]
    est, bias_hat = np.empty((nv, 12)), np.zeros((nv, 3))
    for v in range(nv):
        est[v] = x
    imu = np.zeros((nv, IMU_STATES))
    errs = np.empty((n // m.source_div, nv, 2))
    k = 0
    for step in range(n):
        for v in range(nv):
            if step % m.imu_div == 0:
                imu_sample(m, x, (0.0, 0.0, 0.0), sbias, imu, rng, v)
            estimate_predict(g, est, bias_hat, imu, v)
            if (step + 1) % m.source_div == 0:
                pos, vel, att = source_sample(m, x, rng, v)
                estimate_correct(g, est, bias_hat, v, pos, vel, att)
                if step >= after:
                    errs[k, v, 0], errs[k, v, 1] = est[v, 0] - x[0], est[v, 3] - x[3]
        if (step + 1) % m.source_div == 0 and step >= after:
            k += 1
    return errs[:k]


@pytest.mark.parametrize("source, over", [
    ("mocap", {"position_noise": 0.01}),
    ("gnss", {"position_noise": 1.0, "velocity_noise": 0.05, "source_rate": 10.0,
              "accel_noise": 0.02}),
])
def test_filter_error_is_its_riccati_value(source: str, over: dict) -> None:
    """Vehicles at rest, perfect attitude: the position and velocity errors after each
    source sample have the std of the steady-state Riccati covariance P+ within 6 %."""
    p = SensorParams(enabled=True, source=source, attitude_noise=0.0, gyro_noise=1e-12,
                     imu_rate=500.0, **over).resolved()
    m, g = sensor_model(p, RATE, G), estimator_gains(p, RATE, G)
    _, cov = steady_state(p)
    e = _filter_errors(m, g, _hover(rates=(0.0, 0.0, 0.0)), 100_000,
                       sensor_rng(1, np.arange(16)), 20_000, np.zeros((16, IMU_STATES)))
    assert e.shape[0] * e.shape[1] > 10_000
    assert e[:, :, 0].std() == pytest.approx(math.sqrt(cov[0, 0]), rel=0.06)
    assert e[:, :, 1].std() == pytest.approx(math.sqrt(cov[1, 1]), rel=0.06)
    assert math.sqrt(cov[0, 0]) < 0.7 * p.position_noise  # the filter beats the raw source


def test_accel_bias_gives_the_filters_steady_offset() -> None:
    """A constant accelerometer bias b (not estimated): just after each mocap sample the
    position estimate sits (1 - k_pp) b T / k_vp off and the velocity b (k_pp / k_vp - T / 2)
    (T the source period), the steady state of the error map; the noise averages out over
    16 vehicles."""
    p = SensorParams(enabled=True, attitude_noise=0.0, gyro_noise=1e-12).resolved()
    m, g = sensor_model(p, RATE, G), estimator_gains(p, RATE, G)
    b, t = 0.05, 1.0 / p.source_rate
    sbias = np.zeros((16, IMU_STATES))
    sbias[:, 3] = b  # body x = world x at zero attitude
    e = _filter_errors(m, g, _hover(rates=(0.0, 0.0, 0.0)), 20_000,
                       sensor_rng(2, np.arange(16)), 10_000, sbias)
    ep_prior = b * t / g.kvp
    assert e[:, :, 0].mean() == pytest.approx((1.0 - g.kpp) * ep_prior, rel=0.05)
    assert e[:, :, 1].mean() == pytest.approx(b * (g.kpp / g.kvp - t / 2.0), rel=0.05)


def test_paper_fig3_flies_on_mocap_estimates() -> None:
    """paper-fig3 with mocap-grade sensors: the ring still forms and holds (converged,
    final radius error under 2 cm), the estimate is well inside the raw noise, and the run
    differs from the one on the true state."""
    over = ["duration=10"]
    on = simulate(load("paper-fig3", [*over, "sensors.enabled=true"]))
    off = simulate(load("paper-fig3", over))
    assert on.exit_status == "completed"
    assert np.abs(on.radius_error[-1]).max() < 0.02
    est = on.estimation
    assert est["position_error_rms"] < 0.5 * 0.001 * math.sqrt(3)  # raw: 1 mm per axis
    assert est["attitude_error_rms"] < 0.5 * 0.01 * math.sqrt(3)  # raw: 0.01 rad per angle
    assert off.estimation == {}
    assert not np.array_equal(on.states, off.states)
    assert np.abs(on.states[-1, :, 0:3] - off.states[-1, :, 0:3]).max() < 0.05


def test_sensors_off_flies_the_true_state() -> None:
    """sensors.enabled = false: the controllers are handed the state itself, no estimate,
    error sum or sensor noise stream is kept (their arrays have no rows), and the run's
    states are those of a scenario without [sensors], bit for bit."""
    s = load("paper-fig3", ["sensors.enabled=false"])
    x = initial_state(s, build_trajectory(s.leader, s.trajectory_params))
    inner = InnerLoop(s, x)
    assert inner.seen(x) is x
    inner.set_acceleration(x, np.tile([0.5, 0.0, 0.2], (x.shape[0], 1)))
    moved, _ = inner.run(x, 200)
    assert not np.array_equal(moved, x)
    b = inner.buffers
    assert [len(a) for a in (b.est, b.bias_hat, b.imu, b.sensor_bias, b.sensor_rng,
                             b.est_err)] == [0] * 6
    on = InnerLoop(load("paper-fig3", ["sensors.enabled=true"]), x).buffers
    assert len(on.est) == len(on.est_err) == len(on.sensor_rng) == x.shape[0]
    a = simulate(load("paper-fig3", ["duration=2"]))
    b = simulate(load("paper-fig3", ["duration=2", "sensors.enabled=false"]))
    assert np.array_equal(a.states, b.states)


def test_energy_counts_the_true_flight_of_a_swarm_on_its_estimates() -> None:
    """Sensors and energy on together: the energy only observes (states and estimation
    errors those of the run without it, bit for bit); the hovering leader draws the
    momentum-theory hover power to 2 %, and not exactly it: the rotors' forces follow the
    commands made on the noisy estimate."""
    over = ["duration=2", "followers=1", "sensors.enabled=true"]
    off = simulate(load("paper-fig3", over))
    s = load("paper-fig3", [*over, "energy.enabled=true"])
    on = simulate(s)
    assert np.array_equal(off.states, on.states) and off.estimation == on.estimation
    e, q = s.energy, s.vehicle
    rotor = q.mass * q.gravity / 4.0
    hover = 4.0 * rotor ** 1.5 / (e.figure_of_merit * e.drive_efficiency
                                  * math.sqrt(2.0 * e.air_density * math.pi * e.rotor_radius ** 2))
    power = on.battery[:, 0, 2]  # the leader's power [W]
    np.testing.assert_allclose(power, hover, rtol=0.02)
    assert np.abs(power / hover - 1.0).max() > 1e-4


@pytest.mark.parametrize("over, fragment", [
    (["sensors.enabled=true", "sensors.imu_rate=300"],
     "sensors.imu_rate: must divide physics.rate (1000 Hz) into whole steps (got 300)"),
    (["sensors.enabled=true", "sensors.source_rate=30"],
     "sensors.source_rate: must divide sensors.imu_rate (1000 Hz) into whole samples (got 30)"),
    (["sensors.enabled=true", "sensors.source='lidar'"],
     "sensors.source: must be one of 'mocap', 'gnss' (got 'lidar')"),
    (["sensors.enabled=true", "sensors.position_noise=0"],
     "sensors.position_noise: must be a number in (0, 10000], or -1 for the source's preset"),
    (["sensors.enabled=true", "sensors.gyro_bias=-1"],
     "sensors.gyro_bias: must be a number in [0, 10] (got -1)"),
    (["sensors.enabled=true", "sensors.attitude_time_constant=0.005"],
     "sensors.attitude_time_constant: must be >= 1 / sensors.source_rate = 0.01 s"),
    (["sensors.gyro_noise=0.001"], "sensors.gyro_noise: does nothing with sensors.enabled"),
    (["sensors.enabled=true", "sensors.velocity_noise=0.1"],
     "sensors.velocity_noise: does nothing with sensors.source = 'mocap'"),
])
def test_bad_sensor_keys_are_one_line(over: list[str], fragment: str) -> None:
    """Each bad [sensors] key is refused on loading with one line naming it."""
    with pytest.raises(ScenarioError) as e:
        load("paper-fig3", over)
    assert fragment in str(e.value) and "\n" not in str(e.value)


def test_cli_refuses_a_bad_imu_rate_with_exit_2() -> None:
    """'skyflock run' with an IMU rate that does not divide the physics rate: one line on
    stderr, exit status 2, nothing run."""
    p = subprocess.run([sys.executable, "-m", "skyflock", "run", "paper-fig3", "--set",
                        "sensors.enabled=true", "--set", "sensors.imu_rate=300"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert p.stderr.strip().count("\n") == 0 and "sensors.imu_rate" in p.stderr
    assert p.stdout == ""


def test_a_vehicle_alone_reads_and_estimates_as_in_the_swarm() -> None:
    """Vehicle 2 stepped alone (as its agent steps it) by the shared physics-rate loop gets
    the swarm's row 2: the same sensor noise, the same estimate, the same state, the same
    battery (energy on)."""
    s = load("paper-fig3", ["sensors.enabled=true", "sensors.gyro_bias=0.01",
                            "sensors.seed=7", "energy.enabled=true"])
    x = initial_state(s, build_trajectory(s.leader, s.trajectory_params))
    swarm, alone = InnerLoop(s, x), InnerLoop(s, x[2:3], first_id=2)
    assert np.array_equal(swarm.buffers.sensor_bias[2:3], alone.buffers.sensor_bias)
    a_des = np.tile([0.3, -0.2, 0.1], (x.shape[0], 1))
    xs, xa = x.copy(), x[2:3].copy()
    for _ in range(20):  # 20 outer ticks of 10 physics steps, commands on the estimate
        swarm.set_acceleration(swarm.seen(xs), a_des)
        alone.set_acceleration(alone.seen(xa), a_des[2:3])
        xs, _ = swarm.run(xs, 10)
        xa, _ = alone.run(xa, 10)
    assert np.array_equal(xs[2:3], xa)
    assert np.array_equal(swarm.seen(xs)[2:3], alone.seen(xa))
    assert np.array_equal(swarm.buffers.battery[2:3], alone.buffers.battery)  # its pack too
    assert not np.array_equal(swarm.seen(xs), xs)  # the controllers flew on the estimate
