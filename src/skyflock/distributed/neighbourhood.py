"""One agent's neighbourhood by cell (``dds.neighbourhood = "cells"``, ``comms.cells``).

The leader writes into the leader's partition and reads nothing. A follower writes into its
home cell's partition and reads the leader's and the cells around its home; when its home
moves, its writer moves at once (the instance is unregistered from the cell it leaves) and
its reader at its next take (the old reader is read beside the new one for GRACE, then
deleted).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ..comms.cells import LEADER_PARTITION, around, home, partition, size_for
from ..comms.cvehicle import CVehicleReader, Take
from ..jit import njit
from ..scenarios.model import Scenario
from .endpoint import VehicleEndpoint

# [s] after a move, how long the old reader is still read beside the new one (the writers'
# processes discover the new reader in about 0.1 s, measured, more on a busy machine)
GRACE = 0.5


def reach(s: Scenario) -> float:
    """[m] the distance within which a follower's laws act on another vehicle: the
    repulsion's L, and the separation filter's range when it is on."""
    f = s.formation
    return max(f.spacing, f.safety_range if f.safety != "none" else 0.0)


class Neighbourhood:
    """Where vehicle ``vid`` of ``s``, now at ``position`` [m], writes and reads."""

    def __init__(self, s: Scenario, vid: int, position: Any) -> None:
        self.size = size_for(reach(s))  # [m] the side of a cell
        self.axes = 2 if s.formation.plane == "horizontal" else 3
        self.vid = vid
        self.home = None if vid == 0 else home(position, self.size, self.axes, None)
        self.moves = 0  # times the home moved
        self.repeats = 0  # samples both the old and the new reader of a move received
        self._reader_behind = False
        self._old: Any = None  # the reader of the last home, read for GRACE after a move
        self._old_until = -math.inf  # [s] time.monotonic() at which it goes
        self.newest = np.full(s.vehicles, -1, np.int64)  # newest seq given since the move

    def partitions(self) -> tuple[str, list[str]]:
        """(the partition it writes to, those it reads) now."""
        if self.home is None:
            return LEADER_PARTITION, []
        return partition(self.home), around(self.home)

    def home_at(self, position: Any) -> tuple[int, ...] | None:
        """The home cell at ``position`` (:func:`comms.cells.home`; the leader's: None)."""
        return None if self.home is None else home(position, self.size, self.axes, self.home)

    def follow(self, ep: VehicleEndpoint, position: Any, unregister: bool = True) -> Any:
        """Before a write: move the writer if the vehicle, at ``position``, left its home.
        ``unregister=False``: the writer it leaves is returned instead of unregistering the
        vehicle's instance from it (the caller does, once it writes no more with it)."""
        new = self.home_at(position)
        if new is None or new == self.home:
            return None
        self.home = new
        self.moves += 1
        left = ep.writer
        ep.write_to(partition(new), self.vid if unregister else None)
        self._reader_behind = True
        return None if unregister else left

    def take(self, ep: VehicleEndpoint) -> Take:
        """This tick's samples (``VehicleEndpoint.take``); the reader follows the home.

        A new reader only receives once the writers' processes have discovered it (0.1 s
        and more on a busy machine), so for GRACE the old reader is read beside it; a sample
        that reached both is given once (while both and for GRACE after: a repeat of a
        vehicle's sample is dropped, not counted as its sequence going backwards)."""
        now = time.monotonic()
        oldest = self.move_reader(ep)
        if oldest is not None:  # moved again within GRACE: the oldest one goes
            ep.retire(oldest)
        batch = ep.take()
        if self._old is not None:
            batch = _joined(ep.take(self._old), batch)
            if now > self._old_until:
                self.retire(ep)
        elif now > self._old_until + GRACE:
            self.newest[:] = -1
            return batch
        return self._once(batch)

    def move_reader(self, ep: VehicleEndpoint) -> CVehicleReader | None:
        """After a move of the home: a reader of the new cells; the last one is read beside
        it for GRACE. Returns the one before, if any, for the caller to retire (``ep.retire``)
        once nothing takes from it."""
        if not self._reader_behind:
            return None
        oldest, self._old = self._old, ep.read_from(around(self.home))  # type: ignore[arg-type]
        self._old_until = time.monotonic() + GRACE
        self._reader_behind = False
        return oldest

    def retire(self, ep: VehicleEndpoint) -> None:
        """The last home's reader goes (GRACE is over)."""
        ep.retire(self._old)
        self._old = None

    def windows(self) -> tuple[int, float, float]:
        """(the last home's reader handle or -1, [s] time.monotonic() at which it goes,
        until which repeats are dropped): what an agent's compiled loop needs of a move."""
        old = self._old.handle if self._old is not None else -1
        return old, self._old_until, self._old_until + GRACE

    def _once(self, batch: Take) -> Take:
        """``batch`` without the samples of a vehicle no newer than one already given."""
        rows = batch.rows
        keep = fresh(rows["vehicle_id"].astype(np.int64), rows["seq"].astype(np.int64),
                     self.newest)
        if keep.all():
            return batch
        self.repeats += int(len(keep) - keep.sum())
        return Take(rows[keep], batch.writers[keep], batch.notices)


@njit(cache=True)
def fresh(vehicle, seq, newest):
    """Which samples (``vehicle``, ``seq``) are newer than any already given of their
    vehicle (``newest``, updated): a sample both the old and the new reader of a move
    received is given once."""
    keep = np.empty(vehicle.shape[0], np.bool_)
    for i in range(vehicle.shape[0]):
        v = vehicle[i]
        if not 0 <= v < newest.shape[0]:  # no vehicle of this swarm: the validator's to say
            keep[i] = True
            continue
        keep[i] = seq[i] > newest[v]
        newest[v] = max(newest[v], seq[i])
    return keep


def _joined(first: Take, then: Take) -> Take:
    """Two takes as one, ``first``'s samples first."""
    return Take(*(np.concatenate((a, b)) for a, b in zip(first, then, strict=True)))
