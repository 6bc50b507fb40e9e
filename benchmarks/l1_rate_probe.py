"""Rate-loop probe behind the L1 tuning notes in docs/design.md.

Runs the L1 rate controller alone on the rotational dynamics (Table 1
inertia, rotational drag, gyroscopic terms; no motor limits) tracking a
1 rad/s square wave on roll, a sine on pitch and a constant on yaw for 2 s,
and prints the largest prediction error |xhat - x|_inf for several Q = q I.

    python benchmarks/l1_rate_probe.py
"""

from __future__ import annotations

import numpy as np

from skyflock.control import L1Params, L1RateController, design
from skyflock.dynamics import QuadrotorParams


def probe(q: float, dt: float = 1e-3, uncertainty: float = 0.0) -> tuple[float, float]:
    quad = QuadrotorParams()
    ctrl = L1RateController(design(L1Params(lyapunov_q=q), quad.inertia, dt))
    inertia = quad.inertia * (1.0 + uncertainty)
    x = np.zeros((1, 3))
    st = ctrl.initial_state(x)
    worst = 0.0
    track = 0.0
    sub = 10
    for n in range(int(2.0 / dt)):
        t = n * dt
        r = np.array([[np.sign(np.sin(2 * np.pi * t)), 0.5 * np.sin(5 * t), 0.2]])
        st, tau = ctrl.update(st, x, r, dt, None)
        for _ in range(sub):  # fine Euler sub-steps of the plant
            xd = (tau - quad.drag_rotational * x - np.cross(x, inertia * x)) / inertia
            x = x + (dt / sub) * xd
        worst = max(worst, float(np.max(np.abs(st.x_tilde))))
        if t > 1.0:
            track = max(track, float(np.abs(x[0, 2] - 0.2)))
    return worst, track


def main() -> None:
    print("q     uncertainty  max|x~|_inf [rad/s]  yaw tracking error after 1 s [rad/s]")
    for q in (1.0, 10.0):
        for unc in (0.0, 1.0):
            worst, track = probe(q, uncertainty=unc)
            print(f"{q:<5g} {unc:<12.0%} {worst:<20.3g} {track:.3g}")


if __name__ == "__main__":
    main()
