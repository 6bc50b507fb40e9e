"""An MCAP file put together from whole chunks of message records (NumPy bytes).

mcap's own ``Writer`` takes one message per Python call (about 20 us each: a 100-follower
run's half a million messages would cost seconds). Here a chunk arrives whole, as the
bytes of its Message records per channel (``cdr_layout`` builds them as arrays), and its
Message Index records are built from arrays too. Channel records (one per topic: six hundred
for a 100-follower run, each written twice, in the data and in the summary) are packed once
with ``struct``, the spec's layout (mcap's class writing itself costs about 20 us each), and
so are the Chunk Index and Statistics records, whose maps have an entry per channel (the
same bytes as mcap's classes write, tested). Every other record (Header, Schema, Chunk,
Metadata, Summary Offset, Footer) is mcap's own record class writing itself, in the order
and with the summary that mcap's ``Writer`` gives a file; mcap's reader reads it back
(tested, CRCs checked). Chunks are compressed by zstd on every core (its own worker
threads), each part as it is built.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from numpy.typing import NDArray

from .cdr_layout import MESSAGE_OPCODE, RECORD_HEADER

MAGIC = b"\x89MCAP0\r\n"


@dataclass
class Part:
    """Message records in a chunk: ``log_time`` (B, C) of the channels ``channels`` (C,),
    each column in time order; ``data`` holds the records present, row by row."""

    channels: NDArray[np.uint16]  # (C,)
    log_time: NDArray[np.uint64]  # (B, C) [ns]
    data: bytes | memoryview  # the records, byte by byte
    offsets: NDArray[np.int64]  # (B, C) where each record starts in ``data``
    present: NDArray[np.bool_] | None = None  # (B, C) the records there (None: all)

    @classmethod
    def of_records(cls, records: np.ndarray, present: NDArray[np.bool_] | None = None) -> Part:
        """From (B, C) or (B,) ``cdr_layout.RecordLayout`` records, one channel a column,
        and which of them to write."""
        if not records.size:  # nothing to write (chunk() leaves it out)
            return cls(np.zeros(0, np.uint16), np.zeros((0, 0), np.uint64), b"",
                       np.zeros((0, 0), np.int64))
        rec = records.reshape(len(records), -1)
        size = rec.dtype.itemsize
        if present is None or bool(present.all()):
            offsets = np.arange(rec.size, dtype=np.int64).reshape(rec.shape) * size
            return cls(rec["channel"][0], rec["log_time"], _bytes_of(rec), offsets)
        mask = present.reshape(rec.shape)
        offsets = (np.cumsum(mask.reshape(-1)) - 1).reshape(rec.shape) * size
        # the records' bytes, padding included (selecting the records themselves would copy
        # their fields only and leave the padding between them undefined)
        raw = np.ascontiguousarray(rec).reshape(-1).view(np.uint8).reshape(-1, size)
        return cls(rec["channel"][0], rec["log_time"], _bytes_of(raw[mask.reshape(-1)]),
                   offsets, mask)

    @classmethod
    def of_messages(cls, channel: int, log_time: Sequence[int], payloads: Sequence[bytes]) -> Part:
        """From CDR payloads of one channel (one per log time [ns])."""
        pieces: list[bytes] = []
        for t, p in zip(log_time, payloads, strict=True):  # each record's header, its payload
            pieces += [struct.pack("<BQHIQQ", MESSAGE_OPCODE, RECORD_HEADER - 9 + len(p), channel,
                                   0, t, t), p]
        lengths = np.array([RECORD_HEADER + len(p) for p in payloads], np.int64)
        offsets = np.concatenate(([0], np.cumsum(lengths)[:-1])).astype(np.int64)
        return cls(np.array([channel], np.uint16),
                   np.asarray(log_time, np.uint64).reshape(-1, 1), b"".join(pieces),
                   offsets.reshape(-1, 1))

    def count(self) -> NDArray[np.int64]:
        """(C,) records of each channel."""
        if self.present is None:
            return np.full(len(self.channels), len(self.log_time), np.int64)
        return self.present.sum(axis=0)

    def times(self) -> NDArray[np.uint64]:
        return self.log_time if self.present is None else self.log_time[self.present]

    def indexes(self, start: int) -> list[bytes]:
        """The Message Index record of each channel, its records placed at ``start`` in the
        chunk."""
        if self.present is None:  # columns of one length: one packed array of records
            b = len(self.log_time)
            rec = np.empty(len(self.channels), _index_dtype(b))
            rec["opcode"], rec["channel"] = Opcode.MESSAGE_INDEX, self.channels
            rec["bytes"], rec["length"] = 16 * b, 6 + 16 * b
            rec["entries"][:, :, 0] = self.log_time.T
            rec["entries"][:, :, 1] = self.offsets.T + start
            raw = rec.tobytes()
            return [raw[i * rec.itemsize:(i + 1) * rec.itemsize] for i in range(len(rec))]
        out = []
        for c, channel in enumerate(self.channels.tolist()):
            rows = self.present[:, c]
            entries = np.empty((int(rows.sum()), 2), "<u8")
            entries[:, 0], entries[:, 1] = self.log_time[rows, c], self.offsets[rows, c] + start
            body = entries.tobytes()
            out.append(struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + len(body), channel,
                                   len(body)) + body)
        return out


def _bytes_of(a: np.ndarray) -> memoryview:
    """The bytes of array ``a`` (C-contiguous), without a copy."""
    return np.ascontiguousarray(a).reshape(-1).view(np.uint8).data


def channel_record(channel_id: int, schema_id: int, topic: str, encoding: str) -> bytes:
    """A Channel record (opcode, length, id, schema id, topic, message encoding, an empty
    metadata map), as mcap's ``Channel.write`` gives it."""
    t, e = topic.encode(), encoding.encode()
    body = struct.pack(f"<HHI{len(t)}sI{len(e)}sI", channel_id, schema_id, len(t), t, len(e), e,
                       0)
    return struct.pack("<BQ", Opcode.CHANNEL, len(body)) + body


def _index_dtype(entries: int) -> np.dtype:
    """A Message Index record with ``entries`` (log time, offset) pairs."""
    return np.dtype({"names": ["opcode", "length", "channel", "bytes", "entries"],
                     "formats": ["u1", "<u8", "<u2", "<u4", ("<u8", (entries, 2))],
                     "offsets": [0, 1, 9, 11, 15], "itemsize": 15 + 16 * entries})


def _pairs(m: dict[int, int]) -> bytes:
    """A map of uint16 to uint64 as MCAP writes it: its byte length, then the pairs."""
    pairs = np.array(list(m.items()), np.uint64).reshape(-1, 2)
    packed = np.empty(len(pairs), np.dtype([("k", "<u2"), ("v", "<u8")]))  # 10 bytes each
    packed["k"], packed["v"] = pairs[:, 0], pairs[:, 1]
    return struct.pack("<I", packed.nbytes) + packed.tobytes()


def chunk_index_record(c: ChunkIndex) -> bytes:
    """``c`` as mcap's ``ChunkIndex.write`` gives it (a call per map entry there)."""
    comp = c.compression.encode()
    body = b"".join([
        struct.pack("<QQQQ", c.message_start_time, c.message_end_time, c.chunk_start_offset,
                    c.chunk_length), _pairs(c.message_index_offsets),
        struct.pack(f"<QI{len(comp)}sQQ", c.message_index_length, len(comp), comp,
                    c.compressed_size, c.uncompressed_size)])
    return struct.pack("<BQ", Opcode.CHUNK_INDEX, len(body)) + body


def statistics_record(s: Statistics) -> bytes:
    """``s`` as mcap's ``Statistics.write`` gives it."""
    body = struct.pack("<QHIIIIQQ", s.message_count, s.schema_count, s.channel_count,
                       s.attachment_count, s.metadata_count, s.chunk_count,
                       s.message_start_time, s.message_end_time) + _pairs(
                           s.channel_message_counts)
    return struct.pack("<BQ", Opcode.STATISTICS, len(body)) + body


class McapFile:
    """Writes ``path``: schemas and channels first, then chunks, then the summary."""

    def __init__(self, path: Path, library: str, level: int | None = 1) -> None:
        """``level``: zstd's compression level of the chunks; None: not compressed."""
        self._f: BinaryIO = open(path, "wb")  # noqa: SIM115 (closed by finish)
        self._zstd = (None if level is None
                      else zstandard.ZstdCompressor(level=level, write_checksum=True,
                                                    threads=-1))
        self.compression = "" if level is None else "zstd"
        self.schemas: list[Schema] = []
        self.channels: list[bytes] = []  # their Channel records
        self.chunk_indexes: list[ChunkIndex] = []
        self.metadata_indexes: list[MetadataIndex] = []
        self.counts: dict[int, int] = {}
        self.start, self.end = 0, 0
        self._f.write(MAGIC)
        self._write(Header(Profile.ROS2, library))

    def _write(self, record: McapRecord) -> int:
        """Write one record; returns its length in bytes."""
        b = RecordBuilder()
        record.write(b)
        data = b.end()
        self._f.write(data)
        return len(data)

    def schema(self, name: str, text: str) -> int:
        s = Schema(id=len(self.schemas) + 1, name=name, encoding=SchemaEncoding.ROS2,
                   data=text.encode())
        self.schemas.append(s)
        self._write(s)
        return s.id

    def channel(self, topic: str, schema_id: int) -> int:
        return int(self.channel_array([topic], schema_id)[0])

    def channel_array(self, topics: Sequence[str], schema_id: int) -> NDArray[np.uint16]:
        """A channel of ``schema_id`` for each of ``topics``, written at once: their ids."""
        first = len(self.channels) + 1
        records = [channel_record(cid, schema_id, t, MessageEncoding.CDR)
                   for cid, t in enumerate(topics, first)]
        self.channels += records
        self.counts.update(dict.fromkeys(range(first, first + len(records)), 0))
        self._f.write(b"".join(records))
        return np.arange(first, first + len(records), dtype=np.uint16)

    def metadata(self, name: str, values: dict[str, str]) -> None:
        offset = self._f.tell()
        length = self._write(Metadata(name=name, metadata=values))
        self.metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    def chunk(self, parts: Iterable[Part]) -> None:
        """One chunk of every part's records (each channel in one part only), with a Message
        Index per channel. Each part is handed to zstd as it comes (its threads compress it
        while the next is built): the parts are never joined uncompressed."""
        z = None if self._zstd is None else self._zstd.compressobj()
        kept: list[Part] = []
        pieces: list[Any] = []
        with ThreadPoolExecutor(1) as pool:
            for p in parts:
                if len(p.data):
                    kept.append(p)
                    pieces.append(p.data if z is None else pool.submit(z.compress, p.data))
            if z is not None:
                pieces = [f.result() for f in pieces]
        if not kept:
            return
        parts = kept
        sizes = [len(p.data) for p in parts]
        size, starts = sum(sizes), np.cumsum([0, *sizes[:-1]]).tolist()
        t0 = min(int(p.times().min()) for p in parts)
        t1 = max(int(p.times().max()) for p in parts)
        packed = b"".join(pieces if z is None else [*pieces, z.flush()])
        chunk_start = self._f.tell()
        # the Chunk record: mcap's class writes it without its data, the data follows uncopied;
        # no CRC (0: none), the zstd frame carries its own checksum
        b = RecordBuilder()
        Chunk(compression=self.compression, data=b"", message_start_time=t0, message_end_time=t1,
              uncompressed_crc=0, uncompressed_size=size).write(b)
        record = bytearray(b.end())
        record[1:9] = struct.pack("<Q", len(record) - 9 + len(packed))
        record[-8:] = struct.pack("<Q", len(packed))
        self._f.write(record)
        self._f.write(packed)
        index_start = at = self._f.tell()
        offsets: dict[int, int] = {}
        for p, start in zip(parts, starts, strict=True):
            records = p.indexes(start)
            for channel, n, r in zip(p.channels.tolist(), p.count().tolist(), records,
                                     strict=True):
                offsets[channel] = at
                at += len(r)
                self.counts[channel] += n
            self._f.write(b"".join(records))
        self.start = t0 if not self.chunk_indexes else min(self.start, t0)
        self.end = max(self.end, t1)
        self.chunk_indexes.append(ChunkIndex(
            message_start_time=t0, message_end_time=t1, chunk_start_offset=chunk_start,
            chunk_length=len(record) + len(packed), message_index_offsets=offsets,
            message_index_length=at - index_start, compression=self.compression,
            compressed_size=len(packed), uncompressed_size=size))

    def finish(self) -> None:
        """The Data End record, the summary (schemas, channels, statistics, chunk and metadata
        indexes, each group with its Summary Offset), the footer; closes the file."""
        self._write(DataEnd(data_section_crc=0))
        summary_start = self._f.tell()
        b = RecordBuilder()
        offsets: list[SummaryOffset] = []
        stats = Statistics(message_count=sum(self.counts.values()), schema_count=len(self.schemas),
                           channel_count=len(self.channels), attachment_count=0,
                           metadata_count=len(self.metadata_indexes),
                           chunk_count=len(self.chunk_indexes), message_start_time=self.start,
                           message_end_time=self.end,
                           channel_message_counts={c: n for c, n in self.counts.items() if n})
        groups: list[tuple[int, Sequence[McapRecord | bytes]]] = [
            (Opcode.SCHEMA, self.schemas), (Opcode.CHANNEL, self.channels),
            (Opcode.STATISTICS, [statistics_record(stats)]),
            (Opcode.CHUNK_INDEX, [chunk_index_record(c) for c in self.chunk_indexes]),
            (Opcode.METADATA_INDEX, self.metadata_indexes)]
        for opcode, records in groups:
            start = b.count
            for r in records:
                if isinstance(r, bytes):
                    b.write(r)
                else:
                    r.write(b)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=b.count - start))
        offset_start = summary_start + b.count
        for o in offsets:
            o.write(b)
        summary = b.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start),
                         zlib.crc32(summary))
        self._f.write(summary)
        self._write(Footer(summary_start=summary_start, summary_offset_start=offset_start,
                           summary_crc=crc))
        self._f.write(MAGIC)
        self._f.close()
