"""The NumPy oracle of ``skyflock.control.l1``: the same equations over whole-swarm
arrays. That module documents the model; the tests check the compiled laws against this."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm, solve_continuous_lyapunov

from skyflock.control.l1 import L1Params

from .projection import clip_to_ball, project

Array = NDArray[np.float64]


@dataclass(frozen=True)
class L1Design:
    """Matrices derived once from the parameters, the model inertia and dt."""

    a_m: Array  # A_m (3, 3)
    p: Array  # P of eq. (18) (3, 3)
    q: Array  # Q (3, 3)
    k_g: Array  # feed-forward gain -(c^T A_m^-1 b)^-1 (3, 3)
    omega: Array  # I_M^-1 diagonal (3,) [1/(kg m^2)]
    phi: Array  # e^{A_m dt} (3, 3)
    gam: Array  # A_m^-1 (e^{A_m dt} - I) (3, 3)
    filter_decay: Array  # e^{-k omega dt} per axis (3,)
    params: L1Params = field(repr=False)
    dt: float = 0.0


def design(params: L1Params, model_inertia: Array, dt: float) -> L1Design:
    """Solve eq. (18) with SciPy and precompute the step matrices."""
    a_m = -params.reference_pole * np.eye(3)
    q = params.lyapunov_q * np.eye(3)
    # solve_continuous_lyapunov(A, B) solves A X + X A^H = B; eq. (18) is A^T P + P A = -Q.
    p = solve_continuous_lyapunov(a_m.T, -q)
    p = 0.5 * (p + p.T)
    k_g = -np.linalg.inv(np.linalg.inv(a_m))  # c = b = I
    phi = expm(a_m * dt)
    gam = np.linalg.solve(a_m, phi - np.eye(3))
    omega = 1.0 / np.asarray(model_inertia, dtype=float)
    decay = np.exp(-params.filter_gain * omega * dt)
    return L1Design(a_m, p, q, k_g, omega, phi, gam, decay, params, dt)


@dataclass(frozen=True)
class L1State:
    """Everything the L1 controller remembers, per vehicle (arrays (N, 3))."""

    x_hat: Array  # predicted body rates [rad/s]
    theta_hat: Array  # estimate of theta [1/s^2]
    sigma_hat: Array  # estimate of sigma [rad/s^2]
    u: Array  # filtered adaptive torque u_ad [N m] (tau = I_M A_m x + u_ad)
    x_tilde: Array  # last prediction error xhat - x [rad/s]
    tau: Array  # torque asked for at the last step [N m]


class L1RateController:
    """L1 adaptive body-rate controller, one :class:`L1Design` for the swarm."""

    name = "l1"

    def __init__(self, d: L1Design) -> None:
        self.design = d

    def initial_state(self, rates: Array) -> L1State:
        z = np.zeros_like(rates)
        return L1State(rates.copy(), z.copy(), z.copy(), z.copy(), z.copy(), z.copy())

    def update(
        self, state: L1State, rates: Array, rate_ref: Array, dt: float,
        applied: Array | None = None,
    ) -> tuple[L1State, Array]:
        """One control step; ``applied`` is the torque really produced since the last one."""
        d = self.design
        if dt != d.dt:
            raise ValueError(f"L1 design was made for dt={d.dt}, called with dt={dt}")
        prm = d.params
        x_hat, u_prev = state.x_hat, state.u
        if applied is not None:
            shortfall = applied - state.tau
            x_hat = x_hat + (d.omega * shortfall) @ d.gam.T
            u_prev = u_prev + shortfall  # anti-windup: the filter restarts from what was applied
        x_tilde = x_hat - rates
        xnorm = np.max(np.abs(rates), axis=1)
        px = x_tilde @ d.p  # P symmetric, b = I
        g_dt = prm.adaptation_rate * dt
        y_theta = -xnorm[:, None] * px
        theta = state.theta_hat + g_dt * project(
            state.theta_hat, y_theta, prm.theta_bound, prm.projection_epsilon
        )
        theta = clip_to_ball(theta, prm.theta_bound)
        sigma = state.sigma_hat + g_dt * project(
            state.sigma_hat, -px, prm.sigma_bound, prm.projection_epsilon
        )
        sigma = clip_to_ball(sigma, prm.sigma_bound)
        mu = theta * xnorm[:, None] + sigma
        # eq. (22), exact ZOH step of u_dot = -k omega u - k (mu - k_g r)
        target = -(mu - rate_ref @ d.k_g.T) / d.omega
        u = d.filter_decay * u_prev + (1.0 - d.filter_decay) * target
        # eq. (12), exact ZOH step with u, mu held
        drive = d.omega * u + mu
        x_next = x_hat @ d.phi.T + drive @ d.gam.T
        tau = (rates @ d.a_m.T) / d.omega + u  # u_m + u_ad
        return L1State(x_next, theta, sigma, u, x_tilde, tau), tau


@dataclass(frozen=True)
class BaselineState:
    """The baseline is static; kept for a uniform contract."""

    x_tilde: Array  # always zero: the baseline has no predictor [rad/s]


class BaselineRateController:
    """Non-adaptive rate loop with the same reference dynamics, for comparison.

    tau = I_M (a (r - x)) + x x (I_M x) + k_r x: a nominal-model inversion that
    gives x_dot = -a (x - r) exactly when the model is right, which is what L1
    recovers when it is not.
    """

    name = "baseline"

    def __init__(self, reference_pole: float, model_inertia: Array, drag_rotational: float):
        self.a = reference_pole
        self.inertia = np.asarray(model_inertia, dtype=float)
        self.k_r = drag_rotational

    def initial_state(self, rates: Array) -> BaselineState:
        return BaselineState(np.zeros_like(rates))

    def update(
        self, state: BaselineState, rates: Array, rate_ref: Array, dt: float,
        applied: Array | None = None,
    ) -> tuple[BaselineState, Array]:
        ix = self.inertia * rates
        tau = self.inertia * (self.a * (rate_ref - rates)) + np.cross(rates, ix) + self.k_r * rates
        return state, tau


def lyapunov_value(
    d: L1Design, x_tilde: Array, theta_hat: Array, sigma_hat: Array,
    theta_true: Array, sigma_true: Array,
) -> Array:
    """V of eq. (14) per vehicle (rows of (N, 3)):
    V = x~^T P x~ + (|thetahat - theta|^2 + |sigmahat - sigma|^2) / Gamma.

    Pass the prediction error and the estimates of the same instant: the
    ``x_tilde`` an update returns goes with the estimates it started from.
    """
    th = theta_hat - theta_true
    sg = sigma_hat - sigma_true
    quad = np.einsum("ij,jk,ik->i", x_tilde, d.p, x_tilde)
    return quad + (np.einsum("ij,ij->i", th, th) + np.einsum("ij,ij->i", sg, sg)) / (
        d.params.adaptation_rate
    )


def true_sigma(d: L1Design, rates_dot: Array, applied: Array) -> Array:
    """The uncertainty sigma(t) the simulator knows, taking theta = 0.

    With tau = I_M A_m x + u_ad, eq. (11) reads x_dot = A_m x + omega u_ad + sigma,
    so sigma = x_dot - A_m x - omega (tau - I_M A_m x) = x_dot - omega tau.
    """
    return rates_dot - d.omega * applied
