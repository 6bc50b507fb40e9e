"""Leader trajectories."""

from .paths import Circle, Hover, Line, Semicircle, Trajectory, Waypoints, user_trajectory

__all__ = ["Circle", "Hover", "Line", "Semicircle", "Trajectory", "Waypoints", "user_trajectory"]
