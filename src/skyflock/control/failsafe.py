"""The follower's failsafe: link health -> behaviour, and the flight to the held point.

A follower flies the formation while the leader's newest data is fresher than
``failsafe.timeout``; once it is older (or never came) the follower holds the point where the
link was lost (``hold``) or, with ``land``, descends from it at ``land_speed`` to the ground,
flown by the position PD loop. Laws over whole-swarm arrays (the guard) and over one vehicle
(the acceleration), ``njit`` as every law.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ..jit import njit
from ..vec3 import ZERO, vec
from .cascade import position_pd
from .modes import Mode

FORMATION = int(Mode.FORMATION)


class FailsafeGains(NamedTuple):
    """The ``[failsafe]`` table as the compiled laws read it (:func:`failsafe_gains`)."""

    timeout: float  # leader data older than this -> failsafe [s]
    land: bool  # True: descend ("land"); False: hold the point ("hold")
    land_speed: float  # descent rate of "land" [m/s]
    mode: int  # the Mode a follower in failsafe reports (HOLD or LAND)
    period: float  # the outer tick the guard runs at [s]
    floor: float  # z where "land" ends: the ground plane [m]


def failsafe_gains(timeout: float, action: str, land_speed: float, period: float,
                   floor: float = 0.0) -> FailsafeGains:
    land = action == "land"
    return FailsafeGains(float(timeout), land, float(land_speed),
                         int(Mode.LAND if land else Mode.HOLD), float(period), float(floor))


@njit(cache=True)
def guard_update(g, fpos, age, lost, hold, modes, failsafe_time):
    """Decide each follower's mode from the age [s] of its newest leader sample.

    ``fpos`` (F, 3) follower positions; ``lost`` (F,) and ``hold`` (F, 3) the guard's state
    (in failsafe, and the point held); writes ``modes[1:]`` (row 0 is the leader) and adds
    the follower-seconds spent in failsafe this tick to ``failsafe_time[0]``.
    """
    count = 0
    for i in range(fpos.shape[0]):
        now_lost = not (math.isfinite(age[i]) and age[i] <= g.timeout)
        if now_lost and not lost[i]:
            for a in range(3):
                hold[i, a] = fpos[i, a]
        lost[i] = now_lost
        if now_lost:
            count += 1
    failsafe_time[0] += float(count) * g.period
    for i in range(fpos.shape[0]):
        if lost[i] and g.land:
            hold[i, 2] = max(hold[i, 2] - g.land_speed * g.period, g.floor)
        modes[i + 1] = g.mode if lost[i] else FORMATION


@njit(cache=True, inline="always")
def failsafe_acceleration(x, hold, g, c):
    """PD (``c``: CascadeGains) of a follower in state ``x`` (12,) to its held point (Vec3),
    descending at land_speed while above the ground with ``land``; returns a Vec3 [m/s^2]."""
    vz = -g.land_speed if g.land and hold[2] > g.floor else 0.0
    return position_pd(vec(x[0:3]), vec(x[3:6]), hold, (0.0, 0.0, vz), ZERO, c)
