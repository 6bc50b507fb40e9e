"""The control-rate loop: the leader's PD tracking, the follower guard and formation law.

``leader_command`` and ``follower_commands`` (compiled) call the laws of the role folders
(``control.cascade.position_pd``, ``control.failsafe``, ``formation.potentials``) for the
rows of a swarm; the tick loop (``sim/tick_loop.py``) runs them at every outer tick. The
Python functions below give the same laws to a caller with a transport's view in hand (an
agent flying one vehicle).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..comms.contracts import SwarmView
from ..control.cascade import CascadeGains, cascade_gains, position_pd
from ..control.failsafe import FailsafeGains, failsafe_acceleration, failsafe_gains, guard_update
from ..control.plugins import position_law
from ..dynamics.quadrotor import QuadrotorModel, model
from ..formation.laws import formation_law
from ..formation.potentials import (
    FormationGains,
    finite_vec,
    formation_gains,
    formation_pull,
    shaped_acceleration,
)
from ..formation.safety import (
    MAX_NEIGHBOURS,
    MAX_ROWS,
    NEAR_COLUMNS,
    SafetyGains,
    safe_acceleration,
    safety_gains,
)
from ..jit import njit
from ..plugins import is_spec
from ..scenarios.model import Scenario
from ..vec3 import row, store, store_row
from .inner_loop import NoUserLaw
from .neighbours import near_per_receiver, repulsion_per_receiver

Array = NDArray[np.float64]


class OuterParams(NamedTuple):
    """Everything the control-rate laws read."""

    quad: QuadrotorModel
    cascade: CascadeGains
    formation: FormationGains  # the repulsion, damping and altitude hold of eq. (27)
    failsafe: FailsafeGains
    formation_user: bool  # a user formation law gives the shape's pull (its gains travel
    #                       apart, see inner_loop.user_rate)
    position_user: bool  # a user position controller gives the leader's acceleration
    safety: SafetyGains  # the separation filter on the followers' commands (formation.safety)


def outer_params(s: Scenario) -> OuterParams:
    fs = s.failsafe
    law, _ = user_formation_law(s)
    return OuterParams(
        quad=model(s.vehicle), cascade=cascade_gains(s.control),
        formation=formation_gains(s.formation),
        failsafe=failsafe_gains(fs.timeout, fs.action, fs.land_speed, 1.0 / s.control.outer_rate,
                                s.ground.height if s.ground.enabled else 0.0),
        formation_user=law is not None, position_user=is_spec(s.control.position_controller),
        safety=safety_gains(s.formation),
    )


def user_formation_law(s: Scenario) -> tuple[Any, Any]:
    """(law, gains) of the scenario's user formation law, or (None, NoUserLaw)."""
    if not is_spec(s.formation.law):
        return None, NoUserLaw(0.0)
    return formation_law(s.formation.law, dict(s.formation_params), s.formation, s.followers)


@njit(cache=True, inline="always")
def user_formation_pull(g, i, x, leader_pos, leader_vel):
    """Stands for a user's ``FormationLaw.pull`` in this module's loop (never called there);
    the loops compiled for a user law (``sim/plugins.py``) have the law's pull in its place."""
    return (0.0, 0.0, 0.0)


def user_position_law(s: Scenario) -> tuple[Any, Any]:
    """(law, gains) of the scenario's user position controller, or (None, NoUserLaw)."""
    if not is_spec(s.control.position_controller):
        return None, NoUserLaw(0.0)
    return position_law(s.control.position_controller, dict(s.position_params), s.vehicle,
                        s.control)


@njit(cache=True, inline="always")
def user_position_accel(g, x, pos_ref, vel_ref, acc_ref):
    """Stands for a user's ``PositionLaw.accel`` in this module's loop (never called there);
    the loops compiled for a user law (``sim/plugins.py``) have the law's accel instead."""
    return (0.0, 0.0, 0.0)


@njit(cache=True)
def leader_command(p, user, x, ref, a_des):
    """The leader's tracking of ``ref`` (9,) = reference position, velocity, acceleration:
    its desired acceleration into ``a_des`` (3,), by the PD loop or a user position
    controller (``user``: its gains)."""
    pr, vr, ar = (ref[0], ref[1], ref[2]), (ref[3], ref[4], ref[5]), (ref[6], ref[7], ref[8])
    if p.position_user:
        store(a_des, user_position_accel(user, x, pr, vr, ar))
    else:
        store(a_des, position_pd((x[0], x[1], x[2]), (x[3], x[4], x[5]), pr, vr, ar,
                                 p.cascade))


@njit(cache=True)
def follower_commands(p, user, state, first_id, leader, rep, guard, a_des):
    """Rows 1.. of ``a_des``: eq. (27) for the followers in formation, the failsafe PD to the
    held point for those ``lost``. Row i + 1 is follower ``first_id + i``; ``leader`` =
    (position, velocity, acceleration), each (F, 3): what each follower knows of the leader;
    ``rep`` (F, 3) each one's summed repulsion; ``guard`` = (lost (F,), hold (F, 3)), the
    failsafe's state; ``user`` a user formation law's gains."""
    lp, lv, la = leader
    lost, hold = guard
    for i in range(rep.shape[0]):
        x = state[i + 1]
        if lost[i]:
            u = failsafe_acceleration(x, row(hold, i), p.failsafe, p.cascade)
        else:
            lpi, lvi = row(lp, i), finite_vec(row(lv, i))
            if p.formation_user:
                pull = user_formation_pull(user, first_id + i, x, lpi, lvi)
            else:
                pull = formation_pull(x, first_id + i, lpi, lvi, p.formation)
            u = shaped_acceleration(x, pull, lpi, lvi, row(la, i), row(rep, i), p.formation,
                                    p.cascade)
        store_row(a_des, i + 1, u)


# long: the swarm's commands, what each follower knows of its neighbours and of the leader,
# its guard state, the scratch rows and the counters: a compiled loop takes its arrays one by one
@njit(cache=True)
def filter_commands(g, state, near, leader, lost, rows, a_des, stats):
    """Rows 1.. of ``a_des`` through the separation filter (``formation.safety``): row i + 1
    is follower i in ``state`` row i + 1; ``near`` = (neighbours (F, K, NEAR_COLUMNS),
    counts (F,)) as each follower knows them (``sim.neighbours.near``); ``leader`` =
    (position, velocity, acceleration), each (F, 3), used by the followers not ``lost``;
    ``rows`` (MAX_ROWS, 4) scratch; ``stats`` (2,) [largest residual [m/s^2], conflicts]."""
    nb, count = near
    lp, lv, la = leader
    for i in range(count.shape[0]):
        u, res, conflicts = safe_acceleration(
            row(a_des, i + 1), state[i + 1], nb[i], count[i],
            (row(lp, i), row(lv, i), row(la, i)), not lost[i], g, rows)
        store_row(a_des, i + 1, u)
        stats[0] = max(stats[0], res)
        stats[1] += conflicts


class SafetyBuffers:
    """Scratch of the separation filter for F followers and its counters."""

    def __init__(self, followers: int) -> None:
        self.near = np.zeros((followers, MAX_NEIGHBOURS, NEAR_COLUMNS))
        self.count = np.zeros(followers, dtype=np.int64)
        self.rows = np.zeros((MAX_ROWS, 4))
        self.stats = np.zeros(2)  # [largest residual [m/s^2], conflicts]


class FollowerGuard:
    """The failsafe guard's state for F followers (``control.failsafe.guard_update``)."""

    def __init__(self, p: OuterParams, followers: int) -> None:
        self.p = p
        self.hold_pos = np.zeros((followers, 3))
        self.lost = np.zeros(followers, dtype=bool)
        self._spent = np.zeros(1)
        self._modes = np.zeros(followers + 1, np.int8)

    @property
    def failsafe_time(self) -> float:
        """Follower-seconds spent in failsafe [s]."""
        return float(self._spent[0])

    def update(self, fpos: Array, leader_age: Array) -> NDArray[np.int8]:
        """Each follower's mode (F,) from the age [s] of its newest leader sample."""
        guard_update(self.p.failsafe, np.ascontiguousarray(fpos, dtype=float),
                     np.ascontiguousarray(leader_age, dtype=float), self.lost, self.hold_pos,
                     self._modes, self._spent)
        return self._modes[1:].copy()


# long: the agents' call, with the compiled copy of the loop and the filter's scratch they keep
def follower_acceleration_of(p: OuterParams, fstate: Array, view: SwarmView,
                             guard: FollowerGuard, first_id: int = 1,
                             commands: Any = None, user: Any = None,
                             safety: SafetyBuffers | None = None) -> Array:
    """Desired accelerations (F, 3) of followers ``first_id``.. in states ``fstate`` (F, 12)
    given what the transport's ``view`` says of the leader and the peers (``commands``: the
    compiled ``follower_commands`` to use, a copy with a user formation law's pull, and
    ``user`` that law's gains; ``safety``: the separation filter's scratch and counters, kept
    by the caller)."""
    f = fstate.shape[0]
    pos = np.ascontiguousarray(fstate[:, 0:3], dtype=float)
    peers = np.asarray(view.peer_position, dtype=float)
    if peers.ndim == 2:  # one picture shared by all: row i is follower i itself
        peers = np.broadcast_to(peers[None], (f, *peers.shape))
    rep = np.empty((f, 3))
    fg = p.formation
    repulsion_per_receiver(pos, np.ascontiguousarray(peers), fg.spacing, fg.repulsion_gain,
                           fg.kdim, rep)
    state = np.empty((f + 1, 12))  # the laws index followers from row 1
    state[1:] = fstate
    a_des = np.empty((f + 1, 3))
    c = np.ascontiguousarray
    leader = (c(view.leader_position, dtype=float), c(view.leader_velocity, dtype=float),
              c(view.leader_acceleration, dtype=float))
    (commands or follower_commands)(p, NoUserLaw(0.0) if user is None else user, state,
                                    first_id, leader, rep, (guard.lost, guard.hold_pos), a_des)
    if p.safety.enabled:
        sb = safety or SafetyBuffers(f)
        others = peer_states(peers, view.peer_velocity, f)
        if view.peer_age is not None:  # the peers and the leader where they are at this tick
            others, leader = moved_on(others, view.peer_age, leader, view.leader_age)
        near_per_receiver(pos, others, p.safety.kdim, p.safety.reach, sb.near, sb.count)
        filter_commands(p.safety, state, (sb.near, sb.count), leader, guard.lost, sb.rows,
                        a_des, sb.stats)
    return a_des[1:]


MOVE_ON_MAX = 1.0  # [s] a state older than this is moved on by this much only (a silent peer)


def moved_on(others: Array, age: Array, leader: tuple[Array, Array, Array],
             leader_age: Array | None) -> tuple[Array, tuple[Array, Array, Array]]:
    """Peer states ``others`` (F, P, 6) moved on at their velocity by their ``age`` (F, P) or
    (P,) [s], and the leader's (position, velocity, acceleration) by ``leader_age`` (F,) at
    its acceleration: where each is at the receiver's tick, for the separation filter (an
    unknown velocity moves nothing; ages beyond MOVE_ON_MAX count as MOVE_ON_MAX)."""
    out = others.copy()
    _move_peers(out, np.ascontiguousarray(np.broadcast_to(age, others.shape[:2]), dtype=float))
    if leader_age is None:
        return out, leader
    pos, vel, acc = (np.array(x, dtype=float) for x in leader)
    _move_leader(pos, vel, acc, np.ascontiguousarray(leader_age, dtype=float))
    return out, (pos, vel, acc)


@njit(cache=True)
def _move_peers(others, age):
    for i in range(others.shape[0]):
        for j in range(others.shape[1]):
            dt = min(max(age[i, j], -MOVE_ON_MAX), MOVE_ON_MAX)
            for a in range(3):
                v = others[i, j, 3 + a]
                if math.isfinite(v) and math.isfinite(dt):
                    others[i, j, a] += v * dt


@njit(cache=True)
def _move_leader(pos, vel, acc, age):
    for i in range(pos.shape[0]):
        dt = min(max(age[i], -MOVE_ON_MAX), MOVE_ON_MAX)
        if not math.isfinite(dt):
            continue
        for a in range(3):
            ac = acc[i, a] if math.isfinite(acc[i, a]) else 0.0
            v = vel[i, a] if math.isfinite(vel[i, a]) else 0.0
            pos[i, a] += v * dt + 0.5 * ac * dt * dt
            vel[i, a] += ac * dt


def peer_states(peers: Array, velocity: Array | None, f: int) -> Array:
    """(F, P, 6) peer positions ``peers`` (F, P, 3) and velocities (``velocity`` (P, 3) or
    (F, P, 3); None: unknown, NaN) as each receiver knows them."""
    out = np.full((*peers.shape[:2], 6), np.nan)
    out[:, :, 0:3] = peers
    if velocity is not None:
        out[:, :, 3:6] = velocity
    return out


def leader_acceleration_of(p: OuterParams, state: Array, ref: tuple[Array, Array, Array],
                           command: Any = None, user: Any = None) -> Array:
    """The leader's desired acceleration (1, 3) in state ``state`` (1, 12) for ``ref``
    (``command``: the compiled ``leader_command`` to use, a copy with a user position
    controller, and ``user`` its gains)."""
    a_des = np.empty((1, 3))
    (command or leader_command)(p, NoUserLaw(0.0) if user is None else user,
                                np.ascontiguousarray(state[0], dtype=float),
                                np.concatenate([np.asarray(r, dtype=float) for r in ref]),
                                a_des[0])
    return a_des
