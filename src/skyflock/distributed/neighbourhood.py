"""One agent's neighbourhood by cell (``dds.neighbourhood = "cells"``, ``comms.cells``).

The leader writes into the leader's partition and reads nothing. A follower writes into its
home cell's partition and reads the leader's and the cells around its home; when its home
moves, its writer moves at once (the instance is unregistered from the cell it leaves, so
the readers there stop waiting for it) and its reader at its next take (the old reader is
emptied, then deleted).
"""

from __future__ import annotations

from typing import Any

from ..comms.cells import LEADER_PARTITION, around, home, partition, size_for
from ..comms.codec import take_vehicle_batch
from ..scenarios.model import Scenario
from .endpoint import VehicleEndpoint

TAKE = 4096  # samples taken at most per tick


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
        self._reader_behind = False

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

    def take(self, ep: VehicleEndpoint) -> Any:
        """This tick's samples (``codec.take_vehicle_batch``); the reader follows the home."""
        reader = ep.reader
        if not self._reader_behind:
            return take_vehicle_batch(reader, TAKE)
        ep.read_from(around(self.home))  # type: ignore[arg-type]  # a follower's home
        self._reader_behind = False
        batch = take_vehicle_batch(reader, TAKE)
        if reader is not None:
            ep.retire(reader)
        return batch
