"""The ``ideal`` transport: every follower sees the true states, at once.

This is the paper's case without middleware (Fig. 3).
"""

from __future__ import annotations

import numpy as np

from .contracts import SwarmSnapshot, SwarmView


class IdealTransport:
    name = "ideal"

    def __init__(self, followers: int) -> None:
        self.followers = followers

    def exchange(self, snapshot: SwarmSnapshot) -> SwarmView:
        f = self.followers
        return SwarmView(
            leader_position=np.broadcast_to(snapshot.position[0], (f, 3)),
            leader_velocity=np.broadcast_to(snapshot.velocity[0], (f, 3)),
            leader_acceleration=np.broadcast_to(snapshot.acceleration[0], (f, 3)),
            leader_age=np.zeros(f),
            leader_fresh=np.ones(f, dtype=bool),
            peer_position=snapshot.position[1:],
        )

    def close(self) -> None:
        pass
