"""One vehicle's DDS endpoint: participant, state writer/reader, config topic.

The vehicle states go through Cyclone's C API (``comms.cvehicle``): a write is one
``dds_write`` of a C struct, a take one ``dds_take`` into preallocated rows, with no
Python object per sample. Their statuses (deadline missed, liveliness, incompatible
QoS, sample lost, matches) are polled at each tick with ``dds_take_status``, so no
Python runs on Cyclone's threads. The participant, the partitions' publishers and
subscribers, the config and the leader topics are the binding's.

With neighbourhoods by cell (``comms.cells``) the state writer and reader live in
partitions that follow the vehicle: :meth:`VehicleEndpoint.write_to` and
:meth:`VehicleEndpoint.read_from` move them.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter, Publisher
from cyclonedds.sub import DataReader, Subscriber
from cyclonedds.topic import Topic

from ..comms.compat import info_of
from ..comms.config import WRITER_CACHE, cyclone_xml, loss_internal
from ..comms.cvehicle import CVehicleReader, CVehicleTopic, CVehicleWriter, Take, owner_digest
from ..comms.cvehicle import close as cvehicle_close
from ..comms.dds import close, open_domain
from ..comms.messages import (
    FORMATION_CONFIG_TOPIC,
    LEADER_STATE_TOPIC,
    VEHICLE_STATE_TOPIC,
    FormationConfig,
    LeaderState,
)
from ..comms.qos import CONFIG_QOS, QosProfile

TAKE = 1024  # samples a take holds at most (a reader takes again until it has all)


@dataclass(frozen=True)
class LinkEvent:
    """A reader's status change, as a poll saw it (plain values only)."""

    kind: str  # deadline_missed | liveliness_changed | incompatible_qos | sample_lost | matched
    wall: float  # time.time() when it was seen
    total: int = 0  # the status's count (matched: writers matched now)
    changes: int = 0  # how many times it changed since the last poll
    alive: int = 0
    not_alive: int = 0


def _event(kind: str, st, wall: float) -> LinkEvent:
    """The LinkEvent of one of ``cvehicle.READER_STATUSES``' structs."""
    if kind == "liveliness_changed":
        return LinkEvent(kind, wall, changes=abs(st.alive_count_change)
                         + abs(st.not_alive_count_change), alive=st.alive_count,
                         not_alive=st.not_alive_count)
    if kind == "matched":
        return LinkEvent(kind, wall, total=st.current_count,
                         changes=abs(st.current_count_change))
    return LinkEvent(kind, wall, total=st.total_count, changes=st.total_count_change)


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
        self.topic = CVehicleTopic(self.participant, VEHICLE_STATE_TOPIC, qos)
        self.reader: CVehicleReader | None = None
        self._writers: dict[str, CVehicleWriter] = {}  # partition -> the state writer there
        self._publishers: list[Publisher] = []  # the writers' (one per partition)
        self._owners: dict[int, int] = {}  # publication handle -> its participant's digest
        self._missed_before = 0  # deadline misses of the readers read_from retired
        self._subscribers: dict[CVehicleReader, Subscriber] = {}  # reader -> its subscriber
        self.write_partition: str | None = None
        self._by_participant = partitions is not None  # owner(): see there
        if partitions is None:
            self.writer = CVehicleWriter(self.topic, qos)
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

    def _reader(self, partitions: list[str] | None) -> CVehicleReader:
        rqos = Qos(*self.qos, Policy.IgnoreLocal.Participant)
        if partitions is None:
            return CVehicleReader(self.topic, rqos, TAKE)
        sub = Subscriber(self.participant, qos=Qos(Policy.Partition(partitions)))
        reader = CVehicleReader(self.topic, rqos, TAKE, parent=sub)
        self._subscribers[reader] = sub
        return reader

    def write(self, row: np.ndarray) -> None:
        """Write the state in ``row`` (one C-contiguous ``VEHICLE_C_DTYPE`` row); raises
        DDSException (DDS_RETCODE_TIMEOUT: readers lag past max_blocking_time)."""
        self.writer.write_address(row.ctypes.data)

    def take(self, reader: CVehicleReader | None = None) -> Take:
        """What the state reader (or ``reader``, a retired one) holds unread."""
        r = reader or self.reader
        assert r is not None, "a vehicle without a reader takes nothing"
        return r.batch()

    def write_to(self, name: str, vehicle_id: int | None) -> None:
        """Write the state into partition ``name`` from now on; ``vehicle_id``'s instance is
        unregistered from the writer it leaves (its readers stop waiting for it)."""
        if vehicle_id is not None and self.write_partition is not None:
            self.writer.unregister(vehicle_id)
        if name not in self._writers:  # kept: a vehicle back in a cell finds its writer there
            pub = Publisher(self.participant, qos=Qos(Policy.Partition([name])))
            self._publishers.append(pub)  # a binding entity is deleted with its last reference
            self._writers[name] = CVehicleWriter(self.topic, self.qos, parent=pub)
        self.writer, self.write_partition = self._writers[name], name

    def read_from(self, names: list[str]) -> CVehicleReader | None:
        """Read the partitions ``names`` from now on: a new reader; returns the one it
        replaces (to take what it still holds, then :meth:`retire`), or None."""
        old, self.reader = self.reader, self._reader(names)
        return old

    def retire(self, reader: CVehicleReader) -> None:
        """Delete a reader :meth:`read_from` replaced, keeping its deadline misses."""
        self._missed_before += reader.deadline_missed()
        cvehicle_close(reader)
        self._subscribers.pop(reader).__del__()

    def _live(self) -> list[CVehicleReader]:
        return list(self._subscribers) or ([self.reader] if self.reader is not None else [])

    def deadline_missed(self) -> int:
        """Cyclone's requested-deadline-missed count of every state reader so far (the
        retired ones, and with partitions every one still open: a move's old one too)."""
        return self._missed_before + sum(r.deadline_missed() for r in self._live())

    def owner(self, handle: int) -> int:
        """Who wrote with ``handle`` (a sample's publication handle) for the validator: the
        handle itself, or with partitions a nonzero digest of the writer's participant (one
        vehicle's writers of every cell share it)."""
        if not self._by_participant:
            return handle
        if handle not in self._owners:
            key = self.reader.participant_of(handle) if self.reader else None
            self._owners[handle] = int(owner_digest(np.frombuffer(
                key or handle.to_bytes(8, "big"), np.uint8)))
        return self._owners[handle]

    def drain_events(self) -> list[LinkEvent]:
        """The state readers' status changes since the last call (polled: Cyclone keeps them)."""
        now, out = time.time(), []
        for reader in self._live():
            out += [_event(kind, st, now) for kind, st in reader.statuses()]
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
