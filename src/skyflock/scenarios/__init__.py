"""Scenario role: TOML files -> validated :class:`Scenario`.

The package is also callable: ``skyflock.scenarios()`` lists the built-in scenarios.
"""

import sys
import types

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


class _Package(types.ModuleType):
    """This package, callable: ``skyflock.scenarios()`` is the Python API's list of the
    built-in scenarios (the name is also the subpackage's, which wins the attribute)."""

    def __call__(self) -> dict[str, str]:
        """The built-in scenarios: name -> one-line description."""
        return dict(describe_builtin())


sys.modules[__name__].__class__ = _Package
