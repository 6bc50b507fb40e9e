"""One vehicle's DDS endpoint: participant, state writer/reader, config topic,
and a listener that only enqueues events (no DDS calls on DDS threads).

With neighbourhoods by cell (``comms.cells``) the state writer and reader live in
partitions that follow the vehicle: :meth:`VehicleEndpoint.write_to` and
:meth:`VehicleEndpoint.read_from` move them.
"""

from __future__ import annotations

import dataclasses
import hashlib
import queue
import time
from dataclasses import dataclass

from cyclonedds.core import Listener, Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter, Publisher
from cyclonedds.sub import DataReader, Subscriber
from cyclonedds.topic import Topic

from ..comms.compat import info_of, requested_deadline_missed
from ..comms.config import WRITER_CACHE, cyclone_xml, loss_internal
from ..comms.dds import close, open_domain
from ..comms.messages import (
    FORMATION_CONFIG_TOPIC,
    LEADER_STATE_TOPIC,
    VEHICLE_STATE_TOPIC,
    FormationConfig,
    LeaderState,
    VehicleState,
)
from ..comms.qos import CONFIG_QOS, QosProfile


@dataclass(frozen=True)
class LinkEvent:
    """A DDS status change, as the listener saw it (plain values only)."""

    kind: str  # deadline_missed | liveliness_changed | incompatible_qos | sample_lost | matched
    wall: float  # time.time() when it was seen
    total: int = 0
    alive: int = 0
    not_alive: int = 0


@dataclass(frozen=True)
class LeaderTopic:
    """The leader-state topic of a swarm with backup leaders (EXCLUSIVE ownership).

    Every reader gets the samples of the strongest writer whose liveliness
    holds; when it dies (no assertion within ``lease``), the next one's.
    """

    lease: float  # [s] liveliness lease of the writers
    strength: int | None = None  # this process's writer strength; None: read only

    def qos(self, profile: QosProfile) -> Qos:
        p = dataclasses.replace(profile, liveliness="automatic", lease=self.lease)
        return Qos(*p.to_qos(), Policy.Ownership.Exclusive)


class _EventListener(Listener):
    """Turns DDS callbacks into queue entries; does nothing else."""

    def __init__(self, events: queue.SimpleQueue) -> None:
        super().__init__()
        self.events = events

    def on_requested_deadline_missed(self, reader, status) -> None:
        self.events.put(LinkEvent("deadline_missed", time.time(), total=status.total_count))

    def on_liveliness_changed(self, reader, status) -> None:
        self.events.put(LinkEvent("liveliness_changed", time.time(),
                                  alive=status.alive_count, not_alive=status.not_alive_count))

    def on_requested_incompatible_qos(self, reader, status) -> None:
        self.events.put(LinkEvent("incompatible_qos", time.time(), total=status.total_count))

    def on_sample_lost(self, reader, status) -> None:
        self.events.put(LinkEvent("sample_lost", time.time(), total=status.total_count))

    def on_subscription_matched(self, reader, status) -> None:
        self.events.put(LinkEvent("matched", time.time(), total=status.current_count))


class VehicleEndpoint:
    """The DDS side of one vehicle process (``security``: a <Security> section, or none)."""

    # long: the keyword-only settings of one vehicle's DDS endpoint (interface, peers, security,
    # loss, which readers and writers, partitions), each with its default
    def __init__(self, domain_id: int, tag: str | None, profile: QosProfile, *,
                 interface: str = "lo", xml: str | None = None, reader: bool = True,
                 leader: bool = False, max_participants: int = 120, xmit_loss: float = 0.0,
                 peers: tuple[str, ...] | None = None, leader_topic: LeaderTopic | None = None,
                 security: str = "", partitions: tuple[str, list[str]] | None = None) -> None:
        """``partitions``: (where the state writer writes, what the reader reads) with
        neighbourhoods by cell; None: the default partition."""
        self.domain = open_domain(domain_id, xml or cyclone_xml(
            tag, interface, peers=peers, max_participants=max_participants,
            extra_internal=WRITER_CACHE + loss_internal(xmit_loss), security=security))
        self.participant = DomainParticipant(domain_id)
        self.qos = qos = profile.to_qos()
        self.topic = topic = Topic(self.participant, VEHICLE_STATE_TOPIC, VehicleState, qos=qos)
        self.events: queue.SimpleQueue = queue.SimpleQueue()
        self.reader: DataReader | None = None
        self._writers: dict[str, DataWriter] = {}  # partition -> the state writer there
        self._owners: dict[int, int] = {}  # publication handle -> its participant's digest
        self._missed_before = 0  # deadline misses of the readers read_from retired
        self._subscribers: dict[DataReader, Subscriber] = {}  # reader -> its own subscriber
        self.write_partition: str | None = None
        self._by_participant = partitions is not None  # owner(): see there
        if partitions is None:
            self.writer = DataWriter(self.participant, topic, qos=qos)
            if reader:
                self.reader = self._reader(None)
        else:
            self.write_to(partitions[0], None)
            if reader:
                self.read_from(partitions[1])
        cqos = CONFIG_QOS.to_qos()
        ctopic = Topic(self.participant, FORMATION_CONFIG_TOPIC, FormationConfig, qos=cqos)
        self.config_writer = DataWriter(self.participant, ctopic, qos=cqos) if leader else None
        self.config_reader = None if leader else DataReader(self.participant, ctopic, qos=cqos)
        self.leader_writer = self.leader_reader = None
        if leader_topic is not None:
            lq = leader_topic.qos(profile)
            ltopic = Topic(self.participant, LEADER_STATE_TOPIC, LeaderState, qos=lq)
            if leader_topic.strength is not None:
                self.leader_writer = DataWriter(self.participant, ltopic, qos=Qos(
                    *lq, Policy.OwnershipStrength(leader_topic.strength)))
            if not leader:
                self.leader_reader = DataReader(self.participant, ltopic,
                                                qos=Qos(*lq, Policy.IgnoreLocal.Participant))

    def _reader(self, partitions: list[str] | None) -> DataReader:
        rqos = Qos(*self.qos, Policy.IgnoreLocal.Participant)
        if partitions is None:
            return DataReader(self.participant, self.topic, qos=rqos,
                              listener=_EventListener(self.events))
        sub = Subscriber(self.participant, qos=Qos(Policy.Partition(partitions)))
        reader = DataReader(sub, self.topic, qos=rqos, listener=_EventListener(self.events))
        self._subscribers[reader] = sub
        return reader

    def write_to(self, name: str, vehicle_id: int | None) -> None:
        """Write the state into partition ``name`` from now on; ``vehicle_id``'s instance is
        unregistered from the writer it leaves (its readers stop waiting for it)."""
        if vehicle_id is not None and self.write_partition is not None:
            self.writer.unregister_instance(VehicleState(
                vehicle_id, 0, 0.0, [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3, 0, 0))
        if name not in self._writers:  # kept: a vehicle back in a cell finds its writer there
            pub = Publisher(self.participant, qos=Qos(Policy.Partition([name])))
            self._writers[name] = DataWriter(pub, self.topic, qos=self.qos)
        self.writer, self.write_partition = self._writers[name], name

    def read_from(self, names: list[str]) -> DataReader | None:
        """Read the partitions ``names`` from now on: a new reader; returns the one it
        replaces (to take what it still holds, then :meth:`retire`), or None."""
        old, self.reader = self.reader, self._reader(names)
        return old

    def retire(self, reader: DataReader) -> None:
        """Delete a reader :meth:`read_from` replaced, keeping its deadline misses."""
        self._missed_before += requested_deadline_missed(reader)
        reader.__del__()
        self._subscribers.pop(reader).__del__()

    def deadline_missed(self) -> int:
        """Cyclone's requested-deadline-missed count of every state reader so far (the
        retired ones, and with partitions every one still open: a move's old one too)."""
        live = list(self._subscribers) or ([self.reader] if self.reader is not None else [])
        return self._missed_before + sum(requested_deadline_missed(r) for r in live)

    def owner(self, handle: int) -> int:
        """Who wrote with ``handle`` (a sample's publication handle) for the validator: the
        handle itself, or with partitions a nonzero digest of the writer's participant (one
        vehicle's writers of every cell share it)."""
        if not self._by_participant:
            return handle
        if handle not in self._owners:
            data = self.reader.get_matched_publication_data(handle) if self.reader else None
            key = data.participant_key.bytes if data is not None else handle.to_bytes(8, "big")
            self._owners[handle] = int.from_bytes(
                hashlib.blake2b(key, digest_size=8).digest(), "big") | 1
        return self._owners[handle]

    def drain_events(self) -> list[LinkEvent]:
        out = []
        while True:
            try:
                out.append(self.events.get_nowait())
            except queue.Empty:
                return out

    def wait_config(self, timeout: float) -> FormationConfig | None:
        """The leader's FormationConfig (TRANSIENT_LOCAL: arrives even if we are late)."""
        if self.config_reader is None:
            return None
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            got = [c for c in self.config_reader.take(N=8) if info_of(c).valid_data]
            if got:
                return got[-1]
            time.sleep(0.01)
        return None

    def close(self) -> None:
        close(self.participant, self.domain)
