"""Projection operator for adaptive laws (Hovakimyan & Cao, L1 Adaptive
Control Theory, SIAM 2010, Definition B.3), vectorised over rows.

With the convex function
    f(theta) = ((eps + 1) |theta|^2 - theta_max^2) / (eps theta_max^2)
the operator
    Proj(theta, y) = y - grad f grad f^T y f / |grad f|^2   if f > 0 and y^T grad f > 0
                   = y                                       otherwise
keeps a continuous-time estimate with theta_dot = Gamma Proj(theta, y) inside
the ball |theta| <= theta_max, and satisfies
    (theta - theta*)^T (Proj(theta, y) - y) <= 0
for every theta* with f(theta*) <= 0. That second property is what makes the
cross terms of eq. (16) non-positive.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def convex_bound(theta: Array, theta_max: float, eps: float) -> Array:
    """f(theta) per row: <= 0 inside radius theta_max/sqrt(1+eps), 1 on |theta| = theta_max."""
    sq = np.einsum("ij,ij->i", theta, theta)
    return ((eps + 1.0) * sq - theta_max**2) / (eps * theta_max**2)


def project(theta: Array, y: Array, theta_max: float, eps: float) -> Array:
    """Proj(theta, y) row by row; theta and y shaped (N, n)."""
    f = convex_bound(theta, theta_max, eps)
    grad = (2.0 * (eps + 1.0) / (eps * theta_max**2)) * theta
    gy = np.einsum("ij,ij->i", grad, y)
    active = (f > 0.0) & (gy > 0.0)
    if not np.any(active):
        return y
    gg = np.einsum("ij,ij->i", grad, grad)
    scale = np.where(active, gy * f / np.where(gg > 0.0, gg, 1.0), 0.0)
    return y - grad * scale[:, None]


def clip_to_ball(theta: Array, theta_max: float) -> Array:
    """Radial projection onto |theta| <= theta_max.

    A discrete step of length dt can leave the ball by O(dt * Gamma |y|) even
    though the continuous law cannot; this restores the invariant the analysis
    relies on.
    """
    norm = np.sqrt(np.einsum("ij,ij->i", theta, theta))
    over = norm > theta_max
    if not np.any(over):
        return theta
    factor = np.where(over, theta_max / np.where(over, norm, 1.0), 1.0)
    return theta * factor[:, None]
