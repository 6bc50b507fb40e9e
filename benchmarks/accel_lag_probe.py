"""How late a follower realises a desired acceleration: the lag the safety filter's margin covers.

``python benchmarks/accel_lag_probe.py``: one vehicle of paper-fig6 hovering, the desired
horizontal acceleration stepped from 0 to 2 m/s^2 at a control tick (100 Hz, held between
ticks), the full model (thrust/attitude stage, attitude and L1 rate loops, rotors, 1 kHz RK4)
flown; prints when the realised acceleration (velocity differences over a tick) reaches 50 %,
63 % and 90 % of its final value and the equivalent delay, the area between the step and the
response divided by the final value.
"""

from __future__ import annotations

import numpy as np

from skyflock.scenarios import load
from skyflock.sim.inner_loop import InnerLoop
from skyflock.sim.setup import build_trajectory, initial_state

STEP = 2.0  # [m/s^2]
TICKS = 60  # 0.6 s at 100 Hz; the step at tick 5


def response() -> tuple[np.ndarray, np.ndarray]:
    """(time after the step [s], realised x acceleration [m/s^2]) at each tick."""
    s = load("paper-fig6", ["followers=1", "transport=ideal"])
    st = initial_state(s, build_trajectory(s.leader, s.trajectory_params))[0:1].copy()
    st[0, 3:12] = 0.0
    inner = InnerLoop(s, st)
    sub = round(s.physics.rate / s.control.outer_rate)
    tick = 1.0 / s.control.outer_rate
    vel = []
    for k in range(TICKS):
        inner.set_acceleration(st, np.array([[STEP if k >= 5 else 0.0, 0.0, 0.0]]))
        st, _ = inner.run(st, sub)
        vel.append(st[0, 3])
    acc = np.diff(np.array(vel))[4:] / tick
    return np.arange(len(acc)) * tick, acc


def main() -> None:
    t, a = response()
    final = a[-1]
    for frac in (0.5, 0.63, 0.9):
        k = int(np.argmax(a >= frac * final))
        print(f"{frac:.0%} of the final {final:.3f} m/s^2 after {1e3 * t[k]:.0f} ms")
    delay = float(np.sum(1.0 - a / final) * (t[1] - t[0]))
    print(f"equivalent delay (area over the response / final value): {1e3 * delay:.0f} ms")


if __name__ == "__main__":
    main()
