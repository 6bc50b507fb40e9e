"""Projection operator for adaptive laws (Hovakimyan & Cao, L1 Adaptive Control Theory,
SIAM 2010, Definition B.3), on one estimate, a 3-vector
(``skyflock.vec3``: the L1 law's thetahat and sigmahat).

With the convex function
    f(theta) = ((eps + 1) |theta|^2 - theta_max^2) / (eps theta_max^2)
the operator
    Proj(theta, y) = y - grad f grad f^T y f / |grad f|^2   if f > 0 and y^T grad f > 0
                   = y                                       otherwise
keeps a continuous-time estimate with theta_dot = Gamma Proj(theta, y) inside the ball
|theta| <= theta_max, and satisfies (theta - theta*)^T (Proj(theta, y) - y) <= 0 for every
theta* with f(theta*) <= 0: that is what makes the cross terms of eq. (16) non-positive.
"""

from __future__ import annotations

import math

from ..jit import njit
from ..vec3 import dot, scale, sub


@njit(cache=True, inline="always")
def convex_bound(theta, theta_max, eps):
    """f(theta): <= 0 inside radius theta_max / sqrt(1 + eps), 1 on |theta| = theta_max."""
    return ((eps + 1.0) * dot(theta, theta) - theta_max * theta_max) / (eps * theta_max * theta_max)


@njit(cache=True, inline="always")
def project(theta, y, theta_max, eps):
    """Proj(theta, y) of the 3-vectors theta and y."""
    f = convex_bound(theta, theta_max, eps)
    grad = scale(2.0 * (eps + 1.0) / (eps * theta_max * theta_max), theta)  # grad f
    gy = dot(grad, y)
    if f > 0.0 and gy > 0.0:
        gg = dot(grad, grad)
        return sub(y, scale(gy * f / gg if gg > 0.0 else 0.0, grad))
    return y


@njit(cache=True, inline="always")
def clip_to_ball(theta, theta_max):
    """Radial projection of the 3-vector theta onto |theta| <= theta_max.

    A discrete step of length dt can leave the ball by O(dt Gamma |y|) even though the
    continuous law cannot; this restores the invariant the analysis relies on.
    """
    nrm = math.sqrt(dot(theta, theta))
    return scale(theta_max / nrm, theta) if nrm > theta_max else theta
