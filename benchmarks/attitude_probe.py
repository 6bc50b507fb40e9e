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

from skyflock.control import (
    CascadeParams,
    L1Params,
    L1RateController,
    design,
    position_pd,
    rate_reference,
    thrust_and_attitude,
)
from skyflock.control.allocation import allocate
from skyflock.dynamics import (
    EULER,
    POS,
    RATES,
    VEL,
    QuadrotorParams,
    RotorInputs,
    hover_state,
    rk4_step,
    saturate,
)


def probe(cascade: CascadeParams, uncertainty: float = 1.0,
          dt: float = 1e-3) -> tuple[float, float]:
    q = QuadrotorParams()
    ctrl = L1RateController(design(L1Params(), q.inertia, dt))
    true_inertia = (q.inertia * (1.0 + uncertainty))[None]
    s = hover_state(np.array([[0.0, 0.0, 1.0]]))
    st = ctrl.initial_state(s[:, RATES])
    target = np.array([[0.3, 0.2, 1.1]])
    zero = np.zeros((1, 3))
    applied = None
    pitch_late = 0.0
    for k in range(int(8.0 / dt)):
        if k % 10 == 0:
            a = position_pd(s[:, POS], s[:, VEL], target, zero, zero, cascade)
            thrust, eul_d = thrust_and_attitude(a, np.zeros(1), s[:, VEL], s[:, EULER], q, cascade)
        rr = rate_reference(s[:, EULER], eul_d, cascade)
        st, tau = ctrl.update(st, s[:, RATES], rr, dt, applied)
        inputs = RotorInputs.from_forces(saturate(allocate(tau, thrust, q), q), q)
        applied = inputs.torque
        s = rk4_step(s, inputs, q, true_inertia, dt)
        if k * dt > 4.0:
            pitch_late = max(pitch_late, abs(float(s[0, 7])))
    return float(np.linalg.norm(s[0, POS] - target[0])), pitch_late


def main() -> None:
    loops = {
        "proportional (gain 20, 4 rad/s)": CascadeParams(
            attitude_gain=20.0, max_rate=4.0, max_angular_accel=1e9),
        "square-root (defaults)": CascadeParams(),
    }
    print("attitude loop                      final position error [m]  max |pitch| t > 4 s [rad]")
    for name, c in loops.items():
        err, pitch = probe(c)
        print(f"{name:34s} {err:<25.3g} {pitch:.3g}")


if __name__ == "__main__":
    main()
