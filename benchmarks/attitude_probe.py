"""Probe behind the attitude-loop note in docs/design.md.

One vehicle, true inertia twice the model's, position step of (0.3, 0.2, 0.1) m
from hover, 8 s, L1 rate loop: a plain proportional attitude loop (gain 20,
rate limit 4 rad/s; the square-root shape switched off by an unreachable
alpha) against the default square-root loop. Prints the final position error
and the largest pitch angle in the last 4 s.

    python benchmarks/attitude_probe.py
"""

from __future__ import annotations

import numpy as np

from skyflock.dynamics import POS, hover_state
from skyflock.scenarios import load
from skyflock.sim.inner_loop import InnerLoop
from skyflock.sim.outer_loop import leader_acceleration_of, outer_params


def probe(cascade: list[str], uncertainty: float = 1.0) -> tuple[float, float]:
    """(final position error [m], largest |pitch| after 4 s [rad]) of the step, with the
    ``control.*`` overrides ``cascade``, through the simulator's own loops."""
    s = load("paper-fig3", [*cascade, f"uncertainty.inertia={uncertainty}"])
    x = hover_state(np.array([[0.0, 0.0, 1.0]]))
    inner, p = InnerLoop(s, x), outer_params(s)
    target, zero = np.array([0.3, 0.2, 1.1]), np.zeros(3)
    pitch_late = 0.0
    sub = round(s.physics.rate / s.control.outer_rate)
    for k in range(int(8.0 * s.control.outer_rate)):
        inner.set_acceleration(x, leader_acceleration_of(p, x, (target, zero, zero)))
        x, _ = inner.run(x, sub)
        if (k + 1) / s.control.outer_rate > 4.0:
            pitch_late = max(pitch_late, abs(float(x[0, 7])))
    return float(np.linalg.norm(x[0, POS] - target)), pitch_late


def main() -> None:
    loops = {
        "proportional (gain 20, 4 rad/s)": [
            "control.attitude_gain=20", "control.max_rate=4", "control.max_angular_accel=1e5"],
        "square-root (defaults)": [],
    }
    print("attitude loop                      final position error [m]  max |pitch| t > 4 s [rad]")
    for name, c in loops.items():
        err, pitch = probe(c)
        print(f"{name:34s} {err:<25.3g} {pitch:.3g}")


if __name__ == "__main__":
    main()
