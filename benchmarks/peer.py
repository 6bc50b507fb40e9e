"""The second process of the DDS benchmarks: ``python -m benchmarks.peer pong|sink ...``.

``pong`` echoes every VehicleState from the ping topic onto the pong topic
(``--mode codec``: taken as a decoded batch by skyflock.comms.codec, the agents'
path, and its bytes written back; ``--mode c``: taken into rows and written back
through Cyclone's C API, skyflock.comms.cvehicle; ``--mode compiled``: the same calls
from compiled code, as the agents' loop makes them, skyflock.distributed.flight;
``--mode library``: cyclonedds' ``take``/``write``). ``sink`` counts the vehicle
states that arrive (VehicleState samples, or the vehicles inside SwarmState samples)
and prints one JSON line:
how many, and the span between the first and the last arrival.
Both join the benchmark's loopback-only domain by its discovery tag.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from cyclonedds.core import (
    InstanceState,
    Policy,
    Qos,
    ReadCondition,
    SampleState,
    ViewState,
    WaitSet,
)
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from skyflock.comms import cvehicle as cv
from skyflock.comms.codec import take_vehicle_batch, take_vehicle_states, write_vehicle_state
from skyflock.comms.config import cyclone_xml
from skyflock.comms.messages import SwarmState, VehicleState
from skyflock.comms.qos import PROFILES
from skyflock.distributed import flight
from skyflock.distributed.flight import CLOCK_MONOTONIC, clock_now, dds_take, dds_write

DOMAIN = 0
PING, PONG, FLOOD = "skyflock_bench_ping", "skyflock_bench_pong", "skyflock_bench_flood"
ANY = SampleState.Any | ViewState.Any | InstanceState.Any
PING_QOS = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.History.KeepLast(1))


class Endpoints:
    """A participant of the benchmark domain with a reader and (optionally) a writer."""

    def __init__(self, tag: str, read: str, kind: type, qos: Qos, write: str | None = None) -> None:
        self.domain = Domain(DOMAIN, cyclone_xml(tag))
        self.part = DomainParticipant(DOMAIN)
        self.reader = DataReader(self.part, Topic(self.part, read, kind, qos=qos), qos=qos)
        self.writer = (DataWriter(self.part, Topic(self.part, write, kind, qos=qos), qos=qos)
                       if write else None)
        self.waitset = WaitSet(self.part)
        self.waitset.attach(ReadCondition(self.reader, ANY))

    def wait(self, seconds: float) -> int:
        return self.waitset.wait(duration(seconds=seconds))

    def close(self) -> None:
        self.part.__del__()
        self.domain.__del__()


def fields(s: VehicleState) -> tuple:
    return (s.vehicle_id, s.seq, s.stamp, s.position, s.velocity, s.acceleration, s.attitude,
            s.rates, s.role, s.mode)


def pong_c(tag: str, seconds: float) -> None:
    """The echo through Cyclone's C API (``comms.cvehicle``): take into rows, write them back."""
    domain = Domain(DOMAIN, cyclone_xml(tag))
    part = DomainParticipant(DOMAIN)
    reader = cv.CVehicleReader(cv.CVehicleTopic(part, PING, PING_QOS), PING_QOS, 16)
    writer = cv.CVehicleWriter(cv.CVehicleTopic(part, PONG, PING_QOS), PING_QOS)
    base, size = reader.rows.ctypes.data, cv.VEHICLE_C_DTYPE.itemsize
    valid = reader.infos["valid_data"]
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            if reader.wait(500_000_000):
                for k in range(reader.take()):
                    if valid[k]:
                        writer.write_address(base + k * size)
    finally:
        cv.close(reader, writer)
        part.__del__()
        domain.__del__()


if flight.HAVE_NUMBA:
    from numba import njit, types

    dds_waitset_wait = types.ExternalFunction(
        "dds_waitset_wait", types.int32(types.int32, types.int64, types.int64, types.int64))

    @njit(cache=True, nogil=True)
    def echo(reader, waitset, writer, io, seconds):
        """The echo in compiled code: wait, take (flight's ``dds_take``), write each row back
        (its ``dds_write``) until ``seconds`` pass; ``io`` = (rows, infos, the row pointers'
        address, a timespec)."""
        rows, infos, bufs, ts = io
        cap = rows.shape[0]
        end = clock_now(ts, CLOCK_MONOTONIC) + seconds
        while clock_now(ts, CLOCK_MONOTONIC) < end:
            if dds_waitset_wait(waitset, 0, 0, 500_000_000) <= 0:
                continue
            n = dds_take(reader, bufs, infos.ctypes.data, cap, cap)
            for k in range(n):
                if infos[k].valid_data:
                    dds_write(writer, rows[k:].ctypes.data)


def pong_compiled(tag: str, seconds: float) -> None:
    """The echo as the agents' loop calls Cyclone: dds_take and dds_write from compiled code."""
    domain = Domain(DOMAIN, cyclone_xml(tag))
    part = DomainParticipant(DOMAIN)
    reader = cv.CVehicleReader(cv.CVehicleTopic(part, PING, PING_QOS), PING_QOS, 16)
    writer = cv.CVehicleWriter(cv.CVehicleTopic(part, PONG, PING_QOS), PING_QOS)
    try:
        echo(reader.handle, reader.waitset, writer.handle,
             (reader.rows, reader.infos, reader.buffers, np.zeros(2, np.int64)), seconds)
    finally:
        cv.close(reader, writer)
        part.__del__()
        domain.__del__()


def pong(tag: str, mode: str, seconds: float) -> None:
    if mode in ("c", "compiled"):
        (pong_c if mode == "c" else pong_compiled)(tag, seconds)
        return
    ep = Endpoints(tag, PING, VehicleState, PING_QOS, write=PONG)
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            if ep.wait(0.5) <= 0:
                continue
            if mode == "codec":  # the agents' receive path, then the sample's bytes back
                for row in take_vehicle_batch(ep.reader, 16).rows:
                    write_vehicle_state(ep.writer, row.tobytes())
            else:
                for s in ep.reader.take(N=16):
                    if s.sample_info.valid_data:
                        ep.writer.write(s)
    finally:
        ep.close()


def sink(tag: str, kind: str, seconds: float) -> None:
    typ = SwarmState if kind == "swarm" else VehicleState
    ep = Endpoints(tag, FLOOD, typ, PROFILES["qos2"].to_qos())
    print(json.dumps({"ready": True}), flush=True)
    end = time.monotonic() + seconds
    count, first, last = 0, None, None
    try:
        while time.monotonic() < end:
            if ep.wait(0.2) <= 0:
                if last is not None and time.perf_counter() - last > 1.0:
                    break  # the writer has stopped
                continue
            got = ep.reader.take(N=256) if kind == "swarm" else take_vehicle_states(ep.reader, 256)
            now = time.perf_counter()
            for s in got:
                if s.sample_info.valid_data:
                    count += len(s.vehicle_id) if kind == "swarm" else 1
                    first = now if first is None else first
                    last = now
    finally:
        ep.close()
    print(json.dumps({"received": count, "span": (last - first) if first is not None else 0.0}),
          flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.peer")
    ap.add_argument("role", choices=("pong", "sink"))
    ap.add_argument("--tag", required=True)
    ap.add_argument("--mode", choices=("c", "compiled", "codec", "library"), default="codec")
    ap.add_argument("--kind", choices=("vehicle", "swarm"), default="vehicle")
    ap.add_argument("--seconds", type=float, default=10.0)
    a = ap.parse_args()
    if a.role == "pong":
        pong(a.tag, a.mode, a.seconds)
    else:
        sink(a.tag, a.kind, a.seconds)


if __name__ == "__main__":
    main()
