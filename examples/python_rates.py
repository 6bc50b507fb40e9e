"""A user rate controller in plain Python (NumPy, nothing for Numba): a PI rate loop.

    python -m skyflock run paper-fig3 --set control.rate_controller=examples.python_rates:PythonPi

Numba cannot compile it (``NamedTuple._replace``), so the simulation loop calls it in Python
at every physics step of every vehicle: slower than a compiled law (docs/extending.md says
how much), but any Python works.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from skyflock.dynamics import QuadrotorParams


@dataclass(frozen=True)
class PiParams:
    """The [rate_params] table of PythonPi."""

    kp: float = 100.0  # [1/s]
    ki: float = 1000.0  # [1/s^2]
    integrator_limit: float = 50.0  # [rad/s^2]


class PiGains(NamedTuple):
    kp: float
    ki: float
    limit: float
    inertia: tuple[float, float, float]  # model I_x, I_y, I_z [kg m^2]
    dt: float  # [s]


class PiState(NamedTuple):
    integral: tuple[float, float, float]  # [rad/s^2]


class PythonPi:
    """tau = I (kp e + I_int), I_int += ki e dt (clamped): a ``RateLaw`` in plain Python."""

    Params = PiParams

    @staticmethod
    def gains(params: PiParams, vehicle: QuadrotorParams, dt: float) -> PiGains:
        i = vehicle.inertia
        return PiGains(params.kp, params.ki, params.integrator_limit,
                       (float(i[0]), float(i[1]), float(i[2])), dt)

    @staticmethod
    def initial(gains: PiGains, rates: tuple[float, float, float]) -> PiState:
        return PiState((0.0, 0.0, 0.0))

    @staticmethod
    def update(g: PiGains, s: PiState, rates, rate_ref, applied, has_applied):
        e = np.subtract(rate_ref, rates)
        tau = np.multiply(g.inertia, g.kp * e + np.asarray(s.integral))
        integral = np.clip(np.add(s.integral, g.ki * e * g.dt), -g.limit, g.limit)
        new = s._replace(integral=tuple(float(v) for v in integral))
        return new, (float(tau[0]), float(tau[1]), float(tau[2]))
