"""skyflock: multi-UAV leader-follower formation control over DDS.

Quadrotor model (paper eq. 1-7), L1 adaptive rate control (eq. 9-25) and
potential-field formation (eq. 26-50), simulated as whole-swarm arrays.

The Python API (:mod:`skyflock.api`), imported on first use so that ``import skyflock``
stays light::

    import skyflock
    res = skyflock.run("paper-fig3", followers=8, formation={"radius": 4})
    print(res.converged, res.metrics["min_follower_separation"])
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .version import __version__

if TYPE_CHECKING:
    from .api import Run, load, run, scenarios
    from .scenarios import Scenario, ScenarioError

__all__ = ["Run", "Scenario", "ScenarioError", "__version__", "load", "run", "scenarios"]
_API = {"Run": "api", "load": "api", "run": "api", "scenarios": "api",
        "Scenario": "scenarios", "ScenarioError": "scenarios"}


def __getattr__(name: str) -> Any:
    """The API's names, from the module that holds each, on first use."""
    if name not in _API:
        raise AttributeError(f"module 'skyflock' has no attribute {name!r}")
    from importlib import import_module

    return getattr(import_module(f".{_API[name]}", __name__), name)
