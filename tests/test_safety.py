"""The separation safety filter (formation.safety = "cbf"): the QP, hand cases, whole runs."""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from skyflock.formation.potentials import FormationParams
from skyflock.formation.safety import (
    BRAKING_KNEE,
    MAX_NEIGHBOURS,
    MAX_ROWS,
    NEAR_COLUMNS,
    TOL,
    braking_room,
    safe_acceleration,
    safety_gains,
    solve,
)
from skyflock.metrics.summary import summarize
from skyflock.scenarios import ScenarioError, load
from skyflock.sim.runner import run

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing (but the tests marked serial)

# the distance barrier: d_s = 1.9 m, alpha_1 = alpha_2 = 2 1/s (round hand numbers), a_max =
# 4 m/s^2 (default)
G = safety_gains(FormationParams(safety="cbf", safety_barrier="distance", safety_fraction=0.95,
                                 safety_alpha1=2.0, safety_alpha2=2.0))
NO_LEADER = ((math.nan,) * 3, (math.nan,) * 3, (math.nan,) * 3)


def reference_qp(u0: np.ndarray, rows: np.ndarray, k: int, accel: float) -> np.ndarray | None:
    """min |u - u0|^2, n . u >= b and the bound, by trying every active set of at most k rows
    (the KKT point: feasible, multipliers >= 0); None if the rows are infeasible."""
    lo, hi = np.minimum(-accel, u0[:k]), np.maximum(accel, u0[:k])
    n = [r[:k] for r in rows] + [e for a in range(k) for e in (np.eye(k)[a], -np.eye(k)[a])]
    b = list(rows[:, 3]) + [v for a in range(k) for v in (lo[a], -hi[a])]
    n, b = np.array(n), np.array(b)
    for size in range(k + 1):
        for act in itertools.combinations(range(len(b)), size):
            a = n[list(act)]
            if size and abs(np.linalg.det(a @ a.T)) < 1e-12:
                continue
            lam = np.linalg.solve(a @ a.T, b[list(act)] - a @ u0[:k]) if size else np.zeros(0)
            u = u0[:k] + a.T @ lam
            if np.all(lam >= -1e-10) and np.all(n @ u >= b - 1e-9):
                return np.concatenate([u, u0[k:]])
    return None


@pytest.mark.parametrize("k", [2, 3])
def test_qp_meets_every_row_and_is_the_closest_point(k: int) -> None:
    """On random feasible rows the solution satisfies every row and the bound to TOL and
    equals the exhaustive active-set reference."""
    rng = np.random.default_rng(k)
    g = G._replace(kdim=k)
    checked = 0
    for _ in range(400):
        m = int(rng.integers(1, 6))
        rows = np.zeros((MAX_ROWS, 4))
        nrm = rng.normal(size=(m, 3))
        if k == 2:
            nrm[:, 2] = 0.0
        rows[:m, :3] = nrm / np.linalg.norm(nrm, axis=1)[:, None]
        rows[:m, 3] = rng.normal(size=m) * 2.0
        u0 = rng.normal(size=3) * 3.0
        ref = reference_qp(u0, rows[:m], k, g.accel)
        if ref is None:
            continue
        u, res, conflicts = solve((u0[0], u0[1], u0[2]), rows.copy(), m, g)
        assert conflicts == 0 and res <= TOL
        u = np.array(u)
        assert np.all(rows[:m, :3] @ u >= rows[:m, 3] - TOL)
        assert np.all(np.abs(u[:k]) <= np.maximum(g.accel, np.abs(u0[:k])) + 1e-12)
        np.testing.assert_allclose(u, ref, atol=1e-8)
        checked += 1
    assert checked > 200


def test_qp_returns_the_nominal_when_no_row_is_active() -> None:
    """u_nom satisfying every row (even beyond a_max) comes back bit for bit."""
    rows = np.zeros((MAX_ROWS, 4))
    rows[0] = (1.0, 0.0, 0.0, -1.0)
    rows[1] = (0.0, 1.0, 0.0, -7.0)
    for u0 in [(0.3, -2.0, 9.0), (-0.999, 5.5, -1.0), (7.0, -6.0, 0.0)]:
        u, res, conflicts = solve(u0, rows.copy(), 2, G)
        assert u == u0 and res == 0.0 and conflicts == 0


def _pair(x: float, vx: float) -> np.ndarray:
    s = np.zeros(12)
    s[0], s[3] = x, vx
    return s


def _head_on(speed: float, g) -> tuple[tuple, tuple, float, int]:
    """Two followers at x = 0 and 2.5 m moving at +speed and -speed, each filtering a zero
    command against the other: (u of the first, u of the second, residual, conflicts)."""
    a, b = _pair(0.0, speed), _pair(2.5, -speed)
    near = np.zeros((MAX_NEIGHBOURS, NEAR_COLUMNS))
    rows = np.zeros((MAX_ROWS, 4))
    near[0, :6] = b[:6]
    ua, res, c = safe_acceleration((0.0, 0.0, 0.0), a, near, 1, NO_LEADER, False, g, rows)
    near[0, :6] = a[:6]
    ub, _, _ = safe_acceleration((0.0, 0.0, 0.0), b, near, 1, NO_LEADER, False, g, rows)
    return ua, ub, res, c


def test_head_on_followers_each_take_half_the_braking() -> None:
    """Two followers 2.5 m apart closing at 2 m/s: by hand, h = 2.5^2 - 1.9^2 = 2.64,
    C = -(4 + 4 (-5) + 0.5 * 4 * 2.64) = 10.72, each takes C/2 over |dp| = 2.5: 2.144 m/s^2
    of braking, the same for both, away from each other."""
    ua, ub, res, c = _head_on(1.0, G)
    assert ua == pytest.approx((-2.144, 0.0, 0.0), abs=1e-12) and res <= TOL and c == 0
    assert ub == pytest.approx((2.144, 0.0, 0.0), abs=1e-12)
    # the pair's whole condition holds with both: psi_2 = 2 dp.(ua - ub) + 2|dv|^2 + ... = 0
    dp, dv = -2.5, 2.0
    psi2 = 2 * dp * (ua[0] - ub[0]) + 2 * dv * dv + 2 * 4.0 * dp * dv + 4.0 * (6.25 - 1.9**2)
    assert psi2 == pytest.approx(0.0, abs=1e-9)


def test_the_leader_row_is_taken_whole_and_dropped_when_lost() -> None:
    """A follower closing on the leader at 1 m/s from 2.5 m: C = -(1 - 10 + 5.28) = 3.72,
    the whole of it over 2.5 m: 1.488 m/s^2; with the leader's data lost, no row."""
    x = _pair(0.0, 1.0)
    near = np.zeros((MAX_NEIGHBOURS, NEAR_COLUMNS))
    rows = np.zeros((MAX_ROWS, 4))
    lead = ((2.5, 0.0, 5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    u, _, _ = safe_acceleration((0.5, 0.2, 0.1), x, near, 0, lead, True, G, rows)
    assert u == pytest.approx((-1.488, 0.2, 0.1), abs=1e-12)  # z: the altitude hold's own
    u, _, _ = safe_acceleration((0.5, 0.2, 0.1), x, near, 0, lead, False, G, rows)
    assert u == (0.5, 0.2, 0.1)


def test_a_row_beyond_the_bound_brakes_fully_and_is_counted() -> None:
    """Closing on the leader at 4 m/s from 2 m: h = 0.39, C = -(16 - 32 + 0.78) = 15.22,
    over 2 m: 7.61 m/s^2 of braking, more than a_max = 4: the filter brakes at the bound,
    counts the conflict and reports what is left unmet (3.61 m/s^2)."""
    x = _pair(0.0, 4.0)
    near = np.zeros((MAX_NEIGHBOURS, NEAR_COLUMNS))
    rows = np.zeros((MAX_ROWS, 4))
    lead = ((2.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    u, res, c = safe_acceleration((1.0, 0.5, 0.0), x, near, 0, lead, True, G, rows)
    assert c == 1 and res == pytest.approx(7.61 - G.accel, abs=1e-6)
    assert u[0] == pytest.approx(-G.accel, abs=1e-6) and u[1] == pytest.approx(0.5)


def test_squeezed_between_two_the_filter_shares_the_shortfall() -> None:
    """Two neighbours closing from both sides at 1.5 m/s from 2 m ask u_x >= 2.2425 and
    u_x <= -2.2425 (h = 0.39, C = 8.97, half of it over 2 m): a conflict; the least-squares
    compromise leaves each row short by the same 2.2425 m/s^2 (u_x = 0), not one dropped."""
    x = _pair(0.0, 0.0)
    near = np.zeros((MAX_NEIGHBOURS, NEAR_COLUMNS))
    near[0, :6] = _pair(-2.0, 1.5)[:6]
    near[1, :6] = _pair(2.0, -1.5)[:6]
    rows = np.zeros((MAX_ROWS, 4))
    u, res, c = safe_acceleration((0.3, 0.0, 0.0), x, near, 2, NO_LEADER, False, G, rows)
    assert c == 1 and res == pytest.approx(2.2425, abs=1e-2)
    assert u[0] == pytest.approx(0.0, abs=1e-2) and u[1] == 0.0


# the braking barrier, the default, at its defaults: d_s = 1.9 m, a_b = 1 m/s^2, gamma = 12 1/s
GB = safety_gains(FormationParams(safety="cbf"))


def test_braking_barrier_by_hand() -> None:
    """Two followers 2.5 m apart closing at 1.2 m/s: gap 0.6 m, phi = sqrt(2 * 1 * 0.6) =
    1.095445, phi' = 1 / phi = 0.912871, rate = -1.2, no tangential speed:
    C = 0.912871 * 1.2 - 12 (1.095445 - 1.2) = 2.350105; each takes half, away from the
    other: 1.175052 m/s^2; together they meet h_b' = -gamma h_b exactly."""
    ua, ub, res, c = _head_on(0.6, GB)
    assert ua == pytest.approx((-1.175052, 0.0, 0.0), abs=1e-6) and res <= TOL and c == 0
    assert ub == pytest.approx((1.175052, 0.0, 0.0), abs=1e-6)
    phi = math.sqrt(2.0 * 0.6)
    rate = -1.2  # |dp|' (n = dp / |dp| = -x for a; dv = +1.2 x)
    h_dot = rate / phi + (-1.0) * (ua[0] - ub[0])  # phi' rate + n . (ua - ub), no tangential
    assert h_dot == pytest.approx(-12.0 * (phi + rate), abs=1e-9)
    # the same pair opening instead: no row is active, the (zero) command untouched
    assert _head_on(-0.6, GB) == ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0)


def test_braking_room_is_continuous_zero_at_the_boundary_and_negative_inside() -> None:
    """phi meets sqrt(2 a_b gap) at the knee, is 0 at d_s and negative inside it (h_b < 0
    pushes the pair apart), with a finite slope everywhere."""
    root = math.sqrt(2.0 * GB.decel * BRAKING_KNEE)
    below, above = braking_room(BRAKING_KNEE * (1 - 1e-12), GB.decel), braking_room(
        BRAKING_KNEE, GB.decel)
    assert below[0] == pytest.approx(root, rel=1e-9) and above[0] == pytest.approx(root)
    assert braking_room(0.0, GB.decel)[0] == 0.0
    assert braking_room(-0.1, GB.decel)[0] < 0.0
    assert braking_room(-0.1, GB.decel)[1] == pytest.approx(math.sqrt(2.0 / BRAKING_KNEE))
    assert braking_room(2.0, GB.decel) == pytest.approx((2.0, 0.5))


def test_cbf_holds_the_3d_squeeze() -> None:
    """100 followers from a ring of 50 m in one plane onto a sphere of 6 m (docs/safety.md):
    with the filter (the braking barrier, its default) every pair stays >= 0.9 L apart and
    the sphere forms."""
    s = load("paper-fig3", ["followers=100", "formation.plane=3d", "formation.radius=6",
                            "initial.radius=50", "initial.jitter=0.3", "duration=60",
                            "output.record_rate=10", "leader.start=[0.0,0.0,10.0]",
                            "formation.safety=cbf"])
    m = summarize(run(s))
    assert m["exit_status"] == "completed"
    assert m["min_follower_separation"] >= 0.9 * 2.0
    assert m["verdict"]["radius_error_final"]["pass"] and m["verdict"]["settling"]["pass"]


def test_bad_safety_keys_fail_on_one_line() -> None:
    """Each key names itself and what it accepts."""
    with pytest.raises(ScenarioError, match=r"^formation\.safety: must be one of 'none', 'cbf'"):
        load("paper-fig3", ["formation.safety=cbx"])
    accel = r"^formation\.safety_accel: must be a number in \(0, 1000\]"
    with pytest.raises(ScenarioError, match=accel):
        load("paper-fig3", ["formation.safety_accel=0"])
    with pytest.raises(ScenarioError, match=r"^formation\.safety_range: must be > the protected"):
        load("paper-fig3", ["formation.safety_range=1.5"])
    with pytest.raises(ScenarioError, match=r"^formation\.safety_gamma: does nothing with "
                       r"formation\.safety_barrier = 'distance'; remove it$"):
        load("paper-fig3", ["formation.safety=cbf", "formation.safety_barrier=distance",
                            "formation.safety_gamma=3"])
    with pytest.raises(ScenarioError, match=r"^formation\.safety_alpha2: does nothing with "
                       r"formation\.safety_barrier = 'braking'; remove it$"):
        load("paper-fig3", ["formation.safety=cbf", "formation.safety_alpha2=3"])


def _fig7(safety: str) -> dict:
    s = load("paper-fig7", ["compare=[]", "transport=ideal", f"formation.safety={safety}"])
    return summarize(run(s))


def test_paper_fig7_keeps_the_spacing_with_cbf_only() -> None:
    """On the semicircle the paper's law bunches the followers under 0.9 L; the filter keeps
    them at d_s = 0.95 L (ideal transport, the same law as through DDS)."""
    none, cbf = _fig7("none"), _fig7("cbf")
    assert none["min_follower_separation"] < 0.9 * 2.0
    assert cbf["min_follower_separation"] >= 0.9 * 2.0
    assert cbf["min_follower_separation"] >= 1.9 - 0.01  # d_s, less 1 cm for the lag
    assert cbf["verdict"]["separation"]["pass"] and cbf["safety"]["conflicts"] == 0
    # what the verdict still finds: the ring settles only once the leader stops (at 45 s)
    assert {k for k, c in cbf["verdict"].items() if not c["pass"]} == {"settling"}
    assert cbf["safety"]["qp_residual_max"] <= TOL


@pytest.mark.serial
@pytest.mark.slow
def test_agents_with_cbf_hold_the_spacing_through_a_failover(tmp_path: Path) -> None:
    """skyflock experiment failover, 8 followers, cbf, one process per vehicle: in the 6 s
    after the SIGKILL (where the paper's law alone brings two followers within 1.5 m,
    docs/safety.md) every follower pair stays >= 0.9 L apart and each follower >= 0.9 L
    from the new leader. (Slow: nine agents fly 14 s of wall time; the ring re-forms later,
    measured in docs/safety.md, so the exit status, which says re-formed, is not asserted.)"""
    out = tmp_path / "fo"
    cmd = [sys.executable, "-m", "skyflock", "experiment", "failover", "paper-fig6", "--out",
           str(out), "--kill-at", "8", "--set", "duration=14", "--set", "followers=8",
           "--set", "formation.safety=cbf"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode in (0, 1), p.stdout[-2000:] + p.stderr[-2000:]
    m = json.loads((out / "failover.json").read_text())
    assert m["new_leader"] == 1
    assert m["min_follower_separation"] >= 0.9 * 2.0
    assert m["min_distance_to_leader"] >= 0.9 * 2.0
    stats = [json.loads(f.read_text()) for f in (out / "agents").glob("vehicle-*.json")]
    assert len(stats) == 9 and all(st["safety_conflicts"] == 0 for st in stats)


@pytest.mark.slow
def test_a_user_formation_law_is_filtered_too() -> None:
    """A user law (examples.laws:Column, compiled into its own copy of the loop), slots L
    apart, four followers forming the column behind a moving leader from the start ring:
    the paper's repulsion lets two pass under 0.9 L (1.54 m), the filter holds d_s with
    either barrier. The distance barrier meets every row; the braking barrier's rows
    conflict while pairs that entered its range closing faster than they can stop at a_b
    brake (docs/safety.md, assumption 2), in the first seconds only. (Slow: the copy of the
    loop with the user law compiles once, about 25 s, then comes from the cache.)"""
    over = ["formation.law=examples.laws:Column", "formation_params.gap=2.0", "followers=4"]
    none = summarize(run(load("wedge-line", [*over, "duration=25", "formation.safety=none"])))
    assert none["min_follower_separation"] < 0.9 * 2.0
    cbf = [[*over, "formation.safety=cbf"],
           [*over, "formation.safety=cbf", "formation.safety_barrier=distance"]]
    braking, distance = (summarize(run(load("wedge-line", [*o, "duration=25"]))) for o in cbf)
    for m in (braking, distance):
        assert m["min_follower_separation"] >= 1.9 - 0.01 and m["converged"]
    assert distance["safety"]["qp_residual_max"] <= TOL and distance["safety"]["conflicts"] == 0
    early = summarize(run(load("wedge-line", [*cbf[0], "duration=3"])))
    assert braking["safety"]["conflicts"] == early["safety"]["conflicts"] > 0


def test_peers_and_leader_are_moved_on_by_their_age() -> None:
    """The agents' filter takes each peer where it is at the receiver's tick: its state moved
    on at its velocity by its age (back for a negative one), an unknown velocity not at all,
    an age beyond MOVE_ON_MAX by MOVE_ON_MAX; the leader at its acceleration too."""
    from skyflock.sim.outer_loop import MOVE_ON_MAX, moved_on

    others = np.full((1, 4, 6), np.nan)
    others[0, 0] = (1.0, 2.0, 3.0, 1.0, -2.0, 0.5)
    others[0, 1] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
    others[0, 2, 0:3] = (5.0, 5.0, 5.0)  # velocity unknown
    age = np.array([[0.1, -0.05, 0.3, 2.0]])
    leader = (np.array([[0.0, 0.0, 5.0]]), np.array([[1.0, 0.0, 0.0]]),
              np.array([[0.0, 2.0, 0.0]]))
    out, (lp, lv, la) = moved_on(others, age, leader, np.array([0.5]))
    np.testing.assert_allclose(out[0, 0], (1.1, 1.8, 3.05, 1.0, -2.0, 0.5), rtol=0, atol=1e-15)
    np.testing.assert_allclose(out[0, 1, 0:3], (-0.05, 0.0, 0.0), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(out[0, 2, 0:3], (5.0, 5.0, 5.0))
    assert np.isnan(out[0, 3]).all()  # never heard: stays unknown
    np.testing.assert_allclose(lp[0], (0.5, 0.25, 5.0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(lv[0], (1.0, 1.0, 0.0), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(la, leader[2])
    far = others.copy()
    far[0, 3] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
    out, _ = moved_on(far, age, leader, None)
    assert out[0, 3, 0] == MOVE_ON_MAX  # 2 s old: moved on by MOVE_ON_MAX only
