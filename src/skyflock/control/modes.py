"""Flight modes published by each vehicle (int8 on the wire)."""

from __future__ import annotations

from enum import IntEnum


class Mode(IntEnum):
    TRACK = 0  # leader: flying its trajectory
    FORMATION = 1  # follower: potential-field formation around the leader
    HOLD = 2  # failsafe: hold position at current altitude
    LAND = 3  # failsafe: descend slowly where it is


class Role(IntEnum):
    LEADER = 0
    FOLLOWER = 1
