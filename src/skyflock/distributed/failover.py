"""Backup leaders over DDS EXCLUSIVE ownership.

With ``failover.backups`` set, the leader and each backup (a follower id)
write ``LeaderState`` on one instance of ``skyflock_leader_state`` with
EXCLUSIVE ownership: the leader at ``LEADER_STRENGTH``, backups below it in
the order given. Every follower reads that topic for the formation's centre,
so DDS hands it the samples of the strongest writer whose liveliness holds
(automatic liveliness, lease ``failover.lease``). When the leader's process
dies, its lease runs out and the readers switch to the next backup's samples
without any message of ours.

A backup follows like everyone else while a stronger writer is heard; once
none has been heard for ``failover.lease`` it takes the leader's role: it
flies the leader's trajectory shifted to where it is (``Shifted``) and
publishes ``role = 0``. If a stronger writer comes back, it follows again.
"""

from __future__ import annotations

import math

import numpy as np

from ..comms.channel import DelayChannel
from ..comms.compat import info_of
from ..comms.dds import LinkStats
from ..comms.messages import LeaderState, VehicleState
from ..comms.validate import SampleValidator, ValidationLimits
from ..dynamics import EULER, POS, RATES, VEL
from ..scenarios.model import Scenario
from .endpoint import LeaderTopic, VehicleEndpoint

LEADER_STRENGTH = 1000  # the configured leader's ownership strength; backups: 999, 998, ...


def strength_of(s: Scenario, vid: int) -> int | None:
    """Ownership strength of vehicle ``vid``'s leader-state writer (None: it has none)."""
    if vid == 0:
        return LEADER_STRENGTH
    if vid in s.failover.backups:
        return LEADER_STRENGTH - 1 - s.failover.backups.index(vid)
    return None


def leader_topic(s: Scenario, vid: int) -> LeaderTopic | None:
    """What the endpoint of ``vid`` needs on the leader topic (None without failover)."""
    if not s.failover.backups:
        return None
    return LeaderTopic(s.failover.lease, strength_of(s, vid))


class LeaderLink:
    """One vehicle's side of the leader topic: publish (leader, backups), read (followers)."""

    def __init__(self, s: Scenario, vid: int, ep: VehicleEndpoint, limits: ValidationLimits,
                 start_at: float) -> None:
        self.s, self.vid, self.ep = s, vid, ep
        self.strength = strength_of(s, vid)
        self.validator = SampleValidator(s.vehicles, own_id=vid, limits=limits,
                                         leaders=frozenset({0, *s.failover.backups}))
        self.known = np.full(9, np.nan)  # position, velocity, acceleration of the leader
        self.stamp = -math.inf
        self.leader_id = -1  # the vehicle flying the leader role in the newest sample
        self.stronger_heard = start_at  # wall time a stronger writer was last heard
        self.links: dict[int, LinkStats] = {}  # per vehicle that flew the leader role
        self.seq = 0
        self.channel = DelayChannel(s.faults.delay, s.faults.jitter, (s.seed, vid, 1))
        self.takeovers: list[float] = []  # wall times this backup took the leader's role
        self.handbacks: list[float] = []

    def publish(self, now: float, state: np.ndarray, a_des: np.ndarray, leading: bool,
                mode: int) -> bool:
        """Write this vehicle's state as a leader candidate; False if DDS timed out."""
        if self.ep.leader_writer is None or self.strength is None:  # no writer without strength
            return True
        from cyclonedds.core import DDSException

        st = state[0]
        try:
            self.ep.leader_writer.write(LeaderState(0, self.strength, VehicleState(
                self.vid, self.seq + 1, now, st[POS].tolist(), st[VEL].tolist(),
                a_des[0].tolist(), st[EULER].tolist(), st[RATES].tolist(), 0 if leading else 1,
                mode)))
        except DDSException as exc:
            if exc.code != DDSException.DDS_RETCODE_TIMEOUT:
                raise
            return False
        self.seq += 1
        return True

    def receive(self, now: float, keep_age: float) -> None:
        """Take the owner's samples: validate, account, keep the newest."""
        if self.ep.leader_reader is None:
            return
        for smp in self.ep.leader_reader.take(N=4096):
            info = info_of(smp)
            if not info.valid_data:
                continue
            st = smp.state
            if self.validator.check(st, now, info.publication_handle) is not None:
                continue
            sample = (st.vehicle_id, smp.strength, st.seq, st.stamp,
                      (*st.position, *st.velocity, *st.acceleration))
            if self.channel.active:
                self.channel.push(now, sample)
            else:
                self._use(sample, now, keep_age)
        for sample in self.channel.ready(now):
            self._use(sample, now, keep_age)

    def _use(self, sample: tuple, now: float, keep_age: float) -> None:
        vid, strength, seq, stamp, values = sample
        if self.strength is not None and strength > self.strength:
            self.stronger_heard = max(self.stronger_heard, now)
        link = self.links.setdefault(vid, LinkStats())
        link.record(seq, stamp, now, self.s.failsafe.timeout, keep_age=stamp >= keep_age)
        if stamp >= self.stamp or vid != self.leader_id:
            self.known[:] = values
            self.stamp = stamp
            self.leader_id = vid

    def should_lead(self, now: float, leading: bool) -> bool:
        """A backup leads while no stronger writer has been heard for ``failover.lease``."""
        if self.strength is None or self.vid == 0:
            return self.vid == 0
        lead = now - self.stronger_heard > self.s.failover.lease
        if lead and not leading:
            self.takeovers.append(now)
        elif leading and not lead:
            self.handbacks.append(now)
        return lead
