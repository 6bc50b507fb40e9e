"""MCAP message records of fixed-layout ROS 2 messages, many at once, as NumPy structured arrays.

A message whose fields all have a fixed size (numbers, fixed arrays, strings that are the
same in every message of a channel) has the same CDR bytes layout in every message: a
packed structured dtype describes it, and one array of that dtype holds many messages,
filled column by column. :class:`RecordLayout` is that dtype with the 31 bytes of the MCAP
Message record in front (opcode, length, channel, sequence, log and publish time), so the
array's bytes are the records themselves, ready to go into a chunk. The CDR rules: little
endian (encapsulation 0x0001), each number aligned to its size counted from the end of the
4-byte encapsulation header, a string as a uint32 length (with the NUL) and its bytes.
mcap-ros2-support's encoder writes the same bytes (tested).
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

MESSAGE_OPCODE = 0x05
RECORD_HEADER = 31  # opcode (1) + length (8) + channel (2) + sequence (4) + two times (8 + 8)
CDR_LE = b"\x00\x01\x00\x00"  # the CDR encapsulation header: plain CDR, little endian


@dataclass(frozen=True)
class Number:
    """A numeric field or fixed array: ``dtype`` like "<f8", ``shape`` () or (n,)."""

    name: str
    dtype: str
    shape: tuple[int, ...] = ()


@dataclass(frozen=True)
class Text:
    """A string field with the same value in every message of the channel."""

    name: str
    value: str


Field = Number | Text

_RECORD = (("opcode", "u1"), ("length", "<u8"), ("channel", "<u2"), ("sequence", "<u4"),
           ("log_time", "<u8"), ("publish_time", "<u8"))


class RecordLayout:
    """The MCAP Message records of one channel's fixed-layout message, as a NumPy dtype."""

    def __init__(self, fields: Sequence[Field]) -> None:
        names: list[str] = []
        formats: list[Any] = []  # dtype strings, dtypes and (dtype, shape)
        offsets: list[int] = []
        at = 0
        for name, fmt in _RECORD:
            names.append(name)
            formats.append(fmt)
            offsets.append(at)
            at += np.dtype(fmt).itemsize
        names.append("encapsulation")
        formats.append("S4")
        offsets.append(at)
        at += 4
        self.texts: dict[str, bytes] = {}
        at = place(fields, at, at, (names, formats, offsets), self.texts)  # origin: here
        self.dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets,
                               "itemsize": at})
        self.payload = at - RECORD_HEADER  # CDR bytes of one message

    def records(self, channel: int | NDArray[np.uint16],
                log_time: NDArray[np.uint64]) -> np.ndarray:
        """Records shaped like ``log_time`` [ns] (publish time the same), of ``channel``
        (broadcast against it), zero-filled but for the record header and the strings."""
        n = int(np.prod(log_time.shape))
        out = np.tile(self._template, n).view(self.dtype).reshape(log_time.shape)
        out["channel"] = channel
        out["log_time"] = log_time
        out["publish_time"] = log_time
        return out

    @functools.cached_property
    def _template(self) -> NDArray[np.uint8]:
        """The bytes of one record: zero but for the record header and the strings."""
        one = np.zeros(1, self.dtype)
        one["opcode"] = MESSAGE_OPCODE
        one["length"] = self.dtype.itemsize - 9  # the record's length after opcode and length
        one["encapsulation"] = CDR_LE
        return _with_texts(one, self.texts)


def _with_texts(one: np.ndarray, texts: dict[str, bytes]) -> NDArray[np.uint8]:
    """The bytes of the one-item array ``one`` with its strings (and their lengths) set."""
    for name, data in texts.items():
        one[f"{name}_length"] = len(data)
        one[name] = data
    return one.view(np.uint8)


def place(fields: Sequence[Field], at: int, origin: int,
          columns: tuple[list[str], list[Any], list[int]], texts: dict[str, bytes]) -> int:
    """Append ``fields`` to the (names, formats, offsets) of a dtype, the first at byte ``at``,
    each aligned to its size counted from ``origin``; ``texts`` gets each string's bytes.
    Returns where the fields end."""
    names, formats, offsets = columns
    for f in fields:
        if isinstance(f, Text):
            at = _align(at, origin, 4)
            data = f.value.encode() + b"\0"
            names += [f"{f.name}_length", f.name]
            formats += ["<u4", f"S{len(data)}"]
            offsets += [at, at + 4]
            at += 4 + len(data)
            texts[f.name] = data
        else:
            item = np.dtype(f.dtype)
            at = _align(at, origin, item.itemsize)
            names.append(f.name)
            formats.append((item, f.shape) if f.shape else item)
            offsets.append(at)
            at += item.itemsize * int(np.prod(f.shape))
    return at


class StructLayout:
    """A CDR struct of fixed-size fields starting ``start`` bytes past the CDR origin, as a
    dtype whose items follow each other without changing their alignment (``None`` if the
    struct's size does not keep it: its ``dtype`` is then unusable for arrays)."""

    def __init__(self, fields: Sequence[Field], start: int) -> None:
        names: list[str] = []
        formats: list[Any] = []
        offsets: list[int] = []
        self.texts: dict[str, bytes] = {}
        end = place(fields, start, 0, (names, formats, offsets), self.texts)
        stride = _align(end, 0, 4) - start  # the next struct starts 4-aligned
        self.repeats = stride % 8 == 0  # every item at the same alignment as the first
        self.dtype = np.dtype({"names": names, "formats": formats,
                               "offsets": [o - start for o in offsets], "itemsize": stride})
        self.end = end

    def items(self, n: int) -> np.ndarray:
        """``n`` structs, zero but for the strings."""
        return np.tile(self._template, n).view(self.dtype)

    @functools.cached_property
    def _template(self) -> NDArray[np.uint8]:
        """The bytes of one struct: zero but for the strings."""
        return _with_texts(np.zeros(1, self.dtype), self.texts)


def _align(at: int, origin: int, size: int) -> int:
    return at + (-(at - origin)) % size


def stamp_fields(prefix: str = "stamp") -> list[Field]:
    """builtin_interfaces/Time: seconds and nanoseconds."""
    return [Number(f"{prefix}_sec", "<i4"), Number(f"{prefix}_nanosec", "<u4")]


def set_stamp(records: np.ndarray, time_ns: NDArray[np.uint64], prefix: str = "stamp") -> None:
    records[f"{prefix}_sec"] = time_ns // 1_000_000_000
    records[f"{prefix}_nanosec"] = time_ns % 1_000_000_000


def odometry_layout(child_frame: str, frame: str) -> RecordLayout:
    """nav_msgs/msg/Odometry, covariances left zero (unknown)."""
    return RecordLayout([*stamp_fields(), Text("frame_id", frame),
                         Text("child_frame_id", child_frame), Number("position", "<f8", (3,)),
                         Number("orientation", "<f8", (4,)),
                         Number("pose_covariance", "<f8", (36,)), Number("linear", "<f8", (3,)),
                         Number("angular", "<f8", (3,)), Number("twist_covariance", "<f8", (36,))])


def pose_stamped_layout(frame: str) -> RecordLayout:
    """geometry_msgs/msg/PoseStamped."""
    return RecordLayout([*stamp_fields(), Text("frame_id", frame),
                         Number("position", "<f8", (3,)), Number("orientation", "<f8", (4,))])


FLOAT64 = RecordLayout([Number("data", "<f8")])  # std_msgs/msg/Float64


def pack_format(codes: Sequence[str], start: int) -> tuple[str, int]:
    """The ``struct`` format of CDR fields with the struct ``codes`` ("i", "I", "d", "f", "B",
    or "Ns": N raw bytes, a string's after its "I" length), the first ``start`` bytes past
    the CDR origin, padding included; returns it and the offset where the fields end."""
    fmt, at = ["<"], start
    for code in codes:
        size = 1 if code.endswith("s") else struct.calcsize(code)
        pad = 0 if code.endswith("s") else -at % size
        if pad:
            fmt.append(f"{pad}x")
        fmt.append(code)
        at += pad + (int(code[:-1]) if code.endswith("s") else size)
    return "".join(fmt), at
