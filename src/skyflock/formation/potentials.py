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
HEADING_SPEED = 0.5  # [m/s] the wedge turns with the leader's velocity beyond about this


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
    # "ring" (the paper's potentials) | "wedge" (a V behind the leader) | a user's law,
    # "package.module:Name" (formation/laws.py), with its parameters in [formation_params]
    law: str = "ring"
    wedge_angle_deg: float = 30.0  # wedge: half-angle between its arms [deg]
    # separation safety filter on the law's command (formation/safety.py, docs/safety.md):
    # "none" (the law's command, unchanged) | "cbf" (control barrier functions, a small QP)
    safety: str = "none"
    safety_fraction: float = 0.95  # d_s / L [-]: the protected distance (0.9 L + 0.05 L for
    #                                the vehicle's lag, docs/safety.md; below L, where the
    #                                repulsion still spreads the followers)
    safety_range: float = 4.0  # [m] the other followers and the leader closer than this
    #                            enter a follower's filter
    # "distance": h = |dp|^2 - d_s^2, second order | "braking": h_b = phi(|dp| - d_s) + the
    # rate |dp|' (a closing speed the pair can still brake from at safety_braking)
    safety_barrier: str = "braking"
    safety_alpha1: float = 4.0  # alpha_1 [1/s]: psi_1 = h' + alpha_1 h (the barrier's rate)
    safety_alpha2: float = 4.0  # alpha_2 [1/s]: psi_1' + alpha_2 psi_1 >= 0 (its own rate)
    safety_braking: float = 1.0  # a_b [m/s^2]: braking barrier, the pair's relative braking
    safety_gamma: float = 12.0  # gamma [1/s]: braking barrier, h_b' >= -gamma h_b
    safety_accel: float = 4.0  # a_max [m/s^2] per axis: the filter's bound (or the law's own
    #                            command on an axis where that is larger)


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
    wedge: bool  # the wedge law (else the ring)
    arm_cos: float  # cos and sin of the wedge's half-angle [-]
    arm_sin: float


def formation_gains(p: FormationParams) -> FormationGains:
    horizontal = p.plane == "horizontal"
    a = math.radians(p.wedge_angle_deg)
    return FormationGains(
        radius=p.radius, spacing=p.spacing, center_gain=p.center_gain,
        repulsion_gain=p.repulsion_gain, damping=p.damping,
        relative=p.damping_mode == "relative", kdim=2 if horizontal else 3,
        altitude_offset=p.altitude_offset, wedge=p.law == "wedge", arm_cos=math.cos(a),
        arm_sin=math.sin(a),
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
def wedge_slot(i, leader_pos, leader_vel, f):
    """Where follower ``i`` (1..F) belongs in the wedge (Vec3) [m].

    Pair k = (i + 1) // 2 sits k r behind the leader along the two arms, odd i on the left
    and even i on the right, the arms at +-wedge_angle from the leader's backward heading,
    at the leader's height. The heading is the direction of the leader's horizontal
    velocity plus HEADING_SPEED along +x: +x at rest, the direction of flight when fast,
    continuous in between.
    """
    hx, hy = finite_or_zero(leader_vel[0]) + HEADING_SPEED, finite_or_zero(leader_vel[1])
    n = math.hypot(hx, hy)
    hx, hy = (hx / n, hy / n) if n > 0.0 else (1.0, 0.0)
    side = 1.0 if i % 2 == 1 else -1.0
    d = ((i + 1) // 2) * f.radius
    ax = -hx * f.arm_cos - side * hy * f.arm_sin  # the backward heading turned by +-angle
    ay = -hy * f.arm_cos + side * hx * f.arm_sin
    return (leader_pos[0] + d * ax, leader_pos[1] + d * ay, leader_pos[2])


@njit(cache=True, inline="always")
def formation_pull(x, i, leader_pos, leader_vel, f):
    """The shape's attraction (Vec3) [m/s^2]: the ring's centre force f_c of eq. (46), or
    the wedge's spring -K_c (xi - slot) to follower i's slot."""
    if f.wedge:
        slot = wedge_slot(i, leader_pos, leader_vel, f)
        k = -f.center_gain
        return (k * (x[0] - slot[0]), k * (x[1] - slot[1]), k * (x[2] - slot[2]))
    e0, e1, e2 = x[0] - leader_pos[0], x[1] - leader_pos[1], x[2] - leader_pos[2]
    if f.kdim == 2:
        e2 = 0.0
    coef = center_coefficient(math.sqrt(e0 * e0 + e1 * e1 + e2 * e2), f.radius, f.center_gain)
    return (e0 * coef, e1 * coef, e2 * coef)


@njit(cache=True, inline="always")
def follower_acceleration(x, i, leader_pos, leader_vel, leader_acc, rep, f, c):
    """u_i of eq. (27) [m/s^2] (Vec3) for follower ``i`` (1..F) in state ``x`` (12,).

    ``leader_*`` (Vec3) what the follower knows of the leader (NaN velocity or acceleration:
    unknown, taken as 0); ``rep`` (Vec3) the summed repulsion sum_j f_a,ij; ``f``
    FormationGains, ``c`` CascadeGains (kp, kd of the altitude hold on the horizontal plane).
    """
    lv = finite_vec(leader_vel)
    return shaped_acceleration(x, formation_pull(x, i, leader_pos, lv, f), leader_pos, lv,
                               leader_acc, rep, f, c)


@njit(cache=True, inline="always")
def finite_vec(v):
    """:func:`finite_or_zero` of each component of a Vec3."""
    return (finite_or_zero(v[0]), finite_or_zero(v[1]), finite_or_zero(v[2]))


@njit(cache=True, inline="always")
def shaped_acceleration(x, pull, leader_pos, lv, leader_acc, rep, f, c):
    """Eq. (27) around a given pull of the shape (the ring's, the wedge's or a user law's):
    pull + repulsion - damping (+ the leader's acceleration with relative damping), and on
    the horizontal plane the altitude hold; ``lv`` the leader's velocity, finite."""
    u0 = _axis(x, 0, pull, lv, leader_acc, rep, f)
    u1 = _axis(x, 1, pull, lv, leader_acc, rep, f)
    if f.kdim == 3:
        return (u0, u1, _axis(x, 2, pull, lv, leader_acc, rep, f))
    z_ref = leader_pos[2] + f.altitude_offset  # altitude hold at the leader's plus the offset
    return (u0, u1, c.kp * (z_ref - x[2]) + c.kd * (lv[2] - x[5]))


@njit(cache=True, inline="always")
def _axis(x, a, pull, lv, leader_acc, rep, f):
    """Component ``a`` of eq. (27): the shape's pull, repulsion, damping (and feed-forward)."""
    u = pull[a] + rep[a]
    if f.relative:
        return u + (-f.damping * (x[3 + a] - lv[a]) + finite_or_zero(leader_acc[a]))
    return u + -f.damping * x[3 + a]


@njit(cache=True, inline="always")
def radius_error(x, i, leader, f):
    """The formation error [m] of follower ``i`` in state ``x`` (12,), the leader in state
    ``leader`` (12,), in the formation plane: d_ci - r on the ring, the distance to its
    slot in the wedge."""
    if f.wedge:
        c = wedge_slot(i, (leader[0], leader[1], leader[2]), (leader[3], leader[4], leader[5]),
                       f)
    else:
        c = (leader[0], leader[1], leader[2])
    d2 = 0.0
    for a in range(f.kdim):
        e = x[a] - c[a]
        d2 += e * e
    return math.sqrt(d2) if f.wedge else math.sqrt(d2) - f.radius


@njit(cache=True, inline="always")
def shape_pull(g, i, x, leader_pos, leader_vel):
    """:func:`formation_pull` in the ``FormationLaw`` form (``formation/laws.py``)."""
    return formation_pull(x, i, leader_pos, leader_vel, g)


@njit(cache=True, inline="always")
def shape_error(g, i, x, leader):
    """:func:`radius_error` in the ``FormationLaw`` form."""
    return radius_error(x, i, leader, g)
