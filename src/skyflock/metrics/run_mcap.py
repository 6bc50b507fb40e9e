"""``run.mcap``: a run's records as ROS 2 messages, for Foxglove, PlotJuggler and Rerun.

Per vehicle K (0 = the leader), at ``output.mcap_rate`` (every record at most):
``/skyflock/uav_K/odom`` (nav_msgs/Odometry: pose in ``world``, twist in the body frame
``skyflock/uav_K``, as the ROS 2 bridge's), ``/skyflock/uav_K/pose``
(geometry_msgs/PoseStamped), and the metrics of ``timeseries.csv`` as std_msgs/Float64:
``radius_error`` (followers), ``prediction_error``, ``lyapunov_v``, each follower's
``leader_sample_age`` where the run recorded it, and with ``energy.enabled`` the battery's
``battery_soc``, ``energy_j``, ``power_w``, ``battery_voltage`` and ``battery_current``. Swarm-wide:
``/skyflock/separation`` (Float64), ``/skyflock/reference`` (PoseStamped, the leader's
reference), ``/skyflock/markers`` (visualization_msgs/MarkerArray at most :data:`MARKER_RATE`:
a sphere per vehicle coloured by its mode, the ring around the leader) and ``/rosout``
(rcl_interfaces/Log: mode changes, failsafe, failover, leader changes, lost records,
rejected samples, the end). Times: sim time from 0 for a run in process, the agents' UNIX
wall clock for a launch. See docs/mcap.md.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..comms.ros2_views import (
    NAMESPACE,
    WORLD_FRAME,
    body_frame,
    body_velocity,
    quaternion_xyzw,
    vehicle_name,
)
from ..dynamics.battery import SAMPLE_NAMES
from ..sim.result import Result
from ..version import __version__
from .cdr_layout import FLOAT64, odometry_layout, pose_stamped_layout, set_stamp
from .mcap_container import McapFile, Part
from .ros_schemas import schema_text
from .run_events import Event, events
from .run_markers import MarkerMaker

MARKER_RATE = 10.0  # [Hz] of /skyflock/markers (at most the record rate)
CHUNK_BYTES = 16 * 2**20  # uncompressed bytes of a chunk, about
ZSTD_LEVEL = -3  # the chunks' compression, a fast level: 3 % larger than level 1, faster
ROOT = f"/{NAMESPACE}"


@dataclass(frozen=True)
class Clock:
    """The stamps of a run's records [ns]: per sample, and per sample and vehicle."""

    base: str  # "sim" (seconds from the run's start) or "wall" (UNIX time)
    row: NDArray[np.uint64]  # (R,)
    vehicle: NDArray[np.uint64]  # (R, N)


def clock_of(res: Result) -> Clock:
    """Sim time in process; a launch's agents' own wall clocks (the common start plus sim
    time where a vehicle has no record), at every tick an agent recorded (past the Result's
    end: its /rosout entries)."""
    t = res.times
    n = res.states.shape[1]
    start = res.comm.get("start_at")
    if res.agents is not None and start is not None:
        row = float(start) + res.agents.times
        wall = np.where(np.isfinite(res.agents.wall), res.agents.wall, row[:, None])
        return Clock("wall", _ns(row), _ns(wall))
    ns = _ns(t)
    return Clock("sim", ns, np.repeat(ns[:, None], n, axis=1))


def _ns(seconds: NDArray[np.float64]) -> NDArray[np.uint64]:
    return np.rint(np.asarray(seconds) * 1e9).astype(np.uint64)


class Channels:
    """The file's schemas and channels, registered once, as arrays over the vehicles."""

    TYPES = ("nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseStamped", "std_msgs/msg/Float64",
             "visualization_msgs/msg/MarkerArray", "rcl_interfaces/msg/Log")

    def __init__(self, f: McapFile, res: Result) -> None:
        ids = {t: f.schema(t, schema_text(t)) for t in self.TYPES}
        odom, pose, num = (ids[t] for t in self.TYPES[:3])
        n = res.states.shape[1]
        names = [vehicle_name(k) for k in range(n)]
        frames = [body_frame(k) for k in range(n)]
        self.odom = f.channel_array([f"{ROOT}/{b}/odom" for b in names], odom)
        self.pose = f.channel_array([f"{ROOT}/{b}/pose" for b in names], pose)
        # metric -> (the vehicles that have it, their channels)
        self.series: dict[str, tuple[NDArray[np.int64], NDArray[np.uint16]]] = {}
        followers = ["radius_error"] + (["leader_sample_age"] if has_leader_age(res) else [])
        for m in ("prediction_error", "lyapunov_v", *followers, *energy_names(res)):
            who = np.arange(1 if m in followers else 0, n)
            self.series[m] = (who, f.channel_array([f"{ROOT}/{names[k]}/{m}" for k in who],
                                                   num))
        self.separation = f.channel(f"{ROOT}/separation", num)
        self.reference = f.channel(f"{ROOT}/reference", pose)
        self.markers = f.channel(f"{ROOT}/markers", ids[self.TYPES[3]])
        self.rosout = f.channel("/rosout", ids[self.TYPES[4]])
        self.pose_layout = pose_stamped_layout(WORLD_FRAME)
        # vehicles whose odometry has one layout (child frames skyflock/uav_0-9, uav_10-99,
        # ... can share one: the padding after the name evens them out), with that layout
        by_length = {n: odometry_layout(b, WORLD_FRAME)
                     for n, b in {len(b): b for b in frames}.items()}
        layouts = [by_length[len(b)] for b in frames]
        sizes = np.array([lay.dtype.itemsize for lay in layouts])
        groups = [np.flatnonzero(sizes == size) for size in np.unique(sizes)]
        self.odom_groups = [(who, layouts[who[-1]]) for who in groups]
        self.child_frame = np.array([b.encode() + b"\0" for b in frames])
        self.child_frame_length = np.array([len(b) + 1 for b in frames], np.uint32)


class Views:
    """The arrays the messages are cut from, at the records ``rows`` (computed once)."""

    def __init__(self, res: Result, rows: NDArray[np.int64]) -> None:
        st = res.states[rows]
        self.states = st
        self.alive = np.isfinite(st[:, :, 0])
        self.quaternion = quaternion_xyzw(st[:, :, 6:9])
        self.body_velocity = body_velocity(st[:, :, 6:9], st[:, :, 3:6])
        rad = np.full(st.shape[:2], np.nan)
        rad[:, 1:] = res.radius_error[rows]
        self.series = {"prediction_error": res.prediction_error[rows],
                       "lyapunov_v": res.lyapunov[rows], "radius_error": rad}
        if has_leader_age(res):
            age = np.full(st.shape[:2], np.nan)
            age[:, 1:] = res.leader_age[rows]
            self.series["leader_sample_age"] = age
        for i, name in enumerate(energy_names(res)):
            self.series[name] = res.battery[rows, :, i]


def energy_names(res: Result) -> tuple[str, ...]:
    """The battery's series of a run with energy.enabled (dynamics.battery), else none."""
    has = res.battery.ndim == 3 and res.battery.shape[2] == len(SAMPLE_NAMES)
    return SAMPLE_NAMES if has else ()


def has_leader_age(res: Result) -> bool:
    """The run recorded the age of the leader data each follower flew on."""
    return res.leader_age.shape == res.radius_error.shape and res.leader_age.size > 0


def write_mcap(res: Result, path: Path, level: int | None = ZSTD_LEVEL) -> None:
    """``run.mcap`` of ``res`` at ``path``, replaced in one rename (a killed writer leaves no
    part of a file); ``level``: zstd's, None for chunks left uncompressed."""
    tmp = path.with_name(f".{path.name}.tmp")
    f = McapFile(tmp, library=f"skyflock {__version__}", level=level)
    ch = Channels(f, res)
    clock = clock_of(res)
    o = res.scenario.output
    f.metadata("skyflock", {"scenario": res.scenario.name, "time": clock.base,
                            "exit_status": res.exit_status, "vehicles": str(res.states.shape[1]),
                            "record_rate_hz": f"{o.record_rate:g}",
                            "mcap_rate_hz": f"{o.record_rate / o.mcap_every():g}"})
    every = o.mcap_every()  # records from one per-vehicle message to the next
    rows = np.arange(0, res.samples, every)
    marker_every = max(every, round(o.record_rate / MARKER_RATE))
    src = Sources(res, ch, clock, Views(res, rows), MarkerMaker(res, marker_every, o.record_rate),
                  events(res, clock))
    for j0, j1 in blocks(len(rows), res.states.shape[1]):
        # its records; the last block: the events past the Result's end too
        a, b = j0 * every, len(clock.row) if j1 == len(rows) else j1 * every
        f.chunk(_block_parts(src, rows, j0, j1, a, b))
    f.finish()
    os.replace(tmp, path)


@dataclass(frozen=True)
class Sources:
    """What the chunks of one file are built from."""

    res: Result
    channels: Channels
    clock: Clock
    views: Views
    markers: MarkerMaker
    log: list[Event]  # the /rosout entries


def _block_parts(src: Sources, rows: NDArray[np.int64], j0: int, j1: int, a: int,
                 b: int) -> Iterator[Part]:
    """The parts of one chunk, built one after the other as the chunk takes them: the
    written rows ``rows[j0:j1]`` of every vehicle, and the markers and events of the records
    ``a..b``."""
    res, ch, clock = src.res, src.channels, src.clock
    yield from _vehicle_parts(ch, clock.vehicle[rows[j0:j1]], src.views, j0, j1)
    yield from _swarm_parts(res, ch, clock, rows[j0:j1])
    every = src.markers.every
    marked = range(-(-a // every) * every, min(b, res.samples), every)
    stamps = [int(clock.row[i]) for i in marked]
    yield Part.of_messages(ch.markers, stamps, src.markers.encode(marked, stamps))
    mine = [e for e in src.log if a <= e.sample < b]
    yield Part.of_messages(ch.rosout, [e.time for e in mine], [e.cdr() for e in mine])


def blocks(rows: int, n: int) -> Iterator[tuple[int, int]]:
    """Ranges of the ``rows`` written records of ``n`` vehicles, about :data:`CHUNK_BYTES`
    each."""
    per_row = n * (FLOAT64.dtype.itemsize * 4 + 900)  # odometry, pose, the series
    step = max(1, CHUNK_BYTES // per_row)
    for a in range(0, max(rows, 1), step):  # one block at least: the /rosout entries
        yield a, min(a + step, rows)


def _vehicle_parts(ch: Channels, t: NDArray[np.uint64], v: Views, a: int,
                   b: int) -> Iterator[Part]:
    """Odometry, pose and the metrics of every vehicle in rows a..b of ``v`` (stamps ``t``),
    one array each."""
    st = v.states[a:b]
    alive = v.alive[a:b]
    for who, layout in ch.odom_groups:
        live = alive[:, who]
        odom = layout.records(ch.odom[who], t[:, who])
        set_stamp(odom, t[:, who])
        odom["child_frame_id_length"] = ch.child_frame_length[who]
        odom["child_frame_id"] = ch.child_frame[who]
        odom["position"] = st[:, who, 0:3]
        odom["orientation"] = v.quaternion[a:b, who]
        odom["linear"] = v.body_velocity[a:b, who]
        odom["angular"] = st[:, who, 9:12]
        pose = ch.pose_layout.records(ch.pose[who], t[:, who])
        for name in ("stamp_sec", "stamp_nanosec", "position", "orientation"):
            pose[name] = odom[name]
        yield Part.of_records(odom, live)
        yield Part.of_records(pose, live)
    for name, (who, channels) in ch.series.items():
        values = v.series[name][a:b, who]
        keep = alive[:, who] & np.isfinite(values)  # none around a leader with no record
        rec = FLOAT64.records(channels, t[:, who])
        rec["data"] = values
        yield Part.of_records(rec, keep)


def float_part(channel: int, t: NDArray[np.uint64], values: NDArray[np.float64]) -> Part:
    """std_msgs/Float64 messages of ``values`` at ``t`` [ns]."""
    rec = FLOAT64.records(channel, t)
    rec["data"] = values
    return Part.of_records(rec)


def _swarm_parts(res: Result, ch: Channels, clock: Clock,
                 rows: NDArray[np.int64]) -> list[Part]:
    t = clock.row[rows]
    sep = res.separation[rows]
    keep = np.isfinite(sep)
    ref_ok = np.all(np.isfinite(res.reference[rows]), axis=1)
    ref: np.ndarray = ch.pose_layout.records(ch.reference, t[ref_ok])
    set_stamp(ref, t[ref_ok])
    ref["position"] = res.reference[rows][ref_ok]
    ref["orientation"] = (0.0, 0.0, 0.0, 1.0)
    return [float_part(ch.separation, t[keep], sep[keep]), Part.of_records(ref)]
