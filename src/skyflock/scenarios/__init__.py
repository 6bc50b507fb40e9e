"""Scenario role: TOML files -> validated :class:`Scenario`."""

from .loader import builtin_scenarios, describe_builtin, from_dict, load, parse_override
from .model import Scenario
from .rules import ScenarioError

__all__ = [
    "Scenario",
    "ScenarioError",
    "builtin_scenarios",
    "describe_builtin",
    "from_dict",
    "load",
    "parse_override",
]
