"""The compiled simulation (sim/ loops over the laws of the role folders) against the
independent NumPy oracle (tests/oracle)."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from oracle.engine import simulate as simulate_reference
from oracle.formation import repulsive_force
from strategies import fast

from skyflock.jit import HAVE_NUMBA
from skyflock.metrics.geometry import min_pairwise_distance
from skyflock.scenarios import load
from skyflock.sim.engine import simulate
from skyflock.sim.neighbours import (
    DENSE_LIMIT,
    Grid,
    min_distance,
    repulsion,
    repulsion_per_receiver,
    table_size,
)
from skyflock.sim.plugins import threads_for

pytestmark = [pytest.mark.skipif(not HAVE_NUMBA, reason="the compiled path needs Numba"),
              pytest.mark.parallel]  # no DDS, no wall-clock timing (but the tests marked serial)

CASES = {
    "paper-fig3": ["duration=3"],
    "3d-relative-line-uncertain": [
        "formation.plane='3d'", "followers=6", "formation.damping_mode='relative'",
        "leader.trajectory='line'", "uncertainty.inertia=1.0", "duration=3",
    ],
    "silent-leader-land-baseline-10Hz": [
        "faults.leader_silent=[0.5, 1.2]", "failsafe.action='land'",
        "control.rate_controller='baseline'", "uncertainty.torque=[0.05, 0.03, 0.01]",
        "duration=2.5", "output.record_rate=10",
    ],
    "wind-moderate-motor-lag-fault": [
        "wind.gusts='moderate'", "wind.mean=[2.0, 1.0, 0.0]", "wind.seed=7",
        "motors.time_constant=0.02",
        "faults.motor=[{vehicle=2, motor=1, effectiveness=0.6, at=1.0}]", "duration=2",
    ],
    "wind-explicit-gusts-failed-motor": [
        "wind.intensity=[1.0, 0.8, 0.5]", "wind.length_scale=[50.0, 40.0, 10.0]",
        "faults.motor=[{vehicle=0, motor=3, effectiveness=0.0, at=0.5}]",
        "control.rate_controller='baseline'", "followers=2", "duration=1.5",
    ],
    "large-3d-neighbour-search": [
        "followers=100", "formation.plane='3d'", "formation.radius=6", "initial.layout='random'",
        "initial.radius=16", "duration=2",
    ],
}


def _assert_same_run(a, b) -> None:
    assert a.exit_status == b.exit_status == "completed"
    assert a.states.shape == b.states.shape
    assert_allclose(a.times, b.times, rtol=0, atol=1e-12)
    assert_allclose(a.states, b.states, rtol=0, atol=1e-9)
    assert np.array_equal(a.modes, b.modes)
    for name in ("reference", "radius_error", "prediction_error", "attitude_error", "separation"):
        assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-9, err_msg=name)
    assert_allclose(a.lyapunov, b.lyapunov, rtol=1e-7, atol=1e-9)
    assert a.min_separation_run == pytest.approx(b.min_separation_run, abs=1e-9)
    assert a.prediction_error_max == pytest.approx(b.prediction_error_max, abs=1e-9)
    assert a.sigma_max == pytest.approx(b.sigma_max, rel=1e-7)
    assert a.sigma_rate_max == pytest.approx(b.sigma_rate_max, rel=1e-7)
    assert a.comm.get("failsafe_time", 0.0) == pytest.approx(b.comm.get("failsafe_time", 0.0))


@pytest.mark.slow
@pytest.mark.parametrize("over", CASES.values(), ids=CASES.keys())
def test_compiled_run_matches_numpy_reference(over: list[str]) -> None:
    """Every recorded state and diagnostic of the compiled run equals the reference's to 1e-9."""
    s = load("paper-fig3", over)
    a, b = simulate(s), simulate_reference(s)
    _assert_same_run(a, b)
    if s.followers > DENSE_LIMIT:  # the grid, not the all-pairs loop, found the repulsion
        assert a.min_separation_run < s.formation.spacing
    if s.faults.leader_silent:
        assert {2, 3} & set(np.unique(a.modes).tolist())


# every per-vehicle path of the physics loop: wind gusts, motor lag and a fault, sensors and
# their filters, the battery, the safety filter, in 3D around the neighbour search's size
THREADED = ["followers=300", "formation.plane='3d'", "formation.radius=12",
            "initial.layout='random'", "initial.radius=30", "initial.jitter=2", "duration=0.6",
            "output.record_rate=50", "wind.gusts='moderate'", "wind.seed=3",
            "motors.time_constant=0.02",
            "faults.motor=[{vehicle=7, motor=2, effectiveness=0.7, at=0.2}]",
            "sensors.enabled=true", "energy.enabled=true", "formation.safety='cbf'"]


def _runs_on(over: list[str], threads: int):
    s = load("paper-fig3", [*over, f"physics.threads={threads}"])
    assert threads_for(s) == threads  # the machine has the cores (Numba's NUMBA_NUM_THREADS)
    return simulate(s)


def _assert_identical(a, b) -> None:
    assert a.exit_status == b.exit_status == "completed"
    for name in ("times", "states", "reference", "modes", "radius_error", "prediction_error",
                 "lyapunov", "attitude_error", "separation", "battery", "leader_age"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for name in ("min_separation_run", "prediction_error_max", "sigma_max", "sigma_rate_max",
                 "safety", "estimation"):
        assert getattr(a, name) == getattr(b, name), name


@pytest.mark.slow
def test_two_threads_fly_the_same_states_as_one() -> None:
    """physics.threads = 2 spreads the vehicles' physics steps over two threads: every
    record and extreme of the run is the one-thread run's, bit for bit (the target is 1e-12;
    each vehicle writes only its own rows, in its own order)."""
    a, b = _runs_on(THREADED, 1), _runs_on(THREADED, 2)
    _assert_identical(a, b)
    assert a.estimation["position_error_rms"] > 0.0 and a.battery.shape[2] > 0
    assert a.states[-1, 8, 2] != b.states[0, 8, 2]  # the vehicles flew


def test_threads_only_from_the_main_thread() -> None:
    """A run started from another thread (a thread pool, a Dask worker's threads) steps on
    that one thread: Numba's workqueue layer (its choice without OpenMP or TBB) ends the
    process when two threads launch parallel loops at once."""
    s = load("paper-fig3", [*THREADED, "physics.threads=2"])
    seen: list[int] = []
    t = threading.Thread(target=lambda: seen.append(threads_for(s)))
    t.start()
    t.join()
    assert seen == [1] and threads_for(s) == 2


@pytest.mark.slow
def test_a_user_rate_law_on_two_threads_flies_the_same_states() -> None:
    """The copy of the loops compiled for a user rate law, threaded, gives the one-thread
    copy's states bit for bit."""
    over = [*THREADED[:7], "control.rate_controller='skyflock.control.pid:PidLaw'"]
    _assert_identical(_runs_on(over, 1), _runs_on(over, 2))


@pytest.mark.serial
@pytest.mark.slow
def test_compiled_run_matches_reference_through_dds() -> None:
    """Through in-process DDS (a view handed in every tick) both paths fly the same run."""
    s = load("paper-fig3", ["transport='dds'", "duration=1", "dds.qos='qos2'"])
    a, b = simulate(s), simulate_reference(s)
    _assert_same_run(a, b)
    assert a.comm["received"] == b.comm["received"] > 0


def _cloud(n: int, k: int, seed: int, box: float) -> np.ndarray:
    pos = np.zeros((n, 3))
    pos[:, :k] = np.random.default_rng(seed).uniform(-box, box, size=(n, k))
    return pos


@fast(40)
@given(st.integers(2, 260), st.sampled_from([2, 3]), st.integers(0, 10_000),
       st.floats(0.5, 30.0))
def test_grid_repulsion_equals_reference(n: int, k: int, seed: int, box: float) -> None:
    """Hash-grid (and all-pairs) repulsion = the k-d tree / dense NumPy sums, plane and 3D."""
    pos = _cloud(n, k, seed, box)
    g = Grid(n)
    out = np.empty_like(pos)
    repulsion(pos, k, 2.0, 15.0, out, g.cells, g.heads, g.nxt)
    ref = np.zeros_like(pos)
    ref[:, :k] = repulsive_force(pos[:, :k], 2.0, 15.0, pos[:, :k].copy())
    assert_allclose(out, ref, rtol=1e-12, atol=1e-12)


@fast(40)
@given(st.integers(2, 260), st.sampled_from([2, 3]), st.integers(0, 10_000),
       st.floats(0.5, 300.0), st.floats(1e-3, 50.0))
def test_grid_min_distance_is_exact(n: int, k: int, seed: int, box: float, h0: float) -> None:
    """The grid's closest pair equals the k-d tree's from any starting cell size."""
    pos = _cloud(n, k, seed, box)
    if k == 2:
        pos[:, 2] = np.random.default_rng(seed + 1).uniform(-1.0, 1.0, size=n)  # 3D distance
    g = Grid(n)
    assert min_distance(pos, k, h0, g.cells, g.heads, g.nxt) == pytest.approx(
        min_pairwise_distance(pos), rel=1e-15)


def test_repulsion_per_receiver_skips_unknown_and_self() -> None:
    """Per-receiver peers (NaN = not heard) give the NumPy reference's sums."""
    rng = np.random.default_rng(4)
    pos = rng.uniform(-0.5, 0.5, size=(6, 3))  # all within L = 2 m of each other
    peers = np.broadcast_to(pos, (6, 6, 3)).copy() + rng.normal(scale=0.01, size=(6, 6, 3))
    peers[1, 3] = np.nan
    peers[4, 0] = np.nan
    out = np.empty_like(pos)
    repulsion_per_receiver(pos, peers, 2.0, 15.0, 3, out)
    assert_allclose(out, repulsive_force(pos, 2.0, 15.0, peers), rtol=1e-12, atol=1e-12)
    assert np.all(out != 0.0)


def test_grid_tables_are_powers_of_two() -> None:
    """The hash table has at least 2 buckets per point and a power-of-two size."""
    for m in (0, 1, 7, 8, 1000, 10_001):
        size = table_size(m)
        assert size >= 2 * m and size & (size - 1) == 0
    assert math.log2(table_size(10_001)) == 15


@pytest.mark.parametrize("over", [
    [], ["formation.plane='3d'", "formation.damping_mode='relative'", "failsafe.action='land'"],
], ids=["plane-absolute-hold", "3d-relative-land"])
def test_compiled_follower_law_and_thrust_equal_reference(over: list[str]) -> None:
    """The follower laws and InnerLoop.set_acceleration (compiled) = the NumPy oracle, for
    shared, square per-receiver and one-agent (1, F, 3) peer pictures with unknown entries."""
    from oracle.stepper import FollowerGuard as ReferenceGuard
    from oracle.stepper import InnerLoop as ReferenceLoop
    from oracle.stepper import follower_acceleration_reference

    from skyflock.comms.contracts import SwarmView
    from skyflock.sim.inner_loop import InnerLoop
    from skyflock.sim.outer_loop import FollowerGuard, follower_acceleration_of, outer_params

    s = load("paper-fig3", ["followers=5", *over])
    rng = np.random.default_rng(11)
    for trial in range(30):
        f = 1 if trial % 3 == 2 else 5  # shared (5, 3), square (5, 5, 3), one agent (1, 5, 3)
        fstate = rng.normal(size=(f, 12)) * [2, 2, 1, 1, 1, 1, 0.2, 0.2, 1, 1, 1, 1]
        age = rng.choice([0.0, 0.05, 0.5, np.inf], size=f)
        lead = rng.normal(size=(f, 9))
        lead[age == np.inf] = np.nan
        if trial % 3 == 0:
            peers = fstate[:, 0:3] + rng.normal(scale=0.01, size=(5, 3))
        else:
            peers = rng.normal(size=(f, 5, 3)) * 1.2
            peers[rng.uniform(size=(f, 5)) < 0.2] = np.nan
        if f == 1:
            peers[0, 2] = np.nan  # the agent's own entry
        view = SwarmView(lead[:, 0:3], lead[:, 3:6], lead[:, 6:9], age, age <= 0.0, peers)
        guard, ref_guard = FollowerGuard(outer_params(s), f), ReferenceGuard(f)
        guard.update(fstate[:, 0:3], age)
        ref_guard.update(s, fstate[:, 0:3], age, 0.01)
        a = follower_acceleration_of(outer_params(s), fstate, view, guard)
        b = follower_acceleration_reference(s, fstate, view, ref_guard)
        assert_allclose(a, b, rtol=1e-12, atol=1e-12)
        x = np.vstack([fstate, fstate])
        fast_il, ref_il = InnerLoop(s, x), ReferenceLoop(s, x)
        acc = rng.normal(size=(len(x), 3)) * 4.0
        fast_il.set_acceleration(x, acc)
        ref_il.set_acceleration(x, acc)
        assert_allclose(fast_il.thrust, ref_il.thrust, rtol=1e-12, atol=1e-12)
        assert_allclose(fast_il.euler_des, ref_il.euler_des, rtol=0, atol=1e-12)


@pytest.mark.serial
@pytest.mark.skipif(not HAVE_NUMBA, reason="the compiled guard needs Numba")
@fast(60)
@given(st.sampled_from(["hold", "land"]),
       st.lists(st.lists(st.floats(0.0, 0.5) | st.just(math.inf), min_size=3, max_size=3),
                min_size=1, max_size=12))
def test_compiled_guard_is_the_numpy_guard(action, ages) -> None:
    """The compiled guard (control.failsafe.guard_update) = the NumPy oracle's."""
    from oracle.stepper import FollowerGuard as ReferenceGuard

    from skyflock.sim.outer_loop import FollowerGuard, outer_params

    s = load("paper-fig6", [f"failsafe.action={action}"])
    dt = 1.0 / s.control.outer_rate
    a, b = ReferenceGuard(3), FollowerGuard(outer_params(s), 3)
    pos = np.random.default_rng(3).normal(size=(3, 3)) + np.array([0.0, 0.0, 5.0])
    for age in ages:
        pos += 0.01
        ma = a.update(s, pos, np.array(age), dt)
        mb = b.update(pos, np.array(age))
        assert ma.tolist() == mb.tolist()
        assert_allclose(b.hold_pos, a.hold_pos, atol=1e-12)
    assert math.isclose(a.failsafe_time, b.failsafe_time, abs_tol=1e-12)
