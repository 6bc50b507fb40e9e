"""The control-rate loop: the leader's PD tracking, the follower guard and formation law.

``leader_command`` and ``follower_commands`` (compiled) call the laws of the role folders
(``control.cascade.position_pd``, ``control.failsafe``, ``formation.potentials``) for the
rows of a swarm; the tick loop (``sim/tick_loop.py``) runs them at every outer tick. The
Python functions below give the same laws to a caller with a transport's view in hand (an
agent flying one vehicle).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..comms.contracts import SwarmView
from ..control.cascade import CascadeGains, cascade_gains, position_pd
from ..control.failsafe import FailsafeGains, failsafe_acceleration, failsafe_gains, guard_update
from ..dynamics.quadrotor import QuadrotorModel, model
from ..formation.potentials import FormationGains, follower_acceleration, formation_gains
from ..jit import njit
from ..scenarios.model import Scenario
from ..vec3 import row, store, store_row
from .neighbours import repulsion_per_receiver

Array = NDArray[np.float64]


class OuterParams(NamedTuple):
    """Everything the control-rate laws read."""

    quad: QuadrotorModel
    cascade: CascadeGains
    formation: FormationGains
    failsafe: FailsafeGains


def outer_params(s: Scenario) -> OuterParams:
    fs = s.failsafe
    return OuterParams(
        quad=model(s.vehicle), cascade=cascade_gains(s.control),
        formation=formation_gains(s.formation),
        failsafe=failsafe_gains(fs.timeout, fs.action, fs.land_speed, 1.0 / s.control.outer_rate),
    )


@njit(cache=True)
def leader_command(p, x, ref, a_des):
    """The leader's PD tracking of ``ref`` (9,) = reference position, velocity, acceleration:
    its desired acceleration into ``a_des`` (3,)."""
    store(a_des, position_pd((x[0], x[1], x[2]), (x[3], x[4], x[5]), (ref[0], ref[1], ref[2]),
                             (ref[3], ref[4], ref[5]), (ref[6], ref[7], ref[8]), p.cascade))


@njit(cache=True)
def follower_commands(p, state, first_id, leader, rep, lost, hold, a_des):
    """Rows 1.. of ``a_des``: eq. (27) for the followers in formation, the failsafe PD to the
    held point for those ``lost``. Row i + 1 is follower ``first_id + i``; ``leader`` =
    (position, velocity, acceleration), each (F, 3): what each follower knows of the leader;
    ``rep`` (F, 3) each one's summed repulsion."""
    lp, lv, la = leader
    for i in range(rep.shape[0]):
        x = state[i + 1]
        if lost[i]:
            u = failsafe_acceleration(x, row(hold, i), p.failsafe, p.cascade)
        else:
            u = follower_acceleration(x, first_id + i, row(lp, i), row(lv, i), row(la, i),
                                      row(rep, i), p.formation, p.cascade)
        store_row(a_des, i + 1, u)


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


def follower_acceleration_of(p: OuterParams, fstate: Array, view: SwarmView,
                             guard: FollowerGuard, first_id: int = 1) -> Array:
    """Desired accelerations (F, 3) of followers ``first_id``.. in states ``fstate`` (F, 12)
    given what the transport's ``view`` says of the leader and the peers."""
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
    follower_commands(p, state, first_id, leader, rep, guard.lost, guard.hold_pos, a_des)
    return a_des[1:]


def leader_acceleration_of(p: OuterParams, state: Array,
                           ref: tuple[Array, Array, Array]) -> Array:
    """The leader's desired acceleration (1, 3) in state ``state`` (1, 12) for ``ref``."""
    a_des = np.empty((1, 3))
    leader_command(p, np.ascontiguousarray(state[0], dtype=float),
                   np.concatenate([np.asarray(r, dtype=float) for r in ref]), a_des[0])
    return a_des
