"""Reject bad samples before any controller sees them, and count why.

A sample is rejected when it has a NaN or infinite field, a position beyond
``position_bound``, a speed beyond ``speed_bound``, a stamp further in the
future than ``future_tolerance``, a role that is not leader/follower or a mode
out of range, claims the leader role from a vehicle id that is not a
configured leader, comes from an id outside the swarm, is an impostor, or has
a sequence number that does not move forward for its writer (a repeat or a
step back).

Impostors: a vehicle id belongs to the first DDS writer heard using it; a
sample under that id from another writer is rejected while the owner has
been heard within ``rebind_after`` seconds (after that the id may move to a
new writer: a vehicle that restarted). A sample carrying the receiver's own
id is always an impostor (its own writer is ignored at the DDS level).
When the receiver knows the legitimate writers beforehand (the in-process
transport creates them), ids are pinned to them for good. Otherwise the
first writer wins, so a hostile program that speaks first under a free id
owns it: telling writers apart by their DDS handle stops a careless or
hostile program on the network, stopping a determined one needs DDS
Security's authentication.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

from .messages import VehicleState

REASONS = (
    "non_finite", "position_out_of_bounds", "speed_out_of_bounds", "stamp_in_future",
    "bad_role_or_mode", "unknown_vehicle", "false_leader", "impostor", "sequence_backwards",
)
MODES = range(0, 4)


@dataclass(frozen=True)
class ValidationLimits:
    position_bound: float = 1e4  # [m] |position| component limit
    speed_bound: float = 100.0  # [m/s]
    future_tolerance: float = 0.5  # [s] how far ahead of the receiver's clock a stamp may be
    rebind_after: float = 1.0  # [s] silence after which a vehicle id may change writer


@dataclass
class SampleValidator:
    """Per receiver: remembers each writer's last sequence number."""

    vehicles: int  # ids 0 .. vehicles-1 are the swarm
    own_id: int | None = None  # the receiver's id
    leaders: frozenset[int] = frozenset({0})
    limits: ValidationLimits = field(default_factory=ValidationLimits)
    last_seq: dict[int, int] = field(default_factory=dict)
    owner: dict[int, tuple[int, float]] = field(default_factory=dict)  # id -> (writer, last heard)
    pinned: dict[int, int] = field(default_factory=dict)  # id -> the only writer ever accepted
    rejected: Counter = field(default_factory=Counter)

    def pin(self, vid: int, writer: int) -> None:
        """Accept ``vid`` only from ``writer`` (a DDS publication handle), for good."""
        self.pinned[vid] = writer & 0xFFFF_FFFF_FFFF_FFFF

    def check(self, s: VehicleState, now: float, writer: int | None = None) -> str | None:
        """None if the sample is acceptable, else the reason (also counted).

        ``writer`` is the DDS publication handle the sample came from, if known.
        """
        reason = self._reason(s, now)
        if reason is None and writer is not None:
            reason = self._ownership(s.vehicle_id, writer, now)
        if reason is None:
            self.last_seq[s.vehicle_id] = s.seq
            if writer is not None:
                self.owner[s.vehicle_id] = (writer, now)
        else:
            self.rejected[reason] += 1
        return reason

    def _ownership(self, vid: int, writer: int, now: float) -> str | None:
        if vid in self.pinned:
            return None if self.pinned[vid] == writer & 0xFFFF_FFFF_FFFF_FFFF else "impostor"
        held = self.owner.get(vid)
        if held is None or held[0] == writer:
            return None
        if now - held[1] <= self.limits.rebind_after:
            return "impostor"
        self.last_seq.pop(vid, None)  # a new writer starts its own sequence
        return None

    def _reason(self, s: VehicleState, now: float) -> str | None:
        values = (s.stamp, *s.position, *s.velocity, *s.acceleration, *s.attitude, *s.rates)
        if not all(math.isfinite(v) for v in values):
            return "non_finite"
        if not 0 <= s.vehicle_id < self.vehicles:
            return "unknown_vehicle"
        if s.vehicle_id == self.own_id:
            return "impostor"
        if s.role not in (0, 1) or s.mode not in MODES:
            return "bad_role_or_mode"
        if s.role == 0 and s.vehicle_id not in self.leaders:
            return "false_leader"
        if any(abs(p) > self.limits.position_bound for p in s.position):
            return "position_out_of_bounds"
        if math.sqrt(sum(v * v for v in s.velocity)) > self.limits.speed_bound:
            return "speed_out_of_bounds"
        if s.stamp > now + self.limits.future_tolerance:
            return "stamp_in_future"
        last = self.last_seq.get(s.vehicle_id)
        held = self.owner.get(s.vehicle_id)
        if last is not None and s.seq <= last and (held is None or now - held[1] <= self.limits.rebind_after):
            return "sequence_backwards"
        return None
