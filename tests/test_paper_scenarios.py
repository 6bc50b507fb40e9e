"""Closed-loop runs of the paper's scenarios without middleware (Fig. 3, 7, 8)."""

from __future__ import annotations

import pytest

from skyflock.metrics.summary import summarize
from skyflock.scenarios import load
from skyflock.sim.runner import run

pytestmark = pytest.mark.slow


def _check_formation(m: dict, radius: float, spacing: float) -> None:
    assert m["exit_status"] == "completed"
    assert m["formation_radius_error_final"] < 0.05 * radius
    assert m["min_follower_separation"] >= 0.9 * spacing
    assert m["l1_prediction_error_max"] <= m["l1_prediction_error_bound"]
    assert m["l1_norm_condition"] < 1.0
    assert m["converged"] is True


@pytest.mark.parametrize(
    ("followers", "radius"), [(3, 3.0), (5, 3.0), (8, 4.0)], ids=["fig3", "5-followers", "8-followers"]
)
def test_paper_fig3_ring_converges(followers: int, radius: float) -> None:
    """paper-fig3 and its 5- and 8-follower variants converge to the ring without collisions."""
    s = load("paper-fig3", [f"followers={followers}", f"formation.radius={radius}", "duration=20"])
    m = summarize(run(s))
    _check_formation(m, radius, s.formation.spacing)
    assert m["settling_time"] is not None and m["settling_time"] < 15.0


def test_paper_fig8_l1_tracking_within_twice_nominal() -> None:
    """With 100 % inertia uncertainty the L1 leader's tracking error stays within 2x the nominal one."""
    s = load("paper-fig8", ["compare=['nominal']"])
    assert s.uncertainty.inertia == 1.0
    res = run(s)
    m = summarize(res)
    nominal = m["comparison"]["nominal"]
    assert nominal["uncertainty_inertia"] == 0.0
    assert m["exit_status"] == "completed" and nominal["exit_status"] == "completed"
    assert m["leader_tracking_error_rms"] <= 2.0 * nominal["leader_tracking_error_rms"]
    assert m["l1_prediction_error_max"] <= m["l1_prediction_error_bound"]
    # the uncertainty really acted: the predictor had more to correct than at nominal inertia
    assert res.prediction_error_max > 2.0 * res.comparisons["nominal"].prediction_error_max


def test_l1_rejects_unmodelled_torque_better_than_baseline() -> None:
    """Under a constant unmodelled torque the L1 leader tracks its path better than the baseline."""
    over = ["duration=25", "uncertainty.torque=[0.05, 0.03, 0.01]", "compare=['baseline']"]
    res = run(load("paper-fig8", over))
    m = summarize(res)
    base = m["comparison"]["baseline"]
    assert base["rate_controller"] == "baseline"
    assert m["leader_tracking_error_rms"] < 0.5 * base["leader_tracking_error_rms"]
