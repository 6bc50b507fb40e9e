"""The ``ideal`` transport: every follower sees the true states, at once.

This is the paper's case without middleware (Fig. 3).
"""

from __future__ import annotations

import numpy as np

from .contracts import SwarmSnapshot, SwarmView


class IdealTransport:
    name = "ideal"

    def __init__(self, followers: int, leader_silent: tuple[float, ...] = ()) -> None:
        self.followers = followers
        self.leader_silent = leader_silent
        self._leader: tuple | None = None  # last (stamp, pos, vel, acc) the leader sent

    def exchange(self, snapshot: SwarmSnapshot) -> SwarmView:
        f = self.followers
        t = snapshot.stamp
        silent = bool(self.leader_silent) and self.leader_silent[0] <= t < self.leader_silent[1]
        if not silent or self._leader is None:
            self._leader = (t, snapshot.position[0].copy(), snapshot.velocity[0].copy(),
                            snapshot.acceleration[0].copy())
        stamp, pos, vel, acc = self._leader
        return SwarmView(
            leader_position=np.broadcast_to(pos, (f, 3)),
            leader_velocity=np.broadcast_to(vel, (f, 3)),
            leader_acceleration=np.broadcast_to(acc, (f, 3)),
            leader_age=np.full(f, t - stamp),
            leader_fresh=np.full(f, t == stamp),
            peer_position=snapshot.position[1:],
            peer_velocity=snapshot.velocity[1:],
        )

    def close(self) -> None:
        pass
