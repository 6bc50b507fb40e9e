"""The NumPy oracle of ``skyflock.formation.potentials``: the same equations over whole-swarm
arrays. That module documents the model; the tests check the compiled laws against this."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from skyflock.formation.potentials import FormationParams

Array = NDArray[np.float64]

DENSE_LIMIT = 48  # below this many vehicles the dense pairwise sum is faster
COINCIDENT = 1e-9  # [m] closer than this, two points have no direction: no force


def center_force(pos: Array, center: Array, radius: float, gain: float) -> Array:
    """f_c = -K_c (d - r)/d (xi - xi_c), rows of (N, k). Zero where d < 1e-9 m."""
    diff = pos - center
    d = np.linalg.norm(diff, axis=1)
    apart = d > COINCIDENT
    coef = np.where(apart, -gain * (d - radius) / np.where(apart, d, 1.0), 0.0)
    return diff * coef[:, None]


def repulsive_force(pos: Array, spacing: float, gain: float, peers: Array | None = None) -> Array:
    """sum_{j != i} f_a,ij on each vehicle i, shape (N, k).

    ``pos`` are the vehicles' own positions; ``peers`` (same rows, same order)
    are the positions they are repelled from, as they know them (default: the
    same array). Row i of ``peers`` is vehicle i itself and is skipped.
    ``peers`` may also be per receiver, shape (N, N, k): row i is what vehicle
    i knows of every vehicle (NaN where it knows nothing; skipped); when it
    is square its diagonal (a vehicle itself) is skipped, otherwise the caller
    marks the receiver's own entry NaN (an agent that flies one vehicle).
    """
    peers = pos if peers is None else peers
    if peers.ndim == 3:
        return _repulsion_per_receiver(pos, peers, spacing, gain)
    n = pos.shape[0]
    if n < 2:
        return np.zeros_like(pos)
    if n <= DENSE_LIMIT:
        return _repulsion_dense(pos, peers, spacing, gain)
    return _repulsion_tree(pos, peers, spacing, gain)


def _coef(d: Array, spacing: float, gain: float) -> Array:
    close = (d < spacing) & (d > COINCIDENT)
    return np.where(close, gain * (spacing - d) / np.where(close, d, 1.0), 0.0)


def _repulsion_dense(pos: Array, peers: Array, spacing: float, gain: float) -> Array:
    diff = pos[:, None, :] - peers[None, :, :]
    d = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    np.fill_diagonal(d, np.inf)
    return np.einsum("ij,ijk->ik", _coef(d, spacing, gain), diff)


def _repulsion_per_receiver(pos: Array, peers: Array, spacing: float, gain: float) -> Array:
    diff = pos[:, None, :] - peers
    d = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    d = np.where(np.isfinite(d), d, np.inf)
    if d.shape[0] == d.shape[1]:
        np.fill_diagonal(d, np.inf)
    return np.einsum("ij,ijk->ik", _coef(d, spacing, gain), np.nan_to_num(diff))


def _repulsion_tree(pos: Array, peers: Array, spacing: float, gain: float) -> Array:
    out = np.zeros_like(pos)
    if peers is pos:
        pairs = cKDTree(pos).query_pairs(spacing, output_type="ndarray")
        if len(pairs) == 0:
            return out
        i, j = pairs[:, 0], pairs[:, 1]
        diff = pos[i] - pos[j]
        push = diff * _coef(np.linalg.norm(diff, axis=1), spacing, gain)[:, None]
        np.add.at(out, i, push)
        np.add.at(out, j, -push)
        return out
    m = cKDTree(pos).sparse_distance_matrix(cKDTree(peers), spacing, output_type="ndarray")
    m = m[m["i"] != m["j"]]
    if len(m) == 0:
        return out
    i, j = m["i"], m["j"]
    diff = pos[i] - peers[j]
    push = diff * _coef(np.linalg.norm(diff, axis=1), spacing, gain)[:, None]
    np.add.at(out, i, push)
    return out


def formation_potential(pos: Array, center: Array, prm: FormationParams) -> float:
    """Total potential sum_i V_c,i + sum_{i<j} V_a,ij (its negative gradient is the force)."""
    d_c = np.linalg.norm(pos - center, axis=1)
    v = 0.5 * prm.center_gain * float(np.sum((d_c - prm.radius) ** 2))
    diff = pos[:, None, :] - pos[None, :, :]
    d = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    iu = np.triu_indices(pos.shape[0], 1)
    dij = d[iu]
    close = np.where(dij < prm.spacing, (dij - prm.spacing) ** 2, 0.0)
    v += 0.5 * prm.repulsion_gain * float(np.sum(close))
    return v


def formation_acceleration(
    pos: Array, vel: Array, leader_pos: Array, leader_vel: Array, leader_acc: Array,
    peer_pos: Array, prm: FormationParams,
) -> Array:
    """u_i of eq. (27) for every follower, on the plane or in 3D, shape (N, 3).

    ``leader_*`` are per follower (N, 3): what each follower knows of the
    leader; ``peer_pos`` (N, 3) the followers' positions as they know them. In the
    horizontal plane the z component is returned as zero: the
    altitude is held by the position loop.
    """
    k = 2 if prm.plane == "horizontal" else 3
    u = np.zeros_like(pos)
    p, c = pos[:, :k], leader_pos[:, :k]
    u[:, :k] = center_force(p, c, prm.radius, prm.center_gain)
    u[:, :k] += repulsive_force(p, prm.spacing, prm.repulsion_gain, peer_pos[..., :k])
    if prm.damping_mode == "relative":
        u[:, :k] += -prm.damping * (vel[:, :k] - leader_vel[:, :k]) + leader_acc[:, :k]
    else:
        u[:, :k] += -prm.damping * vel[:, :k]
    return u
