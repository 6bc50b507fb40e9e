"""run.mcap's ``/skyflock/markers``: the swarm as a visualization_msgs/MarkerArray.

Each vehicle is a sphere (namespace ``vehicles``, id K) coloured by its mode; the formation
is drawn around the leader (namespace ``ring``): the ring of radius ``formation.radius`` at
the followers' altitude for the ring law in the horizontal plane, a see-through sphere of
that radius for the ring in 3D, nothing for the wedge or a user's law. Names, sizes and
colours are the ROS 2 bridge's (``comms.ros2_views``). Markers live for
:data:`LIFETIME_PERIODS` marker periods: a vehicle that stops recording disappears.

A marker's fields all have fixed sizes here (its strings are constant, its sequences empty
but the ring's points): the spheres of a sample are one NumPy array of a packed struct
(``cdr_layout.StructLayout``), the formation's marker one ``struct.pack``
(mcap-ros2-support's encoder, field by field in Python, takes over 50 times longer for a
100-vehicle swarm; the bytes are the same, tested).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from functools import cache
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..comms.ros2_views import (
    LINE_STRIP,
    RING_COLOUR,
    RING_NS,
    RING_WIDTH,
    SPHERE,
    VEHICLE_DIAMETER,
    VEHICLE_NS,
    WORLD_FRAME,
    formation_drawn,
    mode_colours,
    ring_points,
)
from ..sim.result import Result
from .cdr_layout import CDR_LE, Field, Number, StructLayout, Text, pack_format

BALL_ALPHA = 0.15  # the 3D formation's sphere: RING_COLOUR, see-through
LIFETIME_PERIODS = 3
IDENTITY = (0.0, 0.0, 0.0, 1.0)

_EMPTY = ("I", "1s")  # an empty string: length 1, the NUL
# visualization_msgs/Marker, field by field (header, ns, id, type, action, pose, scale,
# colour, lifetime, frame_locked); then the points: a count and their coordinates; then the rest
_HEAD = ("i", "I", "I", f"{len(WORLD_FRAME) + 1}s", "I", "{ns}s", "i", "i", "i", *"ddddddd",
         *"ddd", *"ffff", "i", "I", "B")
_TAIL = ("I", *_EMPTY, "i", "I", *_EMPTY, *_EMPTY, "I", "I", *_EMPTY, *_EMPTY, *_EMPTY, "I",
         "B")  # colors, texture_resource, texture, uv_coordinates, text, mesh_resource,
#            mesh_file, mesh_use_embedded_materials
_TAIL_VALUES = (0, 1, b"", 0, 0, 1, b"", 1, b"", 0, 0, 1, b"", 1, b"", 1, b"", 0, 0)


def _n(name: str, dtype: str, shape: tuple[int, ...] = ()) -> Number:
    return Number(name, dtype, shape)


# a vehicle's sphere, every field of visualization_msgs/Marker in order (empty sequences: their
# counts, zero), right after the MarkerArray's count (4 bytes past the CDR origin)
SPHERE_FIELDS: list[Field] = [
    _n("sec", "<i4"), _n("nanosec", "<u4"), Text("frame_id", WORLD_FRAME), Text("ns", VEHICLE_NS),
    _n("id", "<i4"), _n("type", "<i4"), _n("action", "<i4"), _n("position", "<f8", (3,)),
    _n("orientation", "<f8", (4,)), _n("scale", "<f8", (3,)), _n("color", "<f4", (4,)),
    _n("life_sec", "<i4"), _n("life_nanosec", "<u4"), _n("frame_locked", "u1"),
    _n("points", "<u4"), _n("colors", "<u4"), Text("texture_resource", ""),
    _n("tex_sec", "<i4"), _n("tex_nanosec", "<u4"), Text("tex_frame", ""),
    Text("tex_format", ""), _n("tex_data", "<u4"), _n("uv", "<u4"), Text("text", ""),
    Text("mesh_resource", ""), Text("mesh_filename", ""), _n("mesh_data", "<u4"),
    _n("embedded", "u1"),
]
SPHERES = StructLayout(SPHERE_FIELDS, 4)  # 232 bytes: each sphere 8-aligned as the first


@cache
def marker_format(ns_bytes: int, points: int, start: int) -> tuple[struct.Struct, int]:
    """A Marker with an ``ns`` of ``ns_bytes`` (its NUL included) and ``points`` points, at
    offset ``start`` from the CDR origin: its struct and the offset after it."""
    head = tuple(c.format(ns=ns_bytes) for c in _HEAD)
    fmt, end = pack_format((*head, "I", *("ddd" * points), *_TAIL), start)
    return struct.Struct(fmt), end


class Look(NamedTuple):
    """What a marker looks like: its type, position [m], scale [m] and colour (RGBA)."""

    kind: int
    position: Sequence[float]
    scale: Sequence[float]
    colour: Sequence[float]


class MarkerMaker:
    """The MarkerArray of each sample of ``res``, CDR-encoded."""

    def __init__(self, res: Result, every: int, record_rate: float) -> None:
        """Markers at every ``every``-th record of ``res`` (recorded at ``record_rate`` [Hz])."""
        self.res = res
        self.every = every
        life = LIFETIME_PERIODS * every / record_rate
        self.lifetime = (int(life), round((life % 1.0) * 1e9))
        f = res.scenario.formation
        self.shape = formation_drawn(f.law, f.plane)
        self.ring = ring_points((0.0, 0.0, 0.0), f.radius)  # moved onto the leader each time

    def encode(self, samples: Sequence[int], times_ns: Sequence[int]) -> list[bytes]:
        """The CDR bytes of each sample's MarkerArray, stamped with its time [ns]: the spheres
        of every sample filled as one array, then cut per message."""
        rows = np.asarray(samples, np.int64)
        alive = np.isfinite(self.res.states[rows, :, 0])
        # the spheres' bytes, padding included (selecting the structs themselves would copy
        # their fields only and leave the padding between them undefined)
        spheres = self._spheres(rows, np.asarray(times_ns, np.uint64).reshape(-1, 1)).view(
            np.uint8).reshape(*alive.shape, SPHERES.dtype.itemsize)
        out = []
        for j, t in enumerate(times_ns):
            ids = np.flatnonzero(alive[j])
            formation = self.shape != "none" and bool(alive[j, 0])
            mine = (spheres[j] if len(ids) == alive.shape[1] else spheres[j, ids]).tobytes()
            if not formation and len(ids):  # the last marker: no padding after it
                mine = mine[:len(mine) - SPHERES.dtype.itemsize + SPHERES.end - 4]
            parts = [CDR_LE, struct.pack("<I", len(ids) + formation), mine]
            if formation:
                at = 4 + len(ids) * SPHERES.dtype.itemsize
                stamp = (int(t) // 10**9, int(t) % 10**9)
                leader = self.res.states[rows[j], 0, 0:3].tolist()
                parts.append(self._formation(stamp, leader, at))
            out.append(b"".join(parts))
        return out

    def _spheres(self, rows: NDArray[np.int64], t: NDArray[np.uint64]) -> np.ndarray:
        """(samples, vehicles) spheres of every vehicle at the samples ``rows``, stamped ``t``
        (samples, 1) [ns]."""
        n = self.res.states.shape[1]
        m = SPHERES.items(len(rows) * n).reshape(len(rows), n)
        m["sec"], m["nanosec"] = t // 10**9, t % 10**9
        m["id"], m["type"] = np.arange(n), SPHERE
        m["position"] = self.res.states[rows, :, 0:3]
        m["orientation"] = IDENTITY  # a sphere: as the bridge's, no attitude
        m["scale"] = VEHICLE_DIAMETER
        m["color"] = mode_colours(self.res.modes[rows])
        m["life_sec"], m["life_nanosec"] = self.lifetime
        return m

    def _marker(self, stamp: tuple[int, int], look: Look, points: Sequence[float],
                at: int) -> bytes:
        """The formation's Marker (namespace ``ring``, id 0, unrotated) at offset ``at``."""
        ns = RING_NS.encode()
        fmt, _ = marker_format(len(ns) + 1, len(points) // 3, at)
        frame = WORLD_FRAME.encode()
        return fmt.pack(*stamp, len(frame) + 1, frame, len(ns) + 1, ns, 0, look.kind, 0,
                        *look.position, *IDENTITY, *look.scale, *look.colour, *self.lifetime, 0,
                        len(points) // 3, *points, *_TAIL_VALUES)

    def _formation(self, stamp: tuple[int, int], leader: Sequence[float], at: int) -> bytes:
        f = self.res.scenario.formation
        if self.shape == "ring":
            centre = (leader[0], leader[1], leader[2] + f.altitude_offset)
            points = (self.ring + centre).ravel().tolist()
            look = Look(LINE_STRIP, (0.0, 0.0, 0.0), (RING_WIDTH, 0.0, 0.0), RING_COLOUR)
            return self._marker(stamp, look, points, at)
        d = (2.0 * f.radius,) * 3
        return self._marker(stamp, Look(SPHERE, leader, d, (*RING_COLOUR[:3], BALL_ALPHA)), (),
                            at)
