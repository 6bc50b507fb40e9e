"""A user formation law: a column, the followers in single file behind the leader.

    [formation]
    law = "examples.laws:Column"
    spacing = 2.0

    [formation_params]
    gap = 3.0

Follower i belongs at i * gap behind the leader, along the direction of its horizontal
velocity (along -x while it hovers), at its height, pulled there by a spring of stiffness
K_c (``formation.center_gain``); skyflock adds the repulsion between followers, the damping
of ``formation.damping_mode`` and the altitude hold of the horizontal plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from skyflock.formation import FormationParams
from skyflock.jit import njit


@dataclass(frozen=True)
class ColumnParams:
    """The [formation_params] table of Column."""

    gap: float = 3.0  # distance between neighbours in the column [m]
    turn_speed: float = 0.5  # below about this leader speed the column points along -x [m/s]


class ColumnGains(NamedTuple):
    gap: float  # [m]
    turn_speed: float  # [m/s]
    stiffness: float  # K_c [1/s^2]


@njit(cache=True)
def column_slot(g, i, leader_pos, leader_vel):
    hx, hy = leader_vel[0] + g.turn_speed, leader_vel[1]
    n = math.hypot(hx, hy)
    hx, hy = (hx / n, hy / n) if n > 0.0 else (1.0, 0.0)
    d = i * g.gap
    return (leader_pos[0] - d * hx, leader_pos[1] - d * hy, leader_pos[2])


@njit(cache=True)
def column_pull(g, i, x, leader_pos, leader_vel):
    s = column_slot(g, i, leader_pos, leader_vel)
    k = -g.stiffness
    return (k * (x[0] - s[0]), k * (x[1] - s[1]), k * (x[2] - s[2]))


@njit(cache=True)
def column_error(g, i, x, leader):
    s = column_slot(g, i, (leader[0], leader[1], leader[2]), (leader[3], leader[4], leader[5]))
    return math.hypot(x[0] - s[0], x[1] - s[1])


class Column:
    """Single file behind the leader (a ``skyflock.formation.laws.FormationLaw``)."""

    Params = ColumnParams

    @staticmethod
    def gains(params: ColumnParams, formation: FormationParams, followers: int) -> ColumnGains:
        if params.gap < formation.spacing:
            raise ValueError(f"gap {params.gap:g} m is below the spacing {formation.spacing:g} m")
        return ColumnGains(params.gap, params.turn_speed, formation.center_gain)

    pull = staticmethod(column_pull)
    error = staticmethod(column_error)
