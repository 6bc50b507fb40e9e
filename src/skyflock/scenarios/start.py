"""The start layout's size: the smallest initial.radius that fits the swarm, and the
default raised to it."""

from __future__ import annotations

import dataclasses
import math

from .model import Scenario
from .rules import RULES, ScenarioError

RANDOM_FILL = 0.4  # a random start covers at most this fraction of its disc (jamming: 0.547)


def start_radius_needed(s: Scenario) -> float:
    """The smallest initial.radius whose start layout leaves 1.2 L between the followers
    (with initial.jitter): a ring of F followers, the wedge's slots (r apart on an arm, the
    first pair 2 r sin(angle) apart), or a random disc (at RANDOM_FILL of it covered)."""
    i, f, n = s.initial, s.formation, s.followers
    gap = 1.2 * f.spacing
    if i.layout == "random":
        return gap * (1.0 + 0.5 * math.sqrt(n / RANDOM_FILL))
    if n <= 1:
        return 0.0
    if f.law == "wedge":
        return (gap + 2.0 * i.jitter) / min(1.0, 2.0 * math.sin(math.radians(f.wedge_angle_deg)))
    return (gap + 2.0 * i.jitter) / (2.0 * math.sin(math.pi / n))


def fit_start(s: Scenario) -> Scenario:
    """``s`` with initial.radius raised, when its default is too small for the swarm, to the
    smallest that fits (rounded up to 0.1 m); the resolved scenario records it."""
    need = start_radius_needed(s)
    if need <= s.initial.radius:
        return s
    radius = math.ceil(need * 10.0) / 10.0
    try:  # beyond what initial.radius accepts, the stored scenario could not be loaded again
        RULES["initial.radius"].check("initial.radius", radius)
    except ScenarioError:
        return s  # the start check then says what it would need
    return dataclasses.replace(s, initial=dataclasses.replace(s.initial, radius=radius))
