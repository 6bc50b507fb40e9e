"""The wedge formation law (formation.law = "wedge"): slots, the pull to them, a flight."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from skyflock.control.cascade import CascadeParams, cascade_gains
from skyflock.formation.potentials import (
    FormationParams,
    follower_acceleration,
    formation_gains,
    wedge_slot,
)
from skyflock.metrics.geometry import radius_errors
from skyflock.scenarios import ScenarioError, load
from skyflock.scenarios.unused import UnusedSetting
from skyflock.sim.engine import simulate

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing

PRM = FormationParams(law="wedge", radius=3.0, spacing=2.0, wedge_angle_deg=30.0,
                      damping_mode="relative")


def _reference_slot(i: int, lp: np.ndarray, lv: np.ndarray) -> np.ndarray:
    """The slot written out independently: pair k on the arm at 30 deg from the backward
    heading of (v + 0.5 m/s x), odd i turned clockwise from it (the left, facing forward)."""
    h = np.array([lv[0] + 0.5, lv[1]])
    h /= np.linalg.norm(h)
    a = math.radians(30.0) * (-1.0 if i % 2 == 1 else 1.0)
    back = -h
    arm = np.array([back[0] * math.cos(a) - back[1] * math.sin(a),
                    back[0] * math.sin(a) + back[1] * math.cos(a)])
    return np.array([*(lp[:2] + ((i + 1) // 2) * 3.0 * arm), lp[2]])


@pytest.mark.parametrize("lv", [(0.0, 0.0, 0.0), (2.0, 1.0, 0.0), (-3.0, 0.2, 0.5),
                                (0.0, -4.0, 0.0)])
def test_slots_match_the_geometry_and_keep_spacing(lv) -> None:
    """Slots equal the written-out geometry, sit behind the heading, and are >= L apart."""
    g = formation_gains(PRM)
    lp = np.array([1.0, -2.0, 5.0])
    slots = np.array([wedge_slot(i, tuple(lp), lv, g) for i in range(1, 9)])
    want = np.array([_reference_slot(i, lp, np.array(lv)) for i in range(1, 9)])
    assert_allclose(slots, want, rtol=0, atol=1e-12)
    d = np.linalg.norm(slots[:, None, :] - slots[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    assert d.min() >= 2.0 * 3.0 * math.sin(math.radians(30.0)) - 1e-12 >= PRM.spacing
    heading = np.array([lv[0] + 0.5, lv[1]])
    rel = slots[:, :2] - lp[:2]
    assert np.all(rel @ heading < 0.0)  # all behind the leader
    left = heading[0] * rel[:, 1] - heading[1] * rel[:, 0] > 0.0  # h x rel > 0: on its left
    assert left.tolist() == [i % 2 == 1 for i in range(1, 9)]


def test_follower_at_its_slot_with_the_leader_velocity_feels_only_the_leader_accel() -> None:
    """At its slot, matching the leader's velocity (relative damping), u = a_L on the plane."""
    g, c = formation_gains(PRM), cascade_gains(CascadeParams())
    lp, lv, la = (0.0, 0.0, 5.0), (1.0, 0.5, 0.0), (0.2, -0.1, 0.0)
    for i in (1, 2, 5):
        x = np.zeros(12)
        x[0:3] = wedge_slot(i, lp, lv, g)
        x[3:6] = lv
        u = follower_acceleration(x, i, lp, lv, la, (0.0, 0.0, 0.0), g, c)
        assert_allclose(u, [0.2, -0.1, 0.0], atol=1e-12)
        x[0] += 0.1  # displaced: the spring K_c pulls it back
        u = follower_acceleration(x, i, lp, lv, la, (0.0, 0.0, 0.0), g, c)
        assert_allclose(u[0], 0.2 - PRM.center_gain * 0.1, atol=1e-12)


def test_wedge_geometry_is_checked_on_loading() -> None:
    """Slots closer than the spacing are a one-line error naming the key and the bound."""
    # the file's start is said to be too small for the override's wider wedge, then refused
    with (pytest.warns(UnusedSetting, match=r"^initial\.radius \(from the scenario file\)"),
          pytest.raises(ScenarioError, match=r"formation\.wedge_angle_deg: the first pair")):
        load("wedge-line", ["formation.wedge_angle_deg=10"])
    with pytest.raises(ScenarioError, match=r"formation\.radius: the wedge's slots"):
        load("wedge-line", ["formation.radius=1.5"])


@pytest.mark.slow
def test_wedge_line_flight_reaches_the_slots_without_close_passes() -> None:
    """wedge-line: every follower ends at its slot (< 5 cm) and no pair came closer than
    0.9 L on the way; the recorded formation error is the distance to the slot."""
    s = load("wedge-line")
    r = simulate(s)
    assert r.exit_status == "completed"
    assert np.max(np.abs(r.radius_error[-1])) < 0.05
    assert r.min_separation_run >= 0.9 * s.formation.spacing
    assert_allclose(radius_errors(r.states[-1], s.formation), r.radius_error[-1], atol=1e-12)
