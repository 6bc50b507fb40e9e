"""Whole-swarm (N, ...) forms of skyflock's compiled laws for the law tests: each loops the
shipped per-vehicle function over rows (the law itself is not copied here)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skyflock.control.allocation import allocate as _allocate
from skyflock.control.cascade import CascadeParams, cascade_gains
from skyflock.control.l1 import L1Design, l1_gains
from skyflock.control.l1 import lyapunov_value as _lyapunov_value
from skyflock.control.l1 import true_sigma as _true_sigma
from skyflock.control.projection import clip_to_ball as _clip_to_ball
from skyflock.control.projection import convex_bound as _convex_bound
from skyflock.control.projection import project as _project
from skyflock.dynamics import QuadrotorParams, model
from skyflock.dynamics import derivative as _derivative
from skyflock.dynamics import euler_trig as _euler_trig
from skyflock.dynamics import mix as _mix
from skyflock.dynamics import rk4_step as _rk4_step
from skyflock.formation.potentials import FormationParams, formation_gains
from skyflock.formation.potentials import center_coefficient as _center_coefficient
from skyflock.formation.potentials import follower_acceleration as _follower_acceleration
from skyflock.sim.neighbours import Grid, repulsion, repulsion_per_receiver


def _rows(a: np.ndarray) -> list[tuple[float, ...]]:
    return [tuple(float(x) for x in r) for r in np.atleast_2d(np.asarray(a, dtype=float))]


@dataclass(frozen=True)
class RotorInputs:
    """What the rotors apply during one step (``dynamics.quadrotor.mix`` of f_i)."""

    torque: np.ndarray  # (N, 3) [N m]
    thrust: np.ndarray  # (N,) [N]
    omega_sum: np.ndarray  # (N,) [rad/s]

    @classmethod
    def from_forces(cls, forces: np.ndarray, params: QuadrotorParams) -> RotorInputs:
        m = model(params)
        out = [_mix(f, m) for f in _rows(forces)]
        return cls(np.array([o[0] for o in out]), np.array([o[1] for o in out]),
                   np.array([o[2] for o in out]))


def mix(forces: np.ndarray, params: QuadrotorParams) -> tuple[np.ndarray, np.ndarray]:
    r = RotorInputs.from_forces(forces, params)
    return r.torque, r.thrust


def derivative(state: np.ndarray, inputs: RotorInputs, params: QuadrotorParams,
               inertia: np.ndarray, wind: np.ndarray | None = None) -> np.ndarray:
    """``wind`` (N, 3) [m/s] or None (calm air)."""
    m, out = model(params), np.empty_like(state, dtype=float)
    w = np.zeros((state.shape[0], 3)) if wind is None else wind
    for v in range(state.shape[0]):
        _derivative(np.ascontiguousarray(state[v], dtype=float), float(inputs.thrust[v]),
                    _rows(inputs.torque[v])[0], float(inputs.omega_sum[v]),
                    _rows(inertia[v])[0], _rows(w[v])[0], m, out[v])
    return out


def rk4_step(state: np.ndarray, inputs: RotorInputs, params: QuadrotorParams,
             inertia: np.ndarray, dt: float) -> np.ndarray:
    m, x = model(params), np.array(state, dtype=float)
    k1, work = derivative(state, inputs, params, inertia), np.empty((4, 12))
    for v in range(x.shape[0]):
        _rk4_step(x[v], _euler_trig(x[v]), k1[v], float(inputs.thrust[v]),
                  _rows(inputs.torque[v])[0], float(inputs.omega_sum[v]),
                  _rows(inertia[v])[0], (0.0, 0.0, 0.0), m, dt, work)
    return x


def allocate(torque: np.ndarray, thrust: np.ndarray, params: QuadrotorParams) -> np.ndarray:
    m = model(params)
    return np.array([_allocate(t, float(u), m) for t, u in
                     zip(_rows(torque), np.atleast_1d(thrust), strict=True)])


def project(theta: np.ndarray, y: np.ndarray, theta_max: float, eps: float) -> np.ndarray:
    """``control.projection.project`` of each row (3-vectors)."""
    return np.array([_project(t, v, theta_max, eps)
                     for t, v in zip(_rows(theta), _rows(y), strict=True)])


def clip_to_ball(theta: np.ndarray, theta_max: float) -> np.ndarray:
    return np.array([_clip_to_ball(t, theta_max) for t in _rows(theta)])


def convex_bound(theta: np.ndarray, theta_max: float, eps: float) -> np.ndarray:
    return np.array([_convex_bound(t, theta_max, eps) for t in _rows(theta)])


def lyapunov_value(d: L1Design, x_tilde: np.ndarray, theta_hat: np.ndarray,
                   sigma_hat: np.ndarray, theta_true: np.ndarray,
                   sigma_true: np.ndarray) -> np.ndarray:
    """V of eq. (14) of each row (``control.l1.lyapunov_value``)."""
    g = l1_gains(d)
    return np.array([_lyapunov_value(g, *r) for r in zip(
        _rows(x_tilde), _rows(theta_hat), _rows(sigma_hat), _rows(theta_true),
        _rows(sigma_true), strict=True)])


def true_sigma(d: L1Design, rates_dot: np.ndarray, applied: np.ndarray) -> np.ndarray:
    g = l1_gains(d)
    return np.array([_true_sigma(g, a, b)
                     for a, b in zip(_rows(rates_dot), _rows(applied), strict=True)])


def center_force(pos: np.ndarray, center: np.ndarray, radius: float, gain: float) -> np.ndarray:
    """f_c of each row of (N, k) (``formation.potentials.center_coefficient``)."""
    diff = np.asarray(pos, dtype=float) - center
    coef = [_center_coefficient(float(d), radius, gain) for d in np.linalg.norm(diff, axis=1)]
    return diff * np.array(coef)[:, None]


def _padded(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    out = np.zeros((*a.shape[:-1], 3))
    out[..., : a.shape[-1]] = a
    return np.ascontiguousarray(out)


def repulsive_force(pos: np.ndarray, spacing: float, gain: float,
                    peers: np.ndarray | None = None) -> np.ndarray:
    """sum_j f_a,ij on each row of (N, k), k = 2 or 3, through the simulator's neighbour
    search (``sim.neighbours``): ``peers`` as in the agents' view (None: the same array)."""
    k, n = pos.shape[1], pos.shape[0]
    p3, out = _padded(pos), np.zeros((n, 3))
    if peers is None:
        grid = Grid(n)
        repulsion(p3, k, spacing, gain, out, grid.cells, grid.heads, grid.nxt)
    else:
        q = _padded(peers)
        if q.ndim == 2:
            q = np.ascontiguousarray(np.broadcast_to(q[None], (n, *q.shape)))
        repulsion_per_receiver(p3, q, spacing, gain, k, out)
    return out[:, :k]


def formation_acceleration(pos: np.ndarray, vel: np.ndarray, leader_pos: np.ndarray,
                           leader_vel: np.ndarray, leader_acc: np.ndarray, peer_pos: np.ndarray,
                           prm: FormationParams,
                           cascade: CascadeParams | None = None) -> np.ndarray:
    """``formation.potentials.follower_acceleration`` of each follower (N, 3)."""
    k = 2 if prm.plane == "horizontal" else 3
    rep = _padded(repulsive_force(pos[:, :k], prm.spacing, prm.repulsion_gain, peer_pos[..., :k]))
    f, c = formation_gains(prm), cascade_gains(cascade or CascadeParams())
    x = np.zeros((len(pos), 12))
    x[:, 0:3], x[:, 3:6] = pos, vel
    return np.array([_follower_acceleration(x[i], i + 1, *(_rows(a[i])[0] for a in (
        leader_pos, leader_vel, leader_acc, rep)), f, c) for i in range(len(pos))])
