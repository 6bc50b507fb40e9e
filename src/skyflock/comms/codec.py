"""Fast paths onto the wire for the hot types: VehicleState and the batched SwarmState.

cyclonedds-python serializes a sample field by field in Python (about 28 us to
write and 20 us to take one 144-byte ``VehicleState`` on this machine, against
about 2 us for the C calls underneath). ``VehicleState`` is ``@final``
(XCDR1, fixed size), so its encoding is one precompiled :class:`struct.Struct`
(format and NumPy record derived from the declaration by :mod:`.layout`):
the 4-byte encapsulation header (little-endian CDR), then the fields at their
natural alignment, padded to a multiple of 4 bytes, exactly the bytes the
library writes (tested bit for bit, and back). :func:`write_vehicle_state` and
:func:`take_vehicle_states` hand those bytes to and from Cyclone through the
binding's own C entry points, the ones ``DataWriter.write`` and
``DataReader.take`` call after (de)serializing; anything that is not that
exact layout (another endianness, XCDR2, a malformed sample) goes through the
library's own deserializer, so behaviour on odd input is the library's.

``SwarmState`` carries M vehicles in one sample as sequences of primitives,
which the library packs in one ``struct`` call per field: the way to move many
vehicle states per second from one Python process (:func:`swarm_state`).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from cyclonedds.core import DDSException

from .compat import attach_info, invalid_sample, take_serialized
from .layout import layout, xcdr1_dtype, xcdr1_format, xcdr1_items, xcdr1_size
from .messages import SwarmState, VehicleState

try:  # the C entry points of cyclonedds-python (PyPI 11.x and 0.10.x alike)
    from cyclonedds._clayer import ddspy_take, ddspy_write
except ImportError:  # pragma: no cover - then the library path below is used
    ddspy_take = ddspy_write = None

XCDR1_LE = b"\x00\x01\x00\x00"  # encapsulation: CDR (XCDR1), little endian, no options
_LAYOUT = layout(VehicleState)
#: header + fields + padding to 4: 144 bytes ("<4siId15dbb2x")
VEHICLE_STATE = struct.Struct(xcdr1_format(_LAYOUT))
_BODY = xcdr1_size(_LAYOUT)  # the library's bytes before padding (142)
#: the same bytes as a NumPy record (``values``: position, velocity, acceleration, attitude,
#: rates): a whole take decodes in one ``frombuffer``
VEHICLE_DTYPE = xcdr1_dtype(_LAYOUT)
assert VEHICLE_DTYPE.itemsize == VEHICLE_STATE.size
_ITEMS = xcdr1_items(_LAYOUT)  # each field's index or slice in VEHICLE_STATE.unpack(...)


# long: one parameter per VehicleState field, in the order of the wire layout
def encode_vehicle_state(
    vehicle_id: int, seq: int, stamp: float, position: Sequence[float],
    velocity: Sequence[float], acceleration: Sequence[float], attitude: Sequence[float],
    rates: Sequence[float], role: int, mode: int,
) -> bytes:
    """The serialized sample, as ``VehicleState(...).serialize()`` padded to 4 bytes."""
    return VEHICLE_STATE.pack(XCDR1_LE, vehicle_id, seq, stamp, *position, *velocity,
                              *acceleration, *attitude, *rates, role, mode)


def decode_vehicle_state(data: bytes) -> VehicleState:
    """A ``VehicleState`` from its bytes (the library's deserializer unless XCDR1 LE)."""
    if data[:2] != XCDR1_LE[:2] or len(data) not in (_BODY, VEHICLE_STATE.size):
        return VehicleState.deserialize(data)
    f = VEHICLE_STATE.unpack(data.ljust(VEHICLE_STATE.size, b"\0"))
    fields: list[Any] = [f[i] if isinstance(i, int) else list(f[i]) for i in _ITEMS]
    return VehicleState(*fields)


def write_vehicle_state(writer, data: bytes) -> None:
    """Write encoded bytes on a ``VehicleState`` writer; raises DDSException like ``write``."""
    if ddspy_write is None or getattr(writer, "_use_version_2", False):
        writer.write(decode_vehicle_state(data))
        return
    ret = ddspy_write(writer._ref, data)
    if ret < 0:
        raise DDSException(ret, f"Occurred while writing sample in {writer!r}")


def take_vehicle_states(reader, n: int = 1024) -> list:
    """``reader.take(N=n)`` for a ``VehicleState`` reader, decoded as by
    :func:`decode_vehicle_state`."""
    if ddspy_take is None:
        return reader.take(N=n)
    # comms.compat: the 11.x and the 0.10 signature
    return [_decoded(data, info) for data, info in take_serialized(reader, n)]


def _decoded(data: bytes, info) -> object:
    """One taken sample as ``reader.take()`` gives it: a VehicleState, or a notice."""
    if not info.valid_data:
        return invalid_sample(VehicleState, data, info)
    s = decode_vehicle_state(data)
    attach_info(s, info)
    return s


def column(rows: np.ndarray, name: str, dtype: type | None = None) -> np.ndarray:
    """A column of a ``VEHICLE_DTYPE`` array as a contiguous, aligned, writable copy: the
    one array type the compiled loops see, whether a take held one sample or many (one
    row's view would be contiguous but read-only and unaligned: another specialization,
    compiled at the first such take)."""
    return np.array(rows[name], dtype)  # a fresh array is all of that


class Columns(NamedTuple):
    """The columns of a take that the validator and the link table read (:func:`column`)."""

    vehicle_id: np.ndarray  # (n,) int64
    seq: np.ndarray  # (n,) int64
    stamp: np.ndarray  # (n,) [s]
    values: np.ndarray  # (n, 15) position, velocity, acceleration, attitude, rates
    role: np.ndarray  # (n,) int64
    mode: np.ndarray  # (n,) int64


def columns(rows: np.ndarray) -> Columns:
    """The :class:`Columns` of a ``VEHICLE_DTYPE`` array, copied once for every reader."""
    return Columns(column(rows, "vehicle_id", np.int64), column(rows, "seq", np.int64),
                   column(rows, "stamp"), column(rows, "values"),
                   column(rows, "role", np.int64), column(rows, "mode", np.int64))


@dataclass
class StateBatch:
    """What one take returned, for whole-batch processing.

    ``rows``: the samples in the exact XCDR1 little-endian layout, as
    ``VEHICLE_DTYPE`` records in arrival order, ``writers`` their publication
    handles; ``others``: everything else, as :func:`take_vehicle_states` gives it
    (dispose/unregister notices, other encodings, decoded by the library).
    """

    rows: np.ndarray
    writers: list[int]
    others: list


def take_vehicle_batch(reader, n: int = 1024) -> StateBatch:
    """Take up to ``n`` samples of a ``VehicleState`` reader as a :class:`StateBatch`."""
    if ddspy_take is None:
        return StateBatch(np.zeros(0, VEHICLE_DTYPE), [], reader.take(N=n))
    fast, writers, others = [], [], []
    for data, info in take_serialized(reader, n):
        exact = data[:2] == XCDR1_LE[:2] and len(data) in (_BODY, VEHICLE_STATE.size)
        if info.valid_data and exact:
            fast.append(data if len(data) == VEHICLE_STATE.size else data + b"\0\0")
            writers.append(info.publication_handle)
        else:
            others.append(_decoded(data, info))
    rows = np.frombuffer(b"".join(fast), VEHICLE_DTYPE) if fast else np.zeros(0, VEHICLE_DTYPE)
    return StateBatch(rows, writers, others)


def swarm_state(
    swarm_id: int, seq: int, stamp: float, ids: np.ndarray, state: np.ndarray,
    acceleration: np.ndarray, role: np.ndarray, mode: np.ndarray,
) -> SwarmState:
    """One SwarmState sample from whole-swarm arrays: ``state`` (M, 12) as in dynamics.quadrotor."""
    return SwarmState(
        swarm_id=swarm_id, seq=seq, stamp=stamp, vehicle_id=np.asarray(ids, np.int32).tolist(),
        position=state[:, 0:3].ravel().tolist(), velocity=state[:, 3:6].ravel().tolist(),
        acceleration=np.asarray(acceleration, float).ravel().tolist(),
        attitude=state[:, 6:9].ravel().tolist(), rates=state[:, 9:12].ravel().tolist(),
        role=np.asarray(role, np.int8).tolist(), mode=np.asarray(mode, np.int8).tolist(),
    )
