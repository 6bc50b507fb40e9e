"""Geometric quantities of a swarm state, used live and after a run."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from ..formation.laws import formation_law
from ..formation.potentials import FormationParams, formation_gains, radius_error
from ..plugins import is_spec

Array = NDArray[np.float64]
DENSE_LIMIT = 64


def min_pairwise_distance(pos: Array) -> float:
    """Smallest distance between any two rows of (M, 3); inf for fewer than 2."""
    m = pos.shape[0]
    if m < 2:
        return math.inf
    if m <= DENSE_LIMIT:
        diff = pos[:, None, :] - pos[None, :, :]
        d = np.einsum("ijk,ijk->ij", diff, diff)
        np.fill_diagonal(d, np.inf)
        return float(np.sqrt(d.min()))
    dist, _ = cKDTree(pos).query(pos, k=2)  # (M, 2): each row's own point, then its nearest
    return float(np.asarray(dist)[:, 1].min())


def radius_errors(state: Array, prm: FormationParams,
                  table: tuple[tuple[str, Any], ...] = ()) -> Array:
    """Each follower's formation error (F,) [m] from the swarm's true states (N, 12): d_ci - r
    on the ring, the distance to its slot in the wedge (``formation.potentials.radius_error``),
    a user law's ``error`` (with its ``[formation_params]`` ``table``)."""
    x = np.ascontiguousarray(state, dtype=float)
    if is_spec(prm.law):
        law, g = formation_law(prm.law, dict(table), prm, len(x) - 1)
        return np.array([law.error(g, i, x[i], x[0]) for i in range(1, len(x))])
    g = formation_gains(prm)
    return np.array([radius_error(x[i], i, x[0], g) for i in range(1, len(x))])
