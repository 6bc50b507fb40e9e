"""Reject bad samples before any controller sees them, and count why.

A sample is rejected when it has a NaN or infinite field, a position beyond
``position_bound``, a speed beyond ``speed_bound``, a stamp further in the
future than ``future_tolerance``, a role that is not leader/follower or a mode
out of range, claims the leader role from a vehicle id that is not a
configured leader, comes from an id outside the swarm, is an impostor, or has
a sequence number that does not move forward for its writer (a repeat or a
step back).

Impostors: a vehicle id belongs to the first DDS writer heard using it; a
sample under that id from another writer is rejected while the owner has
been heard within ``rebind_after`` seconds (after that the id may move to a
new writer: a vehicle that restarted). A sample carrying the receiver's own
id is always an impostor (its own writer is ignored at the DDS level).
When the receiver knows the legitimate writers beforehand (the in-process
transport creates them), ids are pinned to them for good. Otherwise the
first writer wins, so a hostile program that speaks first under a free id
owns it: telling writers apart by their DDS handle stops a careless or
hostile program on the network, stopping a determined one needs DDS
Security's authentication.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..jit import entry
from .batch_kernels import CHECKS, NO_WRITER, receive_rows, validate_rows
from .codec import Columns, columns
from .links import LinkTable
from .messages import VehicleState

REASONS = (
    "non_finite", "position_out_of_bounds", "speed_out_of_bounds", "stamp_in_future",
    "bad_role_or_mode", "unknown_vehicle", "false_leader", "impostor", "sequence_backwards",
)
MODES = range(0, 4)


@dataclass(frozen=True)
class ValidationLimits:
    position_bound: float = 1e4  # [m] |position| component limit
    speed_bound: float = 100.0  # [m/s]
    future_tolerance: float = 0.5  # [s] how far ahead of the receiver's clock a stamp may be
    rebind_after: float = 1.0  # [s] silence after which a vehicle id may change writer


_MASK = 0xFFFF_FFFF_FFFF_FFFF  # publication handles are unsigned 64-bit


@dataclass
class SampleValidator:
    """Per receiver: remembers each vehicle's writer and last sequence number.

    The memory is one array entry per vehicle id (the swarm is known), so a whole take is
    checked by one compiled loop (:meth:`check_batch`) and sample by sample
    (:meth:`check`) against the same state.
    """

    vehicles: int  # ids 0 .. vehicles-1 are the swarm
    own_id: int | None = None  # the receiver's id
    leaders: frozenset[int] = frozenset({0})
    limits: ValidationLimits = field(default_factory=ValidationLimits)
    rejected: Counter = field(default_factory=Counter)

    def __post_init__(self) -> None:
        n = max(self.vehicles, 0)
        self._last = np.full(n, -1, np.int64)  # last accepted sequence number, -1: none
        self._owner = np.zeros(n, np.uint64)  # the writer an id belongs to (NO_WRITER: none)
        self._heard = np.zeros(n)  # when its owner was last heard
        self._pinned = np.zeros(n, np.uint64)  # the only writer ever accepted (NO_WRITER: any)
        self._leader = np.array([v in self.leaders for v in range(n)], bool)
        self._kernel: Any = None  # validate_rows for these arrays' types
        self._take_kernel: Any = None  # receive_rows for these arrays' types

    @property
    def last_seq(self) -> dict[int, int]:
        return {v: int(q) for v, q in enumerate(self._last.tolist()) if q >= 0}

    @property
    def owner(self) -> dict[int, tuple[int, float]]:
        """id -> (writer, last heard)."""
        return {v: (int(w), float(self._heard[v])) for v, w in enumerate(self._owner.tolist())
                if w != NO_WRITER}

    def pin(self, vid: int, writer: int) -> None:
        """Accept ``vid`` only from ``writer`` (a DDS publication handle), for good."""
        self._pinned[vid] = writer & _MASK

    def check(self, s: VehicleState, now: float, writer: int | None = None) -> str | None:
        """None if the sample is acceptable, else the reason (also counted).

        ``writer`` is the DDS publication handle the sample came from, if known.
        """
        vid = s.vehicle_id
        reason = self._reason(s, now)
        w = NO_WRITER if writer is None else writer & _MASK
        if reason is None and w != NO_WRITER:
            reason = self._ownership(vid, w, now)
        if reason is None:
            self._last[vid] = s.seq
            if w != NO_WRITER:
                self._owner[vid], self._heard[vid] = w, now
        else:
            self.rejected[reason] += 1
        return reason

    def check_batch(self, rows: np.ndarray, now: float,
                    writers: list[int] | np.ndarray | None = None,
                    cols: Columns | None = None) -> np.ndarray:
        """:meth:`check` of every row of a ``codec.VEHICLE_DTYPE`` or
        ``cvehicle.VEHICLE_C_DTYPE`` array, in arrival order: True where accepted (reasons
        counted in ``rejected``); one compiled loop (``batch_kernels.validate_rows``), tested
        equal to :meth:`check` sample by sample. ``cols``: the rows' ``codec.columns``, when
        the caller has them already; ``writers``: their publication handles."""
        n = len(rows)
        codes = np.zeros(n, np.int64)
        if n == 0:
            return codes == 0
        c = cols if cols is not None else columns(rows)
        args = (c.stamp, c.values, c.vehicle_id, c.seq, c.role, c.mode, _handles(writers, n),
                *self._kernel_state(now), codes)
        if self._kernel is None:  # the same types at every take: Numba's dispatch once
            self._kernel = entry(validate_rows, *args)
        self._kernel(*args)
        self._count(codes)
        return codes == 0

    # long: the take, and where its accepted states go (the link table, the known states)
    def check_and_keep(self, rows: np.ndarray, writers: np.ndarray, now: float,
                       links: LinkTable, keep_from: float, known: np.ndarray,
                       known_stamp: np.ndarray) -> np.ndarray:
        """:meth:`check_batch` of a take of ``cvehicle.VEHICLE_C_DTYPE`` rows from the
        publication handles ``writers`` (uint64), then ``links.record_and_keep`` of the
        accepted ones, in one compiled call (``batch_kernels.receive_rows``). Returns the
        codes of ``batch_kernels.CHECKS`` (0: accepted). The same arrays at every call."""
        args = (rows, writers, *self._kernel_state(now), float(keep_from),
                *links.kernel_state(), known, known_stamp)
        if self._take_kernel is None:
            self._take_kernel = entry(receive_rows, *args)
        codes = self._take_kernel(*args)
        self._count(codes)
        return codes

    def _kernel_state(self, now: float) -> tuple:
        """validate_rows' arguments from ``now`` to ``pinned``: the limits and the state."""
        lim = self.limits
        return (float(now), int(self.vehicles), self.own_id if self.own_id is not None else -1,
                self._leader, float(lim.position_bound), float(lim.speed_bound),
                float(lim.future_tolerance), MODES.stop, float(lim.rebind_after), self._last,
                self._owner, self._heard, self._pinned)

    def _count(self, codes: np.ndarray) -> None:
        if codes.any():
            for c in codes[codes > 0].tolist():
                self.rejected[CHECKS[c - 1]] += 1

    def _ownership(self, vid: int, writer: int, now: float) -> str | None:
        if self._pinned[vid] != NO_WRITER:
            return None if int(self._pinned[vid]) == writer else "impostor"
        held = int(self._owner[vid])
        if held in (NO_WRITER, writer):
            return None
        if now - self._heard[vid] <= self.limits.rebind_after:
            return "impostor"
        self._last[vid] = -1  # a new writer starts its own sequence
        return None

    def _reason(self, s: VehicleState, now: float) -> str | None:
        values = (s.stamp, *s.position, *s.velocity, *s.acceleration, *s.attitude, *s.rates)
        if not all(math.isfinite(v) for v in values):
            return "non_finite"
        if not 0 <= s.vehicle_id < self.vehicles:
            return "unknown_vehicle"
        if s.vehicle_id == self.own_id:
            return "impostor"
        if s.role not in (0, 1) or s.mode not in MODES:
            return "bad_role_or_mode"
        if s.role == 0 and s.vehicle_id not in self.leaders:
            return "false_leader"
        if any(abs(p) > self.limits.position_bound for p in s.position):
            return "position_out_of_bounds"
        if math.sqrt(sum(v * v for v in s.velocity)) > self.limits.speed_bound:
            return "speed_out_of_bounds"
        if s.stamp > now + self.limits.future_tolerance:
            return "stamp_in_future"
        return self._sequence(s.vehicle_id, s.seq, now)

    def _sequence(self, vid: int, seq: int, now: float) -> str | None:
        last = int(self._last[vid])
        held = self._owner[vid] != NO_WRITER
        if last >= 0 and seq <= last and (
                not held or now - self._heard[vid] <= self.limits.rebind_after):
            return "sequence_backwards"
        return None


def _handles(writers: list[int] | np.ndarray | None, n: int) -> np.ndarray:
    """Publication handles as validate_rows takes them (uint64; NO_WRITER: not known)."""
    if writers is None:
        return np.zeros(n, np.uint64)
    if isinstance(writers, np.ndarray):  # the C path's handles: uint64 already
        return np.ascontiguousarray(writers, np.uint64)
    return np.array([x & _MASK for x in writers], np.uint64)
