"""``VehicleState`` through Cyclone DDS's C API, from Python without the binding's per-sample work.

cyclonedds-python serializes in Python and, on a take, builds a ``SampleInfo``
object per sample; at a 144-byte state that is most of a round trip's cost
(``benchmarks/rtt_floor.py``). This module gives ``skyflock::VehicleState`` a
C topic descriptor (the marshalling ops ``idlc`` would generate for :data:`IDL`,
all derived from the declaration of ``comms.messages.VehicleState`` by
:mod:`.layout`) so Cyclone itself (de)serializes: :meth:`CVehicleWriter.write` is one
``dds_write`` of a C struct, :meth:`CVehicleReader.take` one ``dds_take`` into
preallocated NumPy rows and sample infos, no Python object per sample.

The topic is wire-compatible with the binding's ``VehicleState``: same type
name, ``@final``, key ``vehicle_id``, XCDR1; it carries no XTypes type
information, so remote endpoints match it by type name (as Cyclone does for
any C type built without type information). ``tests/test_cvehicle.py`` checks
both directions against the binding, byte for byte, and the ops against what
Cyclone's ``idlc`` generates from :data:`IDL`.

Entities are created on a participant the binding made (``participant._ref``),
so configuration, domain and discovery are the binding's.
"""

from __future__ import annotations

import ctypes as ct
from typing import NamedTuple

import numpy as np
from cyclonedds.core import DDSException
from cyclonedds.internal import load_cyclonedds
from cyclonedds.qos import Qos, _CQos

from ..jit import njit
from .layout import Field, Primitive, c_dtype, c_offsets, idl, layout
from .messages import VehicleState

_LAYOUT = layout(VehicleState)
TYPE_NAME = _LAYOUT.typename

#: The type in IDL, from comms.messages.VehicleState's declaration, as the ops below encode it.
IDL = idl(VehicleState)

#: The C struct (144 bytes): the XCDR1 body of a sample without its 4-byte header, padded to
#: its alignment (``values``: position, velocity, acceleration, attitude, rates).
VEHICLE_C_DTYPE = c_dtype(_LAYOUT)

#: ``dds_sample_info_t`` (the same layout in Cyclone 0.10 and 11).
SAMPLE_INFO_DTYPE = np.dtype([
    ("sample_state", "<u4"), ("view_state", "<u4"), ("instance_state", "<u4"),
    ("valid_data", "?"), ("source_timestamp", "<i8"), ("instance_handle", "<u8"),
    ("publication_handle", "<u8"), ("disposed_generation_count", "<u4"),
    ("no_writers_generation_count", "<u4"), ("sample_rank", "<u4"),
    ("generation_rank", "<u4"), ("absolute_generation_rank", "<u4"),
], align=True)
assert SAMPLE_INFO_DTYPE.itemsize == 64

# dds_opcodes.h: instructions, type codes (by size in bytes; a subtype is the code << 8), flags.
_RTS, _ADR, _KOF = 0x00 << 24, 0x01 << 24, 0x07 << 24
_TYPE = {1: 0x01 << 16, 2: 0x02 << 16, 4: 0x03 << 16, 8: 0x04 << 16}
_ARR = 0x08 << 16
_KEY, _FP, _SGN, _MU = 1 << 0, 1 << 1, 1 << 2, 1 << 3
_FIXED_KEY, _FIXED_KEY_XCDR2, _FIXED_SIZE = 1 << 1, 1 << 5, 1 << 4
_KEY_BYTES_FIXED = 16  # keys of at most this many bytes are "fixed" (no hashing)
NOT_READ = 2 | 0x0C | 0x70  # not-read samples of any view and instance state


def _primitive(f: Field) -> Primitive:
    if not isinstance(f.element, Primitive):
        raise TypeError(f"{TYPE_NAME}.{f.name}: the C path handles primitive fields only")
    return f.element


def _field_op(f: Field, offset: int) -> list[int]:
    """The instruction for one primitive or array-of-primitive field at ``offset``."""
    p = _primitive(f)
    flags = (_SGN if p.kind == "i" else 0) | (_FP if p.kind == "f" else 0)
    flags |= (_KEY | _MU) if f.key else 0
    if f.length is None:
        return [_ADR | _TYPE[p.size] | flags, offset]
    return [_ADR | _ARR | (_TYPE[p.size] >> 8) | flags, offset, f.length]


def vehicle_ops() -> tuple[list[int], int, int]:
    """The marshalling program for VEHICLE_C_DTYPE: (ops, instruction count, key op index).

    One instruction per field in declaration order and a return, then the key-offset
    instruction pointing at the key field's instruction, as ``idlc`` lays them out."""
    if len(_LAYOUT.keys) != 1:
        raise ValueError(f"{TYPE_NAME}: the C path handles one key, got {len(_LAYOUT.keys)}")
    offsets = c_offsets(_LAYOUT)
    ops: list[int] = []
    key_op = 0
    for f in _LAYOUT.fields:
        key_op = len(ops) if f.key else key_op
        ops += _field_op(f, offsets[f.name])
    ops.append(_RTS)
    key_at = len(ops)
    ops += [_KOF | 1, key_op]
    return ops, len(_LAYOUT.fields) + 1, key_at


def _flagset() -> int:
    """The descriptor's flags: fixed size, and a key short enough to need no hashing."""
    key_bytes = sum(f.count * _primitive(f).size for f in _LAYOUT.keys)
    fixed_key = (_FIXED_KEY | _FIXED_KEY_XCDR2) if key_bytes <= _KEY_BYTES_FIXED else 0
    return _FIXED_SIZE | fixed_key


class _KeyDescriptor(ct.Structure):
    _fields_ = [("m_name", ct.c_char_p), ("m_offset", ct.c_uint32), ("m_idx", ct.c_uint32)]


class _TypeMetaSer(ct.Structure):
    _fields_ = [("data", ct.c_void_p), ("sz", ct.c_uint32)]


class _TopicDescriptor(ct.Structure):
    # dds_public_impl.h; m_mid_table_offs is read by newer releases and ignored by 0.10.
    _fields_ = [
        ("m_size", ct.c_uint32), ("m_align", ct.c_uint32), ("m_flagset", ct.c_uint32),
        ("m_nkeys", ct.c_uint32), ("m_typename", ct.c_char_p),
        ("m_keys", ct.POINTER(_KeyDescriptor)), ("m_nops", ct.c_uint32),
        ("m_ops", ct.POINTER(ct.c_uint32)), ("m_meta", ct.c_char_p),
        ("type_information", _TypeMetaSer), ("type_mapping", _TypeMetaSer),
        ("restrict_data_representation", ct.c_uint32), ("m_mid_table_offs", ct.c_uint32),
    ]


class _MatchedStatus(ct.Structure):
    # dds_publication_matched_status_t and dds_subscription_matched_status_t
    _fields_ = [("total_count", ct.c_uint32), ("total_count_change", ct.c_int32),
                ("current_count", ct.c_uint32), ("current_count_change", ct.c_int32),
                ("last_handle", ct.c_uint64)]


class _IncompatibleQos(ct.Structure):
    # dds_offered_incompatible_qos_status_t and dds_requested_incompatible_qos_status_t
    _fields_ = [("total_count", ct.c_uint32), ("total_count_change", ct.c_int32),
                ("last_policy_id", ct.c_uint32)]


class _DeadlineMissed(ct.Structure):
    # dds_requested_deadline_missed_status_t
    _fields_ = [("total_count", ct.c_uint32), ("total_count_change", ct.c_int32),
                ("last_instance_handle", ct.c_uint64)]


class _LivelinessChanged(ct.Structure):
    # dds_liveliness_changed_status_t
    _fields_ = [("alive_count", ct.c_uint32), ("not_alive_count", ct.c_uint32),
                ("alive_count_change", ct.c_int32), ("not_alive_count_change", ct.c_int32),
                ("last_publication_handle", ct.c_uint64)]


class _SampleLost(ct.Structure):
    # dds_sample_lost_status_t
    _fields_ = [("total_count", ct.c_uint32), ("total_count_change", ct.c_int32)]


class _Endpoint(ct.Structure):
    # dds_builtintopic_endpoint_t: the GUIDs of a matched endpoint and of its participant
    _fields_ = [("key", ct.c_uint8 * 16), ("participant_key", ct.c_uint8 * 16),
                ("participant_instance_handle", ct.c_uint64), ("topic_name", ct.c_char_p),
                ("type_name", ct.c_char_p), ("qos", ct.c_void_p)]


#: A reader's statuses (dds.h's status bits), the struct each is read into, and its getter.
READER_STATUSES = {
    "deadline_missed": (1 << 2, _DeadlineMissed, "dds_get_requested_deadline_missed_status"),
    "incompatible_qos": (1 << 4, _IncompatibleQos, "dds_get_requested_incompatible_qos_status"),
    "sample_lost": (1 << 5, _SampleLost, "dds_get_sample_lost_status"),
    "liveliness_changed": (1 << 10, _LivelinessChanged, "dds_get_liveliness_changed_status"),
    "matched": (1 << 12, _MatchedStatus, "dds_get_subscription_matched_status"),
}
READER_MASK = sum(bit for bit, _, _ in READER_STATUSES.values())


def _library() -> ct.CDLL:
    lib = ct.CDLL(load_cyclonedds()._name)  # the binding's libddsc: dlopen returns the same copy
    e, v, u32, i64 = ct.c_int32, ct.c_void_p, ct.c_uint32, ct.c_int64
    for name, args, res in [
        ("dds_create_topic", [e, v, ct.c_char_p, v, v], e),
        ("dds_create_writer", [e, e, v, v], e),
        ("dds_create_reader", [e, e, v, v], e),
        ("dds_create_waitset", [e], e),
        ("dds_create_readcondition", [e, u32], e),
        ("dds_waitset_attach", [e, e, i64], e),
        ("dds_waitset_wait", [e, v, ct.c_size_t, i64], e),
        ("dds_write", [e, v], e),
        ("dds_dispose", [e, v], e),
        ("dds_take", [e, v, v, ct.c_size_t, u32], e),
        ("dds_delete", [e], e),
        ("dds_get_publication_matched_status", [e, v], e),
        ("dds_get_subscription_matched_status", [e, v], e),
        ("dds_unregister_instance", [e, v], e),
        ("dds_take_status", [e, ct.POINTER(u32), u32], e),
        *((getter, [e, v], e) for _, _, getter in READER_STATUSES.values()),
        ("dds_get_matched_publication_data", [e, ct.c_uint64], ct.POINTER(_Endpoint)),
        ("dds_builtintopic_free_endpoint", [ct.POINTER(_Endpoint)], None),
    ]:
        f = getattr(lib, name)
        f.argtypes, f.restype = args, res
    return lib


_LIB: ct.CDLL | None = None


def library() -> ct.CDLL:
    global _LIB
    if _LIB is None:
        _LIB = _library()
    return _LIB


def _check(ret: int, what: str) -> int:
    if ret < 0:
        raise DDSException(ret, f"{what} (C VehicleState path) failed")
    return ret


def _status(getter, handle: int, struct: type[ct.Structure], what: str) -> ct.Structure:
    """One status of entity ``handle``, read into ``struct`` by the C ``getter``."""
    st = struct()
    _check(getter(handle, ct.byref(st)), f"reading {what}")
    return st


def _current_count(get_matched_status, handle: int) -> int:
    return _status(get_matched_status, handle, _MatchedStatus, "the matched status").current_count


class _CQosHandle:
    """A binding ``Qos`` as a C ``dds_qos_t *`` for the lifetime of a ``with`` block."""

    def __init__(self, qos: Qos | None) -> None:
        self.qos, self.ptr = qos, None

    def __enter__(self):
        if self.qos is not None:
            self.ptr = _CQos.qos_to_cqos(self.qos)
        return self.ptr

    def __exit__(self, *exc) -> None:
        if self.ptr is not None:
            _CQos.cqos_destroy(self.ptr)


class CVehicleTopic:
    """``skyflock::VehicleState`` topic ``name`` with the C descriptor, on a binding participant."""

    def __init__(self, participant, name: str, qos: Qos | None = None) -> None:
        self.lib = library()
        ops, nops, key_at = vehicle_ops()
        self._ops = (ct.c_uint32 * len(ops))(*ops)
        (key,) = _LAYOUT.keys  # vehicle_ops has checked there is one
        self._keys = (_KeyDescriptor * 1)(_KeyDescriptor(key.name.encode(), key_at, 0))
        self._desc = _TopicDescriptor(
            m_size=VEHICLE_C_DTYPE.itemsize, m_align=VEHICLE_C_DTYPE.alignment,
            m_flagset=_flagset(), m_nkeys=1,
            m_typename=TYPE_NAME.encode(), m_keys=self._keys, m_nops=nops, m_ops=self._ops,
            m_meta=b"",
        )
        self.participant = participant
        with _CQosHandle(qos) as q:
            self.handle = _check(self.lib.dds_create_topic(
                participant._ref, ct.byref(self._desc), name.encode(), q, None),
                "creating the topic")


class CVehicleWriter:
    """Writes VEHICLE_C_DTYPE rows: one ``dds_write`` per vehicle state.

    ``parent``: a binding ``Publisher`` to create it in (its partitions), else the participant.
    """

    def __init__(self, topic: CVehicleTopic, qos: Qos | None = None, parent=None) -> None:
        self.topic, self.lib = topic, topic.lib
        with _CQosHandle(qos) as q:
            self.handle = _check(self.lib.dds_create_writer(
                (parent or topic.participant)._ref, topic.handle, q, None), "creating a writer")
        self._write = self.lib.dds_write

    def matched(self) -> int:
        """How many readers this writer is matched with now."""
        return _current_count(self.lib.dds_get_publication_matched_status, self.handle)

    def write_address(self, address: int) -> None:
        """Write the row at ``address`` (e.g. ``rows[i:].ctypes.data``): the lowest-cost path."""
        ret = self._write(self.handle, address)
        if ret < 0:
            raise DDSException(ret, "dds_write of a VehicleState failed")

    def dispose(self, vehicle_id: int) -> None:
        """Dispose the instance of ``vehicle_id``: readers get a notice, a row whose
        ``valid_data`` is false (or, if they hold an unread sample of it, that sample marked)."""
        _check(self.lib.dds_dispose(self.handle, _key(vehicle_id).ctypes.data), "dds_dispose")

    def unregister(self, vehicle_id: int) -> None:
        """Unregister the instance of ``vehicle_id`` from this writer (its readers stop
        waiting for it: a deadline is no longer due from this writer)."""
        _check(self.lib.dds_unregister_instance(self.handle, _key(vehicle_id).ctypes.data),
               "dds_unregister_instance")

    def write(self, rows: np.ndarray) -> None:
        """Write every row of a C-contiguous VEHICLE_C_DTYPE array, in order."""
        if rows.dtype != VEHICLE_C_DTYPE or not rows.flags.c_contiguous:
            raise ValueError("rows: a C-contiguous VEHICLE_C_DTYPE array is required")
        base = rows.ctypes.data
        for k in range(rows.size):
            self.write_address(base + k * VEHICLE_C_DTYPE.itemsize)


class CVehicleReader:
    """Takes VehicleStates into preallocated rows: ``take()`` fills ``rows[:n]``, ``infos[:n]``.

    ``parent``: a binding ``Subscriber`` to create it in (its partitions), else the participant.
    """

    def __init__(self, topic: CVehicleTopic, qos: Qos | None = None, capacity: int = 1024,
                 parent=None) -> None:
        if capacity < 1:
            raise ValueError(f"capacity: must be at least 1, got {capacity}")
        self.topic, self.lib = topic, topic.lib
        with _CQosHandle(qos) as q:
            self.handle = _check(self.lib.dds_create_reader(
                (parent or topic.participant)._ref, topic.handle, q, None), "creating a reader")
        self.capacity = capacity
        self.rows = np.zeros(capacity, VEHICLE_C_DTYPE)
        self.infos = np.zeros(capacity, SAMPLE_INFO_DTYPE)
        base, size = self.rows.ctypes.data, VEHICLE_C_DTYPE.itemsize
        self._bufs = (ct.c_void_p * capacity)(*(base + k * size for k in range(capacity)))
        self._bufs_ptr = int(ct.cast(self._bufs, ct.c_void_p).value or 0)
        self._infos_ptr = self.infos.ctypes.data
        self._take = self.lib.dds_take
        lib = self.lib
        self.waitset = _check(lib.dds_create_waitset(topic.participant._ref), "creating a waitset")
        self._cond = _check(lib.dds_create_readcondition(self.handle, NOT_READ),
                            "creating a read condition")
        _check(lib.dds_waitset_attach(self.waitset, self._cond, self._cond),
               "attaching the read condition")
        self._wait = self.lib.dds_waitset_wait

    @property
    def buffers(self) -> int:
        """The address of the row pointers ``dds_take`` fills (``rows``' rows, in order)."""
        return self._bufs_ptr

    def matched(self) -> int:
        """How many writers this reader is matched with now."""
        return _current_count(self.lib.dds_get_subscription_matched_status, self.handle)

    def wait(self, timeout_ns: int) -> bool:
        """Block until unread samples are there or ``timeout_ns`` passes (GIL released)."""
        ret = self._wait(self.waitset, None, 0, timeout_ns)
        if ret < 0:
            raise DDSException(ret, "dds_waitset_wait failed")
        return ret > 0

    def take(self, n: int | None = None) -> int:
        """Take up to ``n`` (default: capacity) samples; returns how many ``rows``/``infos`` hold.

        Rows whose ``infos["valid_data"]`` is false are dispose/unregister notices:
        only their ``vehicle_id`` is meaningful. The arrays are reused by the next take.
        """
        n = self.capacity if n is None else min(n, self.capacity)
        ret = self._take(self.handle, self._bufs_ptr, self._infos_ptr, n, n)
        if ret < 0:
            raise DDSException(ret, "dds_take of VehicleStates failed")
        return ret

    def batch(self) -> Take:
        """Everything unread, as a :class:`Take` (copies: the next take reuses the buffers)."""
        rows, writers, notices = [], [], []
        while True:
            n = self.take()
            valid = self.infos["valid_data"][:n]
            rows.append(self.rows[:n][valid])
            writers.append(self.infos["publication_handle"][:n][valid])
            notices.append(self.infos["instance_state"][:n][~valid])
            if n < self.capacity:
                break
        if len(rows) == 1:
            return Take(rows[0], writers[0], notices[0])
        return Take(np.concatenate(rows), np.concatenate(writers), np.concatenate(notices))

    def statuses(self) -> list[tuple[str, ct.Structure]]:
        """The statuses that changed since the last call, each as its C struct (its
        ``*_change`` fields: the changes since then), in READER_STATUSES' order."""
        changed = ct.c_uint32(0)
        _check(self.lib.dds_take_status(self.handle, ct.byref(changed), READER_MASK),
               "taking the reader's status changes")
        return [(kind, _status(getattr(self.lib, getter), self.handle, struct, kind))
                for kind, (bit, struct, getter) in READER_STATUSES.items() if changed.value & bit]

    def deadline_missed(self) -> int:
        """Cyclone's requested-deadline-missed count of this reader so far."""
        return int(_status(self.lib.dds_get_requested_deadline_missed_status, self.handle,
                           _DeadlineMissed, "the deadline-missed status").total_count)

    def participant_of(self, publication_handle: int) -> bytes | None:
        """The GUID of the participant of the matched writer ``publication_handle``, or None
        when it is no longer matched."""
        ep = self.lib.dds_get_matched_publication_data(self.handle, publication_handle)
        if not ep:
            return None
        try:
            return bytes(ep.contents.participant_key)
        finally:
            self.lib.dds_builtintopic_free_endpoint(ep)


@njit(cache=True)
def owner_digest(key):
    """A nonzero 64-bit digest (FNV-1a, low bit set) of ``key`` (uint8): a writer's
    participant GUID, which the validator takes as its owner (one vehicle's writers in
    every partition share it); an agent's compiled loop computes the same."""
    h = np.uint64(0xCBF29CE484222325)
    for b in key:
        h = (h ^ np.uint64(b)) * np.uint64(0x100000001B3)
    return h | np.uint64(1)


class Take(NamedTuple):
    """What a take returned: ``rows`` (VEHICLE_C_DTYPE) the states, in arrival order,
    ``writers`` their publication handles (uint64); ``notices`` the instance states
    (``INSTANCE_STATES``) of the dispose and unregister notices among them."""

    rows: np.ndarray
    writers: np.ndarray
    notices: np.ndarray


#: dds_instance_state_t: a notice's instance state, by name.
INSTANCE_STATES = {16: "alive", 32: "disposed", 64: "no_writers"}


def _key(vehicle_id: int) -> np.ndarray:
    """A row holding only the key (what dispose and unregister read)."""
    key = np.zeros(1, VEHICLE_C_DTYPE)
    key["vehicle_id"] = vehicle_id
    return key


def close(*entities) -> None:
    """Delete the C entities (readers' waitsets too); the binding participant stays."""
    lib = library()
    for ent in entities:
        for h in ([ent.waitset] if isinstance(ent, CVehicleReader) else []) + [ent.handle]:
            lib.dds_delete(h)
