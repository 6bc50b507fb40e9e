"""ROS 2 topics through Cyclone DDS's C API: :mod:`.ros2_types`' descriptors, ROS's names, QoS.

A topic ``/a/b`` of ROS 2 is the DDS topic ``rt/a/b`` and message ``pkg/msg/T``
the DDS type ``pkg::msg::dds_::T_``. The descriptors carry no XTypes type
information, so a ROS 2 node's endpoints (Fast DDS, which does not answer
Cyclone's type lookups) match them by type name. Entities live on a participant
the binding made, as in :mod:`.cvehicle`, whose C plumbing this module shares.

QoS as ROS 2 names them (``rmw_qos_profile_*``): :data:`SENSOR_DATA` (best
effort, volatile, keep last 5), :data:`RELIABLE` (ROS's default: reliable,
volatile, keep last 10), :data:`CLOCK` (rclcpp's ``ClockQoS``: best effort,
keep last 1).
"""

from __future__ import annotations

import ctypes as ct

import numpy as np
from cyclonedds.core import DDSException, Policy, Qos

from . import ros2_types as rt
from .cvehicle import (
    SAMPLE_INFO_DTYPE,
    _check,
    _CQosHandle,
    _current_count,
    _IncompatibleQos,
    _TopicDescriptor,
)
from .cvehicle import library as _cvehicle_library

SENSOR_DATA = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile,
                  Policy.History.KeepLast(5))
RELIABLE = Qos(Policy.Reliability.Reliable(max_blocking_time=100_000_000),
               Policy.Durability.Volatile, Policy.History.KeepLast(10))
CLOCK = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1))

_FIXED_SIZE = 1 << 4  # DDS_TOPIC_FIXED_SIZE: no string, no sequence


def library() -> ct.CDLL:
    """The binding's libddsc with the calls of :mod:`.cvehicle` and those a loan needs."""
    lib = _cvehicle_library()
    if lib.dds_return_loan.argtypes is None:  # not declared yet
        e, v = ct.c_int32, ct.c_void_p
        for name, args in [("dds_return_loan", [e, v, ct.c_int32]),
                           ("dds_get_offered_incompatible_qos_status", [e, v])]:
            f = getattr(lib, name)
            f.argtypes, f.restype = args, e
    return lib


def dds_topic_name(ros_topic: str) -> str:
    """``/a/b`` -> ``rt/a/b``."""
    return "rt" + ros_topic if ros_topic.startswith("/") else "rt/" + ros_topic


def _fixed_size(s: rt.Struct) -> bool:
    return all(isinstance(m, rt.Prim) or (isinstance(m, rt.Struct) and _fixed_size(m))
               for _, m in s.fields)


class RosTopic:
    """The DDS topic of ROS 2 topic ``ros_topic``, message ``struct``, on a binding participant."""

    def __init__(self, participant, ros_topic: str, struct: rt.Struct) -> None:
        self.lib = library()
        self.struct = struct
        self.dtype = rt.c_dtype(struct)
        ops, nops = rt.ops(struct)
        self._ops = (ct.c_uint32 * len(ops))(*ops)
        self._desc = _TopicDescriptor(
            m_size=self.dtype.itemsize, m_align=self.dtype.alignment,
            m_flagset=_FIXED_SIZE if _fixed_size(struct) else 0, m_nkeys=0,
            m_typename=struct.typename.encode(), m_keys=None, m_nops=nops, m_ops=self._ops,
            m_meta=b"",
        )
        self.participant = participant
        self.name = ros_topic
        self.handle = _check(self.lib.dds_create_topic(
            participant._ref, ct.byref(self._desc), dds_topic_name(ros_topic).encode(), None,
            None), f"creating the topic {ros_topic}")


def _incompatible(get_status, handle: int, side: str) -> int:
    """The total count of an entity's offered or requested incompatible-QoS status."""
    st = _IncompatibleQos()
    _check(get_status(handle, ct.byref(st)), f"reading the {side}-incompatible-QoS status")
    return st.total_count


class RosWriter:
    """Writes C samples (rows of ``topic.dtype``) to a ROS 2 topic."""

    def __init__(self, topic: RosTopic, qos: Qos) -> None:
        self.topic, self.lib = topic, topic.lib
        with _CQosHandle(qos) as q:
            self.handle = _check(self.lib.dds_create_writer(
                topic.participant._ref, topic.handle, q, None),
                f"creating a writer of {topic.name}")

    def matched(self) -> int:
        """How many readers this writer is matched with now."""
        return _current_count(self.lib.dds_get_publication_matched_status, self.handle)

    def incompatible_qos(self) -> int:
        """How many readers were found with a QoS this writer cannot serve, so far."""
        return _incompatible(self.lib.dds_get_offered_incompatible_qos_status, self.handle,
                             "offered")

    def write(self, sample: np.ndarray) -> None:
        """Write one sample: a 0-d or 1-element array of ``topic.dtype``, its pointers set."""
        if sample.dtype != self.topic.dtype:
            raise ValueError(f"sample: a {self.topic.struct.ros_name} C sample is required")
        ret = self.lib.dds_write(self.handle, sample.ctypes.data)
        if ret < 0:
            raise DDSException(ret, f"dds_write to {self.topic.name} failed")


class RosReader:
    """Takes samples of a ROS 2 topic as copies of their C structs (strings and sequences as
    pointers are not followed: the messages read here are fixed-size but for header strings)."""

    def __init__(self, topic: RosTopic, qos: Qos, capacity: int = 16) -> None:
        self.topic, self.lib = topic, topic.lib
        with _CQosHandle(qos) as q:
            self.handle = _check(self.lib.dds_create_reader(
                topic.participant._ref, topic.handle, q, None),
                f"creating a reader of {topic.name}")
        self.capacity = capacity
        self._bufs = (ct.c_void_p * capacity)()
        self._infos = np.zeros(capacity, SAMPLE_INFO_DTYPE)

    def matched(self) -> int:
        """How many writers this reader is matched with now."""
        return _current_count(self.lib.dds_get_subscription_matched_status, self.handle)

    def incompatible_qos(self) -> int:
        """How many writers were found with a QoS this reader cannot accept, so far."""
        return _incompatible(self.lib.dds_get_requested_incompatible_qos_status, self.handle,
                             "requested")

    def take(self) -> np.ndarray:
        """The valid samples waiting, oldest first, as an array of ``topic.dtype`` (copies)."""
        for k in range(self.capacity):
            self._bufs[k] = None  # null: Cyclone lends its own samples
        n = self.lib.dds_take(self.handle, self._bufs, self._infos.ctypes.data, self.capacity,
                              self.capacity)
        if n < 0:
            raise DDSException(n, f"dds_take from {self.topic.name} failed")
        size = self.topic.dtype.itemsize
        out = np.zeros(n, self.topic.dtype)
        for k in range(n):
            out[k] = np.frombuffer(ct.string_at(self._bufs[k] or 0, size), self.topic.dtype)[0]
        if n:
            _check(self.lib.dds_return_loan(self.handle, self._bufs, n), "returning a loan")
        return out[self._infos["valid_data"][:n]]


def close(*entities) -> None:
    """Delete the C entities (topics, writers, readers); the binding participant stays."""
    lib = library()
    for ent in entities:
        lib.dds_delete(ent.handle)
