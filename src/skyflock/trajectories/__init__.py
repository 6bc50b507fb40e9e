"""Leader trajectories."""

from .paths import Circle, Hover, Line, Semicircle, Trajectory, Waypoints

__all__ = ["Circle", "Hover", "Line", "Semicircle", "Trajectory", "Waypoints"]
