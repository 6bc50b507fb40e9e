"""Neighbour search for the compiled outer loop (Numba): a spatial hash grid.

The repulsion of eq. (50) acts only between followers closer than L, and the
run's minimum separation needs only the closest pair, so neither needs all
N^2 pairs. Points are binned into cubic cells of side h (squares on the
horizontal plane); every pair closer than h lies in the same or an adjacent
cell, so a query visits 9 (plane) or 27 (3D) cells. Cells live in a hash
table of 2^k >= 2 M buckets (a vehicle spread of kilometres costs no memory)
chained through ``nxt``; a bucket shared by two cells is harmless because
every candidate's own cell is compared before its distance is.

Building is O(M), a query O(1) per point while cells hold O(1) points: true
for the repulsion (followers repel each other to at least L apart) and for
the minimum distance, whose cell side starts at 1.25x the last tick's
minimum and doubles until the closest pair is inside (exact: when the best
pair found is closer than h, no pair closer than it can have been missed).
Below ``DENSE_LIMIT`` points the O(M^2) loops are cheaper and are used
instead. The force of a pair is the formation law's
(``formation.potentials.repulsion_coefficient``); the tests check the sums against an
independent NumPy reference (SciPy k-d tree). The separation filter
(``formation.safety``) takes each follower's nearest neighbours within its range from the
same grid, built with cells of that range (:func:`near`), or from what each receiver knows
(:func:`near_per_receiver`).
"""

from __future__ import annotations

import math

import numpy as np

from ..formation.potentials import repulsion_coefficient
from ..jit import njit

DENSE_LIMIT = 32  # up to this many points: all pairs


def table_size(m: int) -> int:
    """Buckets for m points: the power of two >= 2 m (at least 16)."""
    size = 16
    while size < 2 * m:
        size *= 2
    return size


@njit(cache=True)
def _bucket(c0, c1, c2, mask):
    return ((c0 * 73856093) ^ (c1 * 19349663) ^ (c2 * 83492791)) & mask


@njit(cache=True)
def build_grid(pos, kdim, h, cells, heads, nxt):
    """Bin rows of ``pos`` (M, 3) by their first ``kdim`` coordinates into cells of side h."""
    heads[:] = -1
    mask = heads.shape[0] - 1
    for i in range(pos.shape[0]):
        for a in range(3):
            cells[i, a] = math.floor(pos[i, a] / h) if a < kdim else 0
        b = _bucket(cells[i, 0], cells[i, 1], cells[i, 2], mask)
        nxt[i] = heads[b]
        heads[b] = i


@njit(cache=True)
def _pair_force(pos, i, j, kdim, spacing, gain, out):
    d2 = 0.0
    for a in range(kdim):
        e = pos[i, a] - pos[j, a]
        d2 += e * e
    coef = repulsion_coefficient(math.sqrt(d2), spacing, gain)
    if coef != 0.0:
        for a in range(kdim):
            out[i, a] += (pos[i, a] - pos[j, a]) * coef


@njit(cache=True)
def repulsion(pos, kdim, spacing, gain, out, cells, heads, nxt):
    """out[i, :kdim] = sum_{j != i, d_ij < L} K_a (L - d_ij)/d_ij (p_i - p_j); out zeroed first."""
    m = pos.shape[0]
    out[:, :] = 0.0
    if m <= DENSE_LIMIT:
        for i in range(m):
            for j in range(m):
                if j != i:
                    _pair_force(pos, i, j, kdim, spacing, gain, out)
        return
    build_grid(pos, kdim, spacing, cells, heads, nxt)
    _scan(pos, kdim, cells, heads, nxt, True, spacing, gain, out)


# long: a compiled kernel takes its arrays one by one (an array read out of a tuple in a loop
# is reference-counted at every use: ten times slower, measured)
@njit(cache=True)
def _scan(pos, kdim, cells, heads, nxt, forces, spacing, gain, out):
    """Visit every pair in the same or adjacent cells of the built grid: add its repulsion to
    ``out`` (``forces``) or return the smallest 3D distance among them."""
    mask = heads.shape[0] - 1
    r2 = 1 if kdim == 3 else 0
    best = math.inf
    for i in range(pos.shape[0]):
        for d0 in range(-1, 2):
            for d1 in range(-1, 2):
                for d2 in range(-r2, r2 + 1):
                    c0, c1, c2 = cells[i, 0] + d0, cells[i, 1] + d1, cells[i, 2] + d2
                    j = heads[_bucket(c0, c1, c2, mask)]
                    while j >= 0:
                        if j != i and cells[j, 0] == c0 and cells[j, 1] == c1 and cells[j, 2] == c2:
                            if forces:
                                _pair_force(pos, i, j, kdim, spacing, gain, out)
                            elif j > i:
                                best = min(best, _dist3(pos, i, j))
                        j = nxt[j]
    return best


@njit(cache=True)
def repulsion_per_receiver(pos, peers, spacing, gain, kdim, out):
    """As :func:`repulsion` with what each receiver knows: peers (M, P, 3), NaN = unknown.

    When P == M the diagonal (the receiver itself) is skipped.
    """
    m, p = peers.shape[0], peers.shape[1]
    out[:, :] = 0.0
    for i in range(m):
        for j in range(p):
            if p == m and j == i:
                continue
            d2 = 0.0
            for a in range(kdim):
                e = pos[i, a] - peers[i, j, a]
                d2 += e * e
            coef = repulsion_coefficient(math.sqrt(d2), spacing, gain)
            if coef != 0.0:
                for a in range(kdim):
                    out[i, a] += (pos[i, a] - peers[i, j, a]) * coef


@njit(cache=True)
def _dist3(pos, i, j):
    d2 = 0.0
    for a in range(3):
        e = pos[i, a] - pos[j, a]
        d2 += e * e
    return math.sqrt(d2)


@njit(cache=True)
def min_distance(pos, kdim, h0, cells, heads, nxt):
    """Smallest 3D distance between two rows of ``pos`` (M, 3); inf for M < 2.

    The grid bins the first ``kdim`` coordinates (a 3D distance is at least
    the planar one, so planar cells still hold every pair closer than h).
    """
    m = pos.shape[0]
    best = math.inf
    if m < 2:
        return best
    if m <= DENSE_LIMIT:
        for i in range(m):
            for j in range(i + 1, m):
                best = min(best, _dist3(pos, i, j))
        return best
    h = h0
    while True:
        build_grid(pos, kdim, h, cells, heads, nxt)
        best = _scan(pos, kdim, cells, heads, nxt, False, 0.0, 0.0, pos)
        if best < h:
            return best
        h *= 2.0


class Grid:
    """Preallocated buffers of the hash grid for up to ``m`` points."""

    def __init__(self, m: int) -> None:
        self.cells = np.zeros((max(m, 1), 3), dtype=np.int64)
        self.heads = np.full(table_size(m), -1, dtype=np.int64)
        self.nxt = np.full(max(m, 1), -1, dtype=np.int64)


@njit(cache=True)
def _keep_nearest(out, count, i, src, j, d2):
    """Row j of ``src`` (M, 6: position, velocity) among row i's nearest in ``out`` (M, K, 7):
    appended while there is room, else in place of the farthest if it is closer."""
    k, cap = count[i], out.shape[1]
    if k < cap:
        slot = k
        count[i] = k + 1
    else:
        slot = 0
        for s in range(1, cap):
            if out[i, s, 6] > out[i, slot, 6]:
                slot = s
        if out[i, slot, 6] <= d2:
            return
    for a in range(6):
        out[i, slot, a] = src[j, a]
    out[i, slot, 6] = d2


@njit(cache=True)
def _d2(pos, i, j, kdim):
    d2 = 0.0
    for a in range(kdim):
        e = pos[i, a] - pos[j, a]
        d2 += e * e
    return d2


# long: a compiled kernel takes its arrays one by one (see _scan)
@njit(cache=True)
def near(src, kdim, reach, cells, heads, nxt, out, count):
    """For each row i of ``src`` (M, 6: position [m], velocity [m/s]), the other rows closer
    than ``reach`` in the first ``kdim`` coordinates, the nearest ``out.shape[1]`` of them,
    into ``out[i, :count[i]]`` (position, velocity, squared distance): the grid with cells of
    side ``reach`` (all pairs below DENSE_LIMIT)."""
    m = src.shape[0]
    r2 = reach * reach
    count[:] = 0
    if m <= DENSE_LIMIT:
        for i in range(m):
            for j in range(m):
                if j != i:
                    d2 = _d2(src, i, j, kdim)
                    if d2 < r2:
                        _keep_nearest(out, count, i, src, j, d2)
        return
    build_grid(src, kdim, reach, cells, heads, nxt)
    mask = heads.shape[0] - 1
    z = 1 if kdim == 3 else 0
    for i in range(m):
        for d0 in range(-1, 2):
            for d1 in range(-1, 2):
                for d2_ in range(-z, z + 1):
                    c0, c1, c2 = cells[i, 0] + d0, cells[i, 1] + d1, cells[i, 2] + d2_
                    j = heads[_bucket(c0, c1, c2, mask)]
                    while j >= 0:
                        if j != i and cells[j, 0] == c0 and cells[j, 1] == c1 and cells[j, 2] == c2:
                            d2 = _d2(src, i, j, kdim)
                            if d2 < r2:
                                _keep_nearest(out, count, i, src, j, d2)
                        j = nxt[j]


@njit(cache=True)
def near_per_receiver(pos, peers, kdim, reach, out, count):
    """As :func:`near` with what each receiver knows: ``pos`` (M, 3) the receivers,
    ``peers`` (M, P, 6) position and velocity of each peer as receiver i knows it (NaN
    position: unknown, skipped). When P == M the diagonal (the receiver itself) is skipped."""
    m, p = peers.shape[0], peers.shape[1]
    r2 = reach * reach
    count[:] = 0
    for i in range(m):
        src = peers[i]
        for j in range(p):
            if p == m and j == i:
                continue
            d2 = 0.0
            for a in range(kdim):
                e = pos[i, a] - src[j, a]
                d2 += e * e
            if d2 < r2:  # False for NaN
                _keep_nearest(out, count, i, src, j, d2)
