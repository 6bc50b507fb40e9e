"""DDS speed: VehicleState round trip between two Python processes beside ddsperf, throughput.

Round trip: this process writes a 144-byte VehicleState on the ping topic,
``benchmarks.peer pong`` (another interpreter) echoes it, this process waits on a
WaitSet for the echo; the next ping follows at once (ddsperf's ping mode). The
``compiled`` mode is the agents' own path: Cyclone's ``dds_write`` of a C struct and
``dds_take`` into preallocated rows (``comms.cvehicle``'s topic and rows) called from
compiled code by name, as the agents' loop calls them (``distributed.flight``), on both
sides; ``c`` makes the same calls from Python through ``ctypes``;
``codec`` is the in-process DDS transport's (``comms.codec``: encode and write the
sample through the binding, take it as a decoded batch); ``library`` is
cyclonedds' ``write``/``take``.
ddsperf (Debian's cyclonedds-tools) runs the same in C: ``ddsperf pong waitset``
and ``ddsperf ping size 144 waitset``, with CYCLONEDDS_URI set to the same
loopback-only configuration; its percentiles are reported per second, the
figure is their median, doubled: ddsperf prints half the round trip, which its
own ping rate confirms in every run (see :func:`ddsperf_round_trip`).
Reliable, keep-last 1 (ddsperf's ping/pong QoS).

Throughput: this process writes vehicle states as fast as it can for a few
seconds (qos2: reliable, keep all, so the writer goes at the reader's pace and
what is counted arrived), ``benchmarks.peer sink`` counts what arrives.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator

import numpy as np
from cyclonedds.core import DDSException
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic

from skyflock.comms import cvehicle as cv
from skyflock.comms.codec import (
    encode_vehicle_state,
    swarm_state,
    take_vehicle_batch,
    write_vehicle_state,
)
from skyflock.comms.compat import publication_matched, subscription_matched
from skyflock.comms.config import cyclone_xml, new_tag
from skyflock.comms.messages import SwarmState, VehicleState
from skyflock.comms.qos import PROFILES
from skyflock.distributed import flight
from skyflock.distributed.flight import CLOCK_MONOTONIC, clock_now, dds_take, dds_write

from .common import Row, Skipped, check
from .peer import DOMAIN, FLOOD, PING, PING_QOS, PONG, Endpoints, dds_waitset_wait, fields

SIZE = 144  # bytes of a serialized VehicleState (header included)
DDSPERF_LINE = re.compile(r"^\[\d+\] ([\d.]+) .*?size (\d+) mean ([\d.]+)us min ([\d.]+)us "
                          r"50% ([\d.]+)us 90% ([\d.]+)us "
                          r"99% ([\d.]+)us max ([\d.]+)us cnt (\d+)", re.M)
SWARM_BATCH = 1_000  # vehicles per SwarmState sample


def _sample(seq: int = 0) -> VehicleState:
    return VehicleState(vehicle_id=1, seq=seq, stamp=0.5, position=[1.0, 2.0, 5.0],
                        velocity=[0.1, 0.2, 0.0], acceleration=[0.0, 0.0, 0.0],
                        attitude=[0.01, 0.02, 0.0], rates=[0.0, 0.0, 0.0], role=1, mode=1)


def _peer(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "benchmarks.peer", *args],
                            stdout=subprocess.PIPE, text=True,
                            cwd=os.path.dirname(os.path.dirname(__file__)))


def _matched(ep: Endpoints, timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        r = subscription_matched(ep.reader)
        w = publication_matched(ep.writer) if ep.writer else 1
        if r and w:
            return
        time.sleep(0.01)
    raise RuntimeError("benchmark peer did not match within 10 s")


@contextlib.contextmanager
def _c_ping_endpoints(tag: str) -> Iterator[tuple]:
    """(reader of the echo, writer of the ping, the row pinged) on Cyclone's C API, matched."""
    domain = Domain(DOMAIN, cyclone_xml(tag))
    part = DomainParticipant(DOMAIN)
    reader = cv.CVehicleReader(cv.CVehicleTopic(part, PONG, PING_QOS), PING_QOS, 16)
    writer = cv.CVehicleWriter(cv.CVehicleTopic(part, PING, PING_QOS), PING_QOS)
    try:
        _c_matched(reader, writer)
        row = np.zeros(1, cv.VEHICLE_C_DTYPE)
        row[0] = (1, 0, 0.5, [1.0, 2.0, 5.0, 0.1, 0.2] + [0.0] * 10, 1, 1)
        yield reader, writer, row
    finally:
        cv.close(reader, writer)
        part.__del__()
        domain.__del__()


def _c_round_trip(tag: str, count: int) -> list[float]:
    """The ping through Cyclone's C API (``comms.cvehicle``): write a row, wait, take the echo."""
    with _c_ping_endpoints(tag) as (reader, writer, row):
        addr, seq, rtt = row.ctypes.data, row["seq"], []
        for i in range(count + 500):
            t = time.perf_counter()
            writer.write_address(addr)
            while not (reader.wait(1_000_000_000) and reader.take()):  # as ddsperf: wait, take
                pass
            if i >= 500:
                rtt.append(time.perf_counter() - t)
            seq += 1
    return rtt


if flight.HAVE_NUMBA:
    from numba import njit

    @njit(cache=True, nogil=True)
    def ping(writer, reader, waitset, io, count, warm, out):
        """``count`` round trips after ``warm`` unmeasured ones, in compiled code as the
        agents' loop calls Cyclone: write the row (``dds_write``), wait, take the echo
        (``dds_take``); ``io`` = (the row, the reader's rows, infos, row pointers' address,
        a timespec); each round trip [s] into ``out``."""
        row, rows, infos, bufs, ts = io
        cap = rows.shape[0]
        for i in range(count + warm):
            t = clock_now(ts, CLOCK_MONOTONIC)
            dds_write(writer, row.ctypes.data)
            while not (dds_waitset_wait(waitset, 0, 0, 1_000_000_000) > 0
                       and dds_take(reader, bufs, infos.ctypes.data, cap, cap) > 0):
                pass
            if i >= warm:
                out[i - warm] = clock_now(ts, CLOCK_MONOTONIC) - t
            row[0].seq += 1


def _compiled_round_trip(tag: str, count: int) -> list[float]:
    """The ping as the agents' compiled loop calls Cyclone (``distributed.flight``)."""
    with _c_ping_endpoints(tag) as (reader, writer, row):
        out = np.zeros(count)
        ping(writer.handle, reader.handle, reader.waitset,
             (row, reader.rows, reader.infos, reader.buffers, np.zeros(2, np.int64)),
             count, 500, out)
    return out.tolist()


def _c_matched(reader: cv.CVehicleReader, writer: cv.CVehicleWriter) -> None:
    end = time.monotonic() + 10
    while not (reader.matched() and writer.matched()):
        if time.monotonic() > end:
            raise RuntimeError("benchmark peer did not match within 10 s")
        time.sleep(0.01)


def _binding_round_trip(tag: str, mode: str, count: int) -> list[float]:
    """The ping through cyclonedds-python: the agents' codec path or the library's own."""
    ep = Endpoints(tag, PONG, VehicleState, PING_QOS, write=PING)
    try:
        _matched(ep)
        s = _sample()
        rtt = []
        for i in range(count + 500):
            t = time.perf_counter()
            if mode == "codec":  # the agents' path: encode, write; take a batch, decode
                write_vehicle_state(ep.writer, encode_vehicle_state(*fields(s)))
                while not len(take_vehicle_batch(ep.reader, 16).rows):
                    ep.wait(1.0)
            else:
                ep.writer.write(s)
                while not ep.reader.take(N=16):
                    ep.wait(1.0)
            if i >= 500:
                rtt.append(time.perf_counter() - t)
            s.seq += 1
    finally:
        ep.close()
    return rtt


def python_round_trip(mode: str, count: int) -> dict:
    """p50/p99 [us] of ``count`` round trips (after 500 unmeasured ones); mode compiled, c,
    codec, library."""
    tag = new_tag()
    peer = _peer(["pong", "--tag", tag, "--mode", mode, "--seconds", str(30 + count / 1000)])
    try:
        rtt = (_c_round_trip(tag, count) if mode == "c"
               else _compiled_round_trip(tag, count) if mode == "compiled"
               else _binding_round_trip(tag, mode, count))
    finally:
        peer.terminate()
        peer.wait(10)
    a = np.asarray(rtt) * 1e6
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "count": len(a)}


def ddsperf_round_trip(seconds: float) -> dict | str:
    """ddsperf ping/pong over the same loopback configuration, as round trips [us].

    ddsperf prints half the round trip (``(tnow - source_timestamp) / 2`` in its
    pong handler) and, per one-second line, how many round trips it made; its
    next ping goes out on each pong, so that rate is 1 / the mean round trip.
    ``factor`` is that measured mean over the printed mean: 2 says the printed
    figures are halves (they are doubled here), 1 would say whole round trips;
    anything else is returned as a reason, not a baseline. A reason string too if
    ddsperf is absent.
    """
    exe = shutil.which("ddsperf")
    if exe is None:
        return "ddsperf not found: make bench-deps (Debian package cyclonedds-tools, as root)"
    env = dict(os.environ, CYCLONEDDS_URI=cyclone_xml(new_tag()))
    pong = subprocess.Popen([exe, "-D", str(seconds + 3), "pong", "waitset"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(0.5)
        out = subprocess.run([exe, "-D", str(seconds), "ping", "size", str(SIZE), "waitset"],
                             env=env, capture_output=True, text=True, timeout=seconds + 20,
                             check=False).stdout
    finally:
        pong.terminate()
        pong.wait(10)
    lines = [m for m in DDSPERF_LINE.finditer(out) if int(m.group(2)) == SIZE]
    if len(lines) < 2:
        return f"ddsperf reported no round trips: {out.strip()[-200:]!r}"
    # the first line is the warm-up; every later one covers the time since the one before
    span = float(lines[-1].group(1)) - float(lines[0].group(1))
    lines = lines[1:]
    count = sum(int(m.group(9)) for m in lines)
    printed_mean = sum(float(m.group(3)) * int(m.group(9)) for m in lines) / count
    mean_from_rate = span / count * 1e6
    factor = mean_from_rate / printed_mean
    if 1.8 <= factor <= 2.2:
        scale = 2.0
    elif 0.9 <= factor <= 1.1:
        scale = 1.0
    else:
        return (f"ddsperf's printed mean ({printed_mean:.1f} us) is neither the round trip nor "
                f"half of it: its ping rate gives {mean_from_rate:.1f} us")
    return {"p50": scale * statistics.median(float(m.group(5)) for m in lines),
            "p99": scale * statistics.median(float(m.group(7)) for m in lines),
            "printed_p50": statistics.median(float(m.group(5)) for m in lines),
            "printed_mean": printed_mean, "mean_from_rate": mean_from_rate, "factor": factor,
            "scale": scale, "intervals": len(lines), "count": count}


def throughput(kind: str, seconds: float) -> dict:
    """Vehicle states per second that one writing process gets through to a reader process."""
    tag = new_tag()
    peer = _peer(["sink", "--tag", tag, "--kind", "swarm" if kind == "swarm" else "vehicle",
                  "--seconds", str(seconds + 30)])
    peer.stdout.readline()  # ready
    typ = SwarmState if kind == "swarm" else VehicleState
    qos = PROFILES["qos2"].to_qos()
    dom = Domain(0, cyclone_xml(tag))
    part = DomainParticipant(0)
    w = DataWriter(part, Topic(part, FLOOD, typ, qos=qos), qos=qos)
    try:
        end = time.monotonic() + 10
        while publication_matched(w) < 1 and time.monotonic() < end:
            time.sleep(0.01)
        state = np.random.default_rng(0).normal(size=(SWARM_BATCH, 12))
        s, written, seq, timeouts = _sample(), 0, 0, 0
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            seq += 1
            try:  # a reliable write blocks at the reader's pace, at most max_blocking_time
                if kind == "swarm":
                    w.write(swarm_state(0, seq, 0.5, np.arange(SWARM_BATCH), state,
                                        np.zeros((SWARM_BATCH, 3)), np.ones(SWARM_BATCH),
                                        np.ones(SWARM_BATCH)))
                elif kind == "codec":
                    write_vehicle_state(w, encode_vehicle_state(1, seq, 0.5, *fields(s)[3:]))
                else:
                    s.seq = seq
                    w.write(s)
                written += SWARM_BATCH if kind == "swarm" else 1
            except DDSException:
                timeouts += 1
        wall = time.perf_counter() - t0
        got = json.loads(peer.communicate(timeout=60)[0].strip().splitlines()[-1])
    finally:
        part.__del__()
        dom.__del__()
        if peer.poll() is None:
            peer.kill()
    rate = got["received"] / got["span"] if got["span"] > 0 else 0.0
    return {"written": written, "write_timeouts": timeouts, "write_wall": wall,
            "received": got["received"],
            "receive_span": got["span"], "states_per_s": rate}


def dds_rows(quick: bool) -> tuple[list[Row], list[Skipped], dict]:
    count = 2_000 if quick else 20_000
    raw: dict = {}
    rows: list[Row] = []
    skipped: list[Skipped] = []
    perf = ddsperf_round_trip(3.0 if quick else 10.0)
    raw["ddsperf"] = perf
    if isinstance(perf, dict):
        rows.append(Row("ddsperf round trip, mean from its ping rate (1 s / round trips)",
                        perf["mean_from_rate"], "us", "ddsperf's printed mean latency",
                        perf["printed_mean"], note="2: it prints half the round trip, doubled "
                        "in the rows below"))
    paths = {"compiled": "C API from compiled code: the agents' path",
             "c": "C API from Python, ctypes", "codec": "codec", "library": "library"}
    for mode in ("compiled", "c", "codec", "library") if flight.HAVE_NUMBA else ("c", "codec",
                                                                                  "library"):
        rt = python_round_trip(mode, count)
        raw[f"python_{mode}"] = rt
        for q in ("p50", "p99"):
            base = perf[q] if isinstance(perf, dict) else float("nan")
            target = "ratio <= 1.5" if (q == "p50" and mode == "compiled") else ""
            met = (rt[q] / base <= 1.5) if target and isinstance(perf, dict) else None
            path = paths[mode]
            rows.append(Row(f"DDS round trip {q}, VehicleState {SIZE} B, 2 Python processes "
                            f"({path})", rt[q], "us",
                            f"ddsperf ping/pong round trip {q}, {SIZE} B", base, target, met))
    if isinstance(perf, str):
        skipped.append(Skipped("ddsperf round trip", perf))
    secs = 1.5 if quick else 5.0
    base = throughput("library", secs)
    raw["throughput_library"] = base
    for kind, label in (("codec", "VehicleState samples (comms.codec)"),
                        ("swarm", f"SwarmState, {SWARM_BATCH:,} vehicles per sample")):
        t = throughput(kind, secs)
        raw[f"throughput_{kind}"] = t
        target = ">= 50,000" if kind == "swarm" else ""  # the batched type is the way to it
        rows.append(Row(f"DDS throughput, one Python writer process: {label}", t["states_per_s"],
                        "states/s", "VehicleState through cyclonedds' write()",
                        base["states_per_s"], target,
                        check(t["states_per_s"], ">=", 5e4) if target else None))
    return rows, skipped, raw
