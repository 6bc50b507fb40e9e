"""A user rate controller: nonlinear dynamic inversion (NDI) with integral action.

Name it in a scenario as ``control.rate_controller = "examples.rates:NdiRate"`` (the module
must be importable: installed, on PYTHONPATH, or in the folder ``python -m skyflock`` runs
from), with its parameters in a ``[rate_params]`` table::

    [control]
    rate_controller = "examples.rates:NdiRate"

    [rate_params]
    bandwidth = 80.0

The law inverts the model's rotational dynamics (eq. 5 without the rotor gyroscopic term)
so that each axis follows d(w)/dt = bandwidth (r - w) + I_int, and integrates the rate
error into I_int (clamped) to remove what the model does not know.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from skyflock.dynamics import QuadrotorParams
from skyflock.jit import njit


@dataclass(frozen=True)
class NdiParams:
    """The [rate_params] table of NdiRate."""

    bandwidth: float = 80.0  # desired first-order rate response [1/s]
    ki: float = 800.0  # integral gain on the rate error [1/s^2]
    integrator_limit: float = 40.0  # |I_int| [rad/s^2]


class NdiGains(NamedTuple):
    bandwidth: float  # [1/s]
    ki: float  # [1/s^2]
    limit: float  # [rad/s^2]
    inertia: tuple[float, float, float]  # the model's I_x, I_y, I_z [kg m^2]
    drag: float  # k_r [N m s/rad]
    dt: float  # [s]


class NdiState(NamedTuple):
    integral: tuple[float, float, float]  # I_int [rad/s^2]


@njit(cache=True)
def _axis(g, a, e, integral):
    """Axis a: (wanted angular acceleration [rad/s^2], the new integral)."""
    lim = g.limit
    new = min(max(integral[a] + g.ki * e * g.dt, -lim), lim)
    return g.bandwidth * e + integral[a], new


@njit(cache=True)
def ndi_update(g, s, rates, rate_ref, applied, has_applied):
    """One step: tau = I (bandwidth e + I_int) + w x I w + k_r w."""
    p, q, r = rates
    ix, iy, iz = g.inertia
    a0, i0 = _axis(g, 0, rate_ref[0] - p, s.integral)
    a1, i1 = _axis(g, 1, rate_ref[1] - q, s.integral)
    a2, i2 = _axis(g, 2, rate_ref[2] - r, s.integral)
    tau = (ix * a0 + (iz - iy) * q * r + g.drag * p,
           iy * a1 + (ix - iz) * r * p + g.drag * q,
           iz * a2 + (iy - ix) * p * q + g.drag * r)
    return NdiState((i0, i1, i2)), tau


class NdiRate:
    """NDI rate controller with integral action (a ``skyflock.control.contracts.RateLaw``)."""

    Params = NdiParams

    @staticmethod
    def gains(params: NdiParams, vehicle: QuadrotorParams, dt: float) -> NdiGains:
        i = vehicle.inertia
        return NdiGains(params.bandwidth, params.ki, params.integrator_limit,
                        (float(i[0]), float(i[1]), float(i[2])), vehicle.drag_rotational, dt)

    @staticmethod
    def initial(gains: NdiGains, rates: tuple[float, float, float]) -> NdiState:
        return NdiState((0.0, 0.0, 0.0))

    update = staticmethod(ndi_update)
