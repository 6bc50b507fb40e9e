"""Potential-field formation law, eq. (26)-(50), for any number of followers.

Each follower is driven as the double integrator of eq. (26), x_i'' = u_i, with
eq. (27):
    u_i = f_c,i + sum_j f_a,ij - b x_i'
    f_c,i  = -grad V_c,i,  V_c,i  = 1/2 K_c (d_ci - r)^2,          d_ci = |xi_i - xi_c|
    f_a,ij = -grad V_a,ij, V_a,ij = 1/2 K_a (d_ij - L)^2 if d_ij < L, d_ij = |xi_i - xi_j|
Gradients (eq. 46 and eq. 50, corrected):
    f_c,i  = -K_c (d_ci - r) / d_ci (xi_i - xi_c)
    f_a,ij = -K_a (d_ij - L) / d_ij (xi_i - xi_j)   for d_ij < L (a push apart)
The paper's eq. (50) adds the x and y components into one scalar
((x_i - x_j)^T + (y_i - y_j)^T); the gradient is the vector (xi_i - xi_j) as
above, and eq. (42) likewise sums the partial derivatives where the gradient
stacks them.

Damping: ``absolute`` is the paper's -b x_i' (it lags a moving leader by
b |v_L| / K_c in steady state); ``relative`` damps the velocity relative to
the leader and feeds the leader's acceleration forward,
    u_i = f_c,i + sum_j f_a,ij - b (x_i' - x_L') + x_L'',
which holds the ring on a moving leader.

The laws are ``njit`` functions of one follower (:func:`follower_acceleration`) or one
distance (:func:`center_coefficient`, :func:`repulsion_coefficient`), gains in one
:class:`FormationGains` record; the simulator's neighbour search (``sim/neighbours.py``)
sums the repulsion over the pairs closer than L with :func:`repulsion_coefficient`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from ..jit import njit

COINCIDENT = 1e-9  # [m] closer than this, two points have no direction: no force
LARGEST = 1.7976931348623157e308  # the largest float: what an infinite input is clipped to


@dataclass(frozen=True)
class FormationParams:
    """Formation shape and gains."""

    radius: float = 3.0  # r [m], distance from the leader
    spacing: float = 2.0  # L [m], minimum follower separation (paper: 2)
    center_gain: float = 2.0  # K_c [1/s^2]
    repulsion_gain: float = 15.0  # K_a [1/s^2]
    damping: float = 2.5  # b [1/s]
    damping_mode: str = "absolute"  # "absolute" (paper) or "relative" (+ leader feed-forward)
    plane: str = "horizontal"  # "horizontal" (paper, altitude hold) or "3d"
    altitude_offset: float = 0.0  # follower altitude minus leader altitude [m] (horizontal)


class FormationGains(NamedTuple):
    """:class:`FormationParams` as the compiled laws read them (:func:`formation_gains`)."""

    radius: float  # r [m]
    spacing: float  # L [m]
    center_gain: float  # K_c [1/s^2]
    repulsion_gain: float  # K_a [1/s^2]
    damping: float  # b [1/s]
    relative: bool  # damping relative to the leader, with its acceleration fed forward
    kdim: int  # 2: the horizontal plane (altitude held by the PD loop); 3: 3D
    altitude_offset: float  # [m], horizontal plane only


def formation_gains(p: FormationParams) -> FormationGains:
    horizontal = p.plane == "horizontal"
    return FormationGains(
        radius=p.radius, spacing=p.spacing, center_gain=p.center_gain,
        repulsion_gain=p.repulsion_gain, damping=p.damping,
        relative=p.damping_mode == "relative", kdim=2 if horizontal else 3,
        altitude_offset=p.altitude_offset,
    )


def ring_fits(followers: int, radius: float, spacing: float) -> bool:
    """N followers evenly on a circle of radius r are at least L apart."""
    if followers <= 1:
        return True
    return 2.0 * radius * math.sin(math.pi / followers) >= spacing * (1.0 - 1e-12)


def min_ring_radius(followers: int, spacing: float) -> float:
    """Smallest r with N followers at spacing L on a ring: L / (2 sin(pi/N))."""
    if followers <= 1:
        return 0.0
    return spacing / (2.0 * math.sin(math.pi / followers))


@njit(cache=True, inline="always")
def center_coefficient(d, radius, gain):
    """f_c = coef (xi - xi_c) at distance d [m] from the centre: -K_c (d - r) / d (eq. 46);
    0 closer than COINCIDENT (no direction)."""
    return -gain * (d - radius) / d if d > COINCIDENT else 0.0


@njit(cache=True, inline="always")
def repulsion_coefficient(d, spacing, gain):
    """f_a,ij = coef (xi_i - xi_j) at distance d [m]: K_a (L - d) / d for d < L (eq. 50,
    corrected), else 0; 0 too closer than COINCIDENT and for a distance that is not finite."""
    if math.isfinite(d) and COINCIDENT < d < spacing:
        return gain * (spacing - d) / d
    return 0.0


@njit(cache=True, inline="always")
def finite_or_zero(x):
    """NaN (nothing known) -> 0, +-inf -> +-the largest float, else x."""
    if math.isnan(x):
        return 0.0
    if math.isinf(x):
        return LARGEST if x > 0 else -LARGEST
    return x


@njit(cache=True, inline="always")
def follower_acceleration(x, leader_pos, leader_vel, leader_acc, rep, f, c):
    """u_i of eq. (27) [m/s^2] (Vec3) for a follower in state ``x`` (12,).

    ``leader_*`` (Vec3) what the follower knows of the leader (NaN velocity or acceleration:
    unknown, taken as 0); ``rep`` (Vec3) the summed repulsion sum_j f_a,ij; ``f``
    FormationGains, ``c`` CascadeGains (kp, kd of the altitude hold on the horizontal plane).
    """
    e0, e1, e2 = x[0] - leader_pos[0], x[1] - leader_pos[1], x[2] - leader_pos[2]
    if f.kdim == 2:
        e2 = 0.0
    coef = center_coefficient(math.sqrt(e0 * e0 + e1 * e1 + e2 * e2), f.radius, f.center_gain)
    lv = (finite_or_zero(leader_vel[0]), finite_or_zero(leader_vel[1]),
          finite_or_zero(leader_vel[2]))
    u0 = _axis(x, 0, leader_pos, lv, leader_acc, rep, coef, f)
    u1 = _axis(x, 1, leader_pos, lv, leader_acc, rep, coef, f)
    if f.kdim == 3:
        return (u0, u1, _axis(x, 2, leader_pos, lv, leader_acc, rep, coef, f))
    z_ref = leader_pos[2] + f.altitude_offset  # altitude hold at the leader's plus the offset
    return (u0, u1, c.kp * (z_ref - x[2]) + c.kd * (lv[2] - x[5]))


@njit(cache=True, inline="always")
def _axis(x, a, leader_pos, lv, leader_acc, rep, coef, f):
    """Component ``a`` of eq. (27): centre force, repulsion, damping (and feed-forward)."""
    u = (x[a] - leader_pos[a]) * coef + rep[a]
    if f.relative:
        return u + (-f.damping * (x[3 + a] - lv[a]) + finite_or_zero(leader_acc[a]))
    return u + -f.damping * x[3 + a]


@njit(cache=True, inline="always")
def radius_error(x, leader, f):
    """d_ci - r [m] of a follower in state ``x`` from the leader's ``leader`` (both (>= 3,)),
    in the formation plane."""
    d2 = 0.0
    for a in range(f.kdim):
        e = x[a] - leader[a]
        d2 += e * e
    return math.sqrt(d2) - f.radius
