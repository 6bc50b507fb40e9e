"""comms.cells: two vehicles closer than the reach always read each other, wherever they go."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from strategies import fast

from skyflock.comms.cells import (
    HYSTERESIS,
    LEADER_PARTITION,
    around,
    cell_of,
    home,
    partition,
    size_for,
)

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing

_step = st.tuples(*[st.floats(-1.5, 1.5)] * 6)


@fast(300)
@given(st.sampled_from([2, 3]), st.floats(0.5, 5.0),
       st.tuples(*[st.floats(-20.0, 20.0)] * 6), st.lists(_step, min_size=1, max_size=60))
def test_vehicles_within_reach_read_each_other(axes, reach, start, steps) -> None:
    """Two vehicles walk at random (up to 1.5 m a step); whenever they are closer than the
    reach on the cell axes, each one's home partition is among those the other reads."""
    size = size_for(reach)
    a, b = list(start[:3]), list(start[3:])
    ha, hb = home(a, size, axes, None), home(b, size, axes, None)
    for step in steps:
        a = [x + d for x, d in zip(a, step[:3], strict=True)]
        b = [x + d for x, d in zip(b, step[3:], strict=True)]
        ha, hb = home(a, size, axes, ha), home(b, size, axes, hb)
        if math.dist(a[:axes], b[:axes]) < reach:
            assert partition(ha) in around(hb) and partition(hb) in around(ha)


def test_home_moves_only_past_the_margin() -> None:
    """A vehicle on a cell's edge keeps its home until it is HYSTERESIS of a cell past it."""
    size = 2.5
    h = home([0.1, 0.1, 5.0], size, 2, None)
    assert h == (0, 0) == cell_of([0.1, 0.1, 5.0], size, 2)
    inside = -0.99 * HYSTERESIS * size
    assert home([inside, 0.1, 5.0], size, 2, h) == (0, 0)  # in cell -1, within the margin
    assert home([-1.01 * HYSTERESIS * size, 0.1, 5.0], size, 2, h) == (-1, 0)
    assert home([size * (1 + 0.99 * HYSTERESIS), 0.1, 0.0], size, 2, h) == (0, 0)
    assert home([size * (1 + 1.01 * HYSTERESIS), 0.1, 0.0], size, 2, h) == (1, 0)
    assert home([math.nan, 50.0, 0.0], size, 2, h) == h  # a bad estimate moves nothing


def test_a_follower_reads_the_leader_and_the_cells_around_its_own() -> None:
    """Nine cells (a horizontal formation) or 27 (3D), its own included, and the leader."""
    names = around((3, -1))
    assert names[0] == LEADER_PARTITION and len(names) == 10 == len(set(names))
    assert {partition((x, y)) for x in (2, 3, 4) for y in (-2, -1, 0)} == set(names[1:])
    assert len(around((0, 0, 0))) == 28
    assert partition((3, -1)) == "skyflock/cell/3/-1"


@pytest.mark.parametrize("reach", [0.5, 2.0, 4.0])
def test_the_closest_two_vehicles_two_cells_apart_can_be_is_the_reach(reach) -> None:
    """The worst case of the margin: A as far right as its home keeps it, B (home two cells
    to the right) as far left; they are then just the reach apart, not closer."""
    size, eps = size_for(reach), 1e-9
    a_home = home([0.5 * size, 0.0], size, 1, None)
    b_home = home([2.5 * size, 0.0], size, 1, None)
    a, b = [(1 + HYSTERESIS) * size - eps], [(2 - HYSTERESIS) * size + eps]
    assert home(a, size, 1, a_home) == (0,) and home(b, size, 1, b_home) == (2,)
    assert partition((2,)) not in around((0,))
    assert b[0] - a[0] >= reach - 1e-6
    assert b[0] - a[0] < reach + 1e-6  # and no larger than needed: the cells are not too big


def test_a_sample_both_readers_of_a_move_received_is_given_once() -> None:
    """While the old and the new reader of a move are read together, a vehicle's sample
    that reached both comes out once, in order, and a newer one still comes out."""
    import numpy as np

    from skyflock.comms.cvehicle import VEHICLE_C_DTYPE, Take
    from skyflock.distributed.neighbourhood import Neighbourhood, _joined
    from skyflock.scenarios import load

    def batch(*samples: tuple[int, int]) -> Take:
        rows = np.zeros(len(samples), VEHICLE_C_DTYPE)
        rows["vehicle_id"], rows["seq"] = zip(*samples, strict=True)
        return Take(rows, np.array([100 + v for v, _ in samples], np.uint64),
                    np.zeros(0, np.uint32))

    n = Neighbourhood(load("paper-fig6"), 1, np.array([3.0, 0.0, 5.0]))
    got = n._once(_joined(batch((0, 85), (2, 40)), batch((0, 85), (0, 86), (2, 40))))
    assert list(zip(got.rows["vehicle_id"].tolist(), got.rows["seq"].tolist(),
                    strict=True)) == [(0, 85), (2, 40), (0, 86)]
    assert got.writers.tolist() == [100, 102, 100] and n.repeats == 2
    later = n._once(batch((0, 86), (0, 87)))
    assert later.rows["seq"].tolist() == [87] and n.repeats == 3
