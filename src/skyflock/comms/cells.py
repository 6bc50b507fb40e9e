"""Neighbourhoods by grid cell: which DDS partitions a vehicle writes to and reads from.

With ``dds.neighbourhood = "cells"`` a follower reads only the leader and the vehicles near
it, instead of every vehicle of the swarm. Space is cut into cubes (squares in a horizontal
formation) of side ``size``; a vehicle writes its state into the partition of its *home
cell* and reads the partitions of the 3^k cells around its own home (k = 2 or 3 axes), and
the leader's partition. Cyclone DDS sends a sample only to the readers whose partitions
match the writer's, so each follower's receive load is the vehicles of nine (or 27) cells,
not the whole swarm.

A vehicle's home moves only once the vehicle is more than ``HYSTERESIS`` of a cell outside
it, so one hovering on a cell's edge does not move its writer and reader at every tick.
With that margin, any two vehicles closer than ``reach`` have home cells at most one cell
apart whenever ``size >= reach / (1 - 2 HYSTERESIS)``: each reads the other (:func:`size_for`
gives that size).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..jit import njit

LEADER_PARTITION = "skyflock/leader"  # vehicle 0 writes here; every follower reads it
HYSTERESIS = 0.1  # [cells] how far outside its home cell a vehicle goes before it moves


def size_for(reach: float) -> float:
    """The cell side [m] for which every vehicle closer than ``reach`` [m] is read."""
    return reach / (1.0 - 2.0 * HYSTERESIS)


def cell_of(position: Sequence[float], size: float, axes: int) -> tuple[int, ...]:
    """The cell (integer coordinates) holding ``position`` [m] on its first ``axes`` axes."""
    return tuple(math.floor(position[a] / size) for a in range(axes))


def home(position: Sequence[float], size: float, axes: int,
         current: tuple[int, ...] | None) -> tuple[int, ...]:
    """The vehicle's home cell: ``current`` while the vehicle is within HYSTERESIS of a cell
    of it on every axis, else the cell it is in (``current`` None: the cell it is in). A
    position that is not finite (an estimate gone bad) moves nothing."""
    if not all(math.isfinite(position[a]) for a in range(axes)):
        return current if current is not None else (0,) * axes
    if current is not None and at_home(np.asarray(position, dtype=float),
                                       np.array(current, np.int64), size):
        return current
    return cell_of(position, size, axes)


@njit(cache=True)
def at_home(position, cell, size):
    """Whether ``position`` [m] is within HYSTERESIS of home ``cell`` on each of its axes
    (an agent's compiled loop asks at every tick; False: :func:`home` moves it)."""
    margin = HYSTERESIS * size
    for a in range(cell.shape[0]):
        if not cell[a] * size - margin <= position[a] < (cell[a] + 1) * size + margin:
            return False
    return True


def partition(cell: tuple[int, ...]) -> str:
    """The partition a vehicle whose home is ``cell`` writes to."""
    return "skyflock/cell/" + "/".join(str(c) for c in cell)


def around(cell: tuple[int, ...]) -> list[str]:
    """The partitions a follower whose home is ``cell`` reads: the leader's, and its home's
    and every cell next to it (3^k)."""
    names = [LEADER_PARTITION]
    cells: list[tuple[int, ...]] = [()]
    for c in cell:
        cells = [(*prefix, c + d) for prefix in cells for d in (-1, 0, 1)]
    return names + [partition(x) for x in cells]
