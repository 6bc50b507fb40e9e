"""3-vectors as tuples ``(x, y, z)``: the value type of the per-vehicle laws.

A law written over tuples is a pure function (nothing it is given changes) and compiles to
registers: no array is allocated, aliased or reference-counted in the hot loop. The helpers
are Numba ``njit`` functions that the compiler inlines.
"""

from __future__ import annotations

import math

from .jit import njit

Vec3 = tuple[float, float, float]
ZERO: Vec3 = (0.0, 0.0, 0.0)


@njit(cache=True, inline="always")
def vec(a):
    """The first three entries of an array (or tuple) as a Vec3."""
    return (a[0], a[1], a[2])


@njit(cache=True, inline="always")
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, inline="always")
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, inline="always")
def mul(a, b):
    """Elementwise product (a diagonal matrix times a vector)."""
    return (a[0] * b[0], a[1] * b[1], a[2] * b[2])


@njit(cache=True, inline="always")
def scale(k, a):
    return (k * a[0], k * a[1], k * a[2])


@njit(cache=True, inline="always")
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always")
def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(cache=True, inline="always")
def store(out, a):
    """Write a Vec3 into the first three entries of the array ``out``."""
    out[0] = a[0]
    out[1] = a[1]
    out[2] = a[2]


@njit(cache=True, inline="always")
def row(a, v, start=0):
    """``a[v, start:start + 3]`` of a 2-D array as a Vec3 (no array view is made)."""
    return (a[v, start], a[v, start + 1], a[v, start + 2])


@njit(cache=True, inline="always")
def store_row(a, v, t):
    """Write the Vec3 ``t`` into row v of the (N, 3) array ``a``."""
    a[v, 0] = t[0]
    a[v, 1] = t[1]
    a[v, 2] = t[2]
