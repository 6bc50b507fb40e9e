"""Contract of the comms role: how vehicles learn each other's states.

Every ``comm`` tick the simulator hands the transport a :class:`SwarmSnapshot`
(what each vehicle would publish) and gets back a :class:`SwarmView`: what
each follower's readers have delivered. Controllers only ever see the view.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SwarmSnapshot:
    """What every vehicle publishes; index 0 is the leader. Arrays (N, ...)."""

    stamp: float  # [s] time of the tick (sim time in lockstep, wall time in real time)
    position: Array  # (N, 3) [m] world
    velocity: Array  # (N, 3) [m/s] world
    acceleration: Array  # (N, 3) [m/s^2] commanded acceleration of the position loop
    euler: Array  # (N, 3) [rad] roll, pitch, yaw
    rates: Array  # (N, 3) [rad/s] body
    mode: NDArray[np.int8]  # (N,) see control.modes


@dataclass(frozen=True)
class SwarmView:
    """What the followers know after a tick. F = number of followers."""

    leader_position: Array  # (F, 3) last leader position each follower received
    leader_velocity: Array  # (F, 3)
    leader_acceleration: Array  # (F, 3)
    leader_age: Array  # (F,) [s] tick time minus the stamp of that sample
    leader_fresh: NDArray[np.bool_]  # (F,) a sample arrived in time
    # (F, 3) follower positions as all know them, or (F, F, 3) per receiver (NaN = unknown)
    peer_position: Array
    # velocities [m/s] in the same layout as peer_position (the separation filter reads them);
    # None: not given (taken as unknown)
    peer_velocity: Array | None = None
    # [s] how old each peer's state is at the receiver's tick, in peer_position's layout
    # without the last axis; with it, the separation filter moves each peer on by its
    # velocity over that age, and the leader by leader_age at its acceleration (the
    # formation law takes the states as received). None: not given (taken as they are)
    peer_age: Array | None = None


class Transport(Protocol):
    """Moves snapshots to views; ``ideal`` is direct, later ones go over DDS."""

    name: str

    def exchange(self, snapshot: SwarmSnapshot) -> SwarmView: ...

    def close(self) -> None: ...
