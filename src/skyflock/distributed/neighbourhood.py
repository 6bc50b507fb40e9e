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
from ..comms.cvehicle import Take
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
        self._newest: dict[int, int] = {}  # vehicle -> newest seq given since the move

    def partitions(self) -> tuple[str, list[str]]:
        """(the partition it writes to, those it reads) now."""
        if self.home is None:
            return LEADER_PARTITION, []
        return partition(self.home), around(self.home)

    def follow(self, ep: VehicleEndpoint, position: Any) -> None:
        """Before a write: move the writer if the vehicle, at ``position``, left its home."""
        if self.home is None:
            return
        new = home(position, self.size, self.axes, self.home)
        if new != self.home:
            self.home = new
            self.moves += 1
            ep.write_to(partition(new), self.vid)
            self._reader_behind = True

    def busy(self) -> bool:
        """A move is under way: the old reader is still read, or repeats still dropped."""
        return (self._reader_behind or self._old is not None
                or time.monotonic() <= self._old_until + GRACE)

    def take(self, ep: VehicleEndpoint) -> Take:
        """This tick's samples (``VehicleEndpoint.take``); the reader follows the home.

        A new reader only receives once the writers' processes have discovered it (0.1 s
        and more on a busy machine), so for GRACE the old reader is read beside it; a sample
        that reached both is given once (while both and for GRACE after: a repeat of a
        vehicle's sample is dropped, not counted as its sequence going backwards)."""
        now = time.monotonic()
        if self._reader_behind:
            old = ep.read_from(around(self.home))  # type: ignore[arg-type]  # a follower
            if self._old is not None:  # moved again within GRACE: the oldest one goes
                ep.retire(self._old)
            self._old, self._old_until = old, now + GRACE
            self._reader_behind = False
        batch = ep.take()
        if self._old is not None:
            batch = _joined(ep.take(self._old), batch)
            if now > self._old_until:
                ep.retire(self._old)
                self._old = None
        elif now > self._old_until + GRACE:
            self._newest = {}
            return batch
        return self._once(batch)

    def _once(self, batch: Take) -> Take:
        """``batch`` without the samples of a vehicle no newer than one already given."""
        rows, newest = batch.rows, self._newest
        keep = []
        for vid, seq in zip(rows["vehicle_id"].tolist(), rows["seq"].tolist(), strict=True):
            keep.append(seq > newest.get(vid, -1))
            newest[vid] = max(seq, newest.get(vid, seq))
        if all(keep):
            return batch
        self.repeats += len(keep) - sum(keep)
        kept = np.array(keep, bool)
        return Take(rows[kept], batch.writers[kept], batch.notices)


def _joined(first: Take, then: Take) -> Take:
    """Two takes as one, ``first``'s samples first."""
    return Take(*(np.concatenate((a, b)) for a, b in zip(first, then, strict=True)))
