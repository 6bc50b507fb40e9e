"""The physics-rate buffers keep per-vehicle state only for the features a run has on."""

from __future__ import annotations

import numpy as np
import pytest

from skyflock.scenarios import load
from skyflock.sim.inner_loop import inner_buffers
from skyflock.sim.setup import build_trajectory, initial_state

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing

FEATURES = {  # a feature's overrides -> the InnerBuffers fields that hold its state
    ("wind.gusts='moderate'",): ("gust", "rng"),
    ("motors.time_constant=0.02",): ("motor", "fault_step", "fault_eff"),
    ("sensors.enabled=true",): ("est", "bias_hat", "imu", "sensor_bias", "sensor_rng",
                                "est_err"),
    ("control.rate_controller='pid'",): ("pid",),
    ("energy.enabled=true",): ("battery",),
}


def _rows(b, field: str) -> int:
    a = getattr(b, field)
    return len(a[0]) if isinstance(a, tuple) else len(a)  # PidState: its first array


@pytest.mark.parametrize("over", list(FEATURES))
def test_a_feature_keeps_rows_only_when_on(over: tuple[str, ...]) -> None:
    base = load("paper-fig3", ["followers=5"])
    x = initial_state(base, build_trajectory(base.leader, base.trajectory_params))
    off, on = inner_buffers(base, x), inner_buffers(load("paper-fig3", ["followers=5", *over]), x)
    for field in FEATURES[over]:
        assert _rows(off, field) == 0, field
        assert _rows(on, field) == x.shape[0], field
    others = [f for o, fs in FEATURES.items() if o != over for f in fs]
    assert all(_rows(on, f) == 0 for f in others)
    assert np.array_equal(on.state, x) and len(on.ctrl.x_hat) == x.shape[0]
