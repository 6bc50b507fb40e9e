"""The fast VehicleState codec and the batched SwarmState, against cyclonedds' own serializer;
the wire layouts comms.layout derives from a declaration, against the binding's bytes."""

from __future__ import annotations

import inspect
import math
import struct

import cyclonedds.idl.annotations as annotate
import cyclonedds.idl.types as t
import numpy as np
import pytest
from cyclonedds.idl import make_idl_struct
from cyclonedds.idl._support import Endianness
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from ddsutil import isolated_domain, participant, wait_until
from hypothesis import given
from strategies import fast, raw_vehicle_states

from skyflock.comms import layout as wire
from skyflock.comms.codec import (
    VEHICLE_DTYPE,
    VEHICLE_STATE,
    decode_vehicle_state,
    encode_vehicle_state,
    swarm_state,
    take_vehicle_states,
    write_vehicle_state,
)
from skyflock.comms.messages import FormationConfig, SwarmState, VehicleState
from skyflock.comms.qos import PROFILES


def _fields(s: VehicleState) -> tuple:
    return (s.vehicle_id, s.seq, s.stamp, s.position, s.velocity, s.acceleration, s.attitude,
            s.rates, s.role, s.mode)


def _same(a: VehicleState, b: VehicleState) -> bool:
    """Bitwise equality of every field (NaN == NaN, -0.0 != 0.0)."""
    pack = struct.Struct("<d").pack
    fa, fb = _fields(a), _fields(b)
    for x, y in zip(fa, fb, strict=True):
        xs, ys = (x, y) if isinstance(x, list) else ([x], [y])
        for u, v in zip(xs, ys, strict=True):
            if isinstance(u, float) or isinstance(v, float):
                if pack(u) != pack(v):
                    return False
            elif u != v:
                return False
    return True


@fast(300)
@given(raw_vehicle_states())
def test_encoding_is_the_library_serialization(s: VehicleState) -> None:
    """encode = VehicleState.serialize() padded to 4 bytes, and decode inverts both."""
    lib = s.serialize()
    mine = encode_vehicle_state(*_fields(s))
    assert len(mine) == VEHICLE_STATE.size == 144
    assert mine == lib.ljust(144, b"\0")
    assert _same(decode_vehicle_state(mine), s)
    assert _same(decode_vehicle_state(lib), s)


def test_other_encodings_go_through_the_library() -> None:
    """Big-endian data (another vendor's writer) decodes through cyclonedds' deserializer."""
    s = VehicleState(vehicle_id=2, seq=9, stamp=math.pi, position=[1.0, -0.0, 3.0],
                     velocity=[0.0] * 3, acceleration=[0.0] * 3, attitude=[0.1, 0.2, 0.3],
                     rates=[5e-324, 2.0, 3.0], role=1, mode=3)
    big = s.serialize(endianness=Endianness.Big)
    assert big[:2] == b"\x00\x00"
    assert _same(decode_vehicle_state(big), s)


def test_codec_and_swarm_state_through_dds() -> None:
    """Encoded writes reach a library reader, library writes reach the codec's take, and a
    SwarmState of 500 vehicles arrives whole."""
    did, dom = isolated_domain()
    qos = PROFILES["qos2"].to_qos()
    pw, pr = participant(did), participant(did)
    w = DataWriter(pw, Topic(pw, "codec_test", VehicleState, qos=qos), qos=qos)
    r = DataReader(pr, Topic(pr, "codec_test", VehicleState, qos=qos), qos=qos)
    sw = DataWriter(pw, Topic(pw, "codec_swarm", SwarmState, qos=qos), qos=qos)
    sr = DataReader(pr, Topic(pr, "codec_swarm", SwarmState, qos=qos), qos=qos)
    try:
        assert wait_until(lambda: r.get_subscription_matched_status().current_count == 1
                          and sr.get_subscription_matched_status().current_count == 1)
        sent = [VehicleState(vehicle_id=i % 4, seq=i, stamp=0.01 * i, position=[i, 2.0, 3.0],
                             velocity=[0.0] * 3, acceleration=[0.0] * 3, attitude=[0.0] * 3,
                             rates=[0.0] * 3, role=int(i % 4 != 0), mode=1) for i in range(40)]
        for s in sent[:20]:
            write_vehicle_state(w, encode_vehicle_state(*_fields(s)))
        for s in sent[20:]:
            w.write(s)
        got: list = []
        assert wait_until(lambda: got.extend(take_vehicle_states(r)) or len(got) >= 40)
        got.sort(key=lambda s: s.seq)  # take() groups samples by instance (vehicle id)
        assert [_fields(s) for s in got] == [_fields(s) for s in sent]
        assert all(s.sample_info.valid_data for s in got)
        rng = np.random.default_rng(0)
        state = rng.normal(size=(500, 12))
        sw.write(swarm_state(7, 1, 0.5, np.arange(500), state, np.ones((500, 3)),
                             np.ones(500), np.full(500, 2)))
        batch: list = []
        assert wait_until(lambda: batch.extend(sr.take(N=4)) or len(batch) >= 1)
        b = batch[0]
        assert b.swarm_id == 7 and len(b.vehicle_id) == 500 and b.mode == [2] * 500
        np.testing.assert_array_equal(np.reshape(b.position, (500, 3)), state[:, 0:3])
        np.testing.assert_array_equal(np.reshape(b.rates, (500, 3)), state[:, 9:12])
    finally:
        for e in (pw, pr, dom):
            e.__del__()


def test_the_vehicle_state_layout_is_the_established_one() -> None:
    """The layout derived from the declaration is the one peers and recorded data rely on:
    the struct format and the NumPy record (names, offsets, the 15-double ``values``)."""
    assert VEHICLE_STATE.format == "<4siId15dbb2x"
    established = np.dtype([
        ("header", "V4"), ("vehicle_id", "<i4"), ("seq", "<u4"), ("stamp", "<f8"),
        ("values", "<f8", (15,)), ("role", "i1"), ("mode", "i1"), ("pad", "V2"),
    ])
    assert established == VEHICLE_DTYPE


def test_encode_takes_the_declared_fields_in_order() -> None:
    """encode_vehicle_state's parameters are VehicleState's fields, in declaration order."""
    names = [f.name for f in wire.layout(VehicleState).fields]
    assert list(inspect.signature(encode_vehicle_state).parameters) == names


def _padded_type() -> type:
    """A type whose fields need XCDR1 alignment padding, and a block, unlike VehicleState."""
    cls = make_idl_struct("Padded", "skyflock_test::Padded", {
        "flag": t.int8, "value": t.float64, "small": t.int16, "ids": t.array[t.int32, 3],
        "tail": t.uint8, "big": t.uint64, "f": t.float32,
    }, field_annotations={"flag": {"key": True}})
    return annotate.final(cls)


def test_padded_layouts_are_the_library_serialization() -> None:
    """xcdr1_format, xcdr1_dtype and xcdr1_size agree with the binding on a type that needs
    padding between fields and at the end."""
    cls = _padded_type()
    lay = wire.layout(cls)
    sample = cls(flag=-3, value=-0.0, small=-2, ids=[2**31 - 1, -(2**31), 7], tail=255,
                 big=2**64 - 1, f=1.5)
    lib = sample.serialize()
    fmt = struct.Struct(wire.xcdr1_format(lay))
    assert fmt.format == "<4sb7xdh2x3iB7xQf"
    assert len(lib) == wire.xcdr1_size(lay) and fmt.size == len(lib)  # already a multiple of 4
    assert fmt.pack(b"\x00\x01\x00\x00", -3, -0.0, -2, 2**31 - 1, -(2**31), 7, 255, 2**64 - 1,
                    1.5) == lib
    (row,) = np.frombuffer(lib, wire.xcdr1_dtype(lay))
    assert [row[c.name].tolist() for c in wire.columns(lay)] == [
        -3, -0.0, -2, [2**31 - 1, -(2**31), 7], 255, 2**64 - 1, 1.5]
    assert wire.xcdr1_items(lay)[3] == slice(4, 7)


def test_layout_refuses_what_it_cannot_lay_out() -> None:
    """No extensibility declared, or a variable-size field in a fixed layout: a clear error."""
    plain = make_idl_struct("Plain", "skyflock_test::Plain", {"a": t.int32})
    with pytest.raises(TypeError, match="Plain: declare its extensibility"):
        wire.layout(plain)
    with pytest.raises(ValueError, match=r"FormationConfig\.damping_mode: not fixed-size"):
        wire.columns(wire.layout(FormationConfig))
