"""Formation role: potential fields of eq. (26)-(50)."""

from .potentials import (
    FormationParams,
    center_force,
    formation_acceleration,
    formation_potential,
    min_ring_radius,
    repulsive_force,
    ring_fits,
)

__all__ = [
    "FormationParams",
    "center_force",
    "formation_acceleration",
    "formation_potential",
    "min_ring_radius",
    "repulsive_force",
    "ring_fits",
]
