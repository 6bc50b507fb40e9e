"""Formation role: potential fields of eq. (26)-(50)."""

from .potentials import (
    FormationGains,
    FormationParams,
    center_coefficient,
    follower_acceleration,
    formation_gains,
    min_ring_radius,
    radius_error,
    repulsion_coefficient,
    ring_fits,
)

__all__ = [
    "FormationGains",
    "FormationParams",
    "center_coefficient",
    "follower_acceleration",
    "formation_gains",
    "min_ring_radius",
    "radius_error",
    "repulsion_coefficient",
    "ring_fits",
]
