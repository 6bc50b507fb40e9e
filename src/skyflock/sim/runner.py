"""``run(scenario) -> Result``: the one entry point of the CLI, tests and benchmarks."""

from __future__ import annotations

import dataclasses

from ..scenarios.model import Scenario
from .engine import Progress, simulate
from .result import Result


def comparison_scenarios(s: Scenario) -> dict[str, Scenario]:
    """The extra runs ``compare`` asks for: same scenario, one thing changed."""
    out: dict[str, Scenario] = {}
    for name in s.compare:
        if name in ("baseline", "pid"):
            ctl = dataclasses.replace(s.control, rate_controller=name)
            out[name] = dataclasses.replace(s, control=ctl, compare=())
        elif name == "nominal":
            unc = dataclasses.replace(s.uncertainty, inertia=0.0)
            out[name] = dataclasses.replace(s, uncertainty=unc, compare=())
    return out


def run(s: Scenario, progress: Progress | None = None) -> Result:
    """Simulate a scenario and, if it asks, its comparison runs."""
    res = simulate(s, progress=progress)
    for name, other in comparison_scenarios(s).items():
        if not res.exit_status.startswith("interrupted"):
            res.comparisons[name] = simulate(other, progress=progress)
    return res
