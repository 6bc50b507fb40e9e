"""``run(scenario) -> Result``: the one entry point of the CLI, tests and benchmarks."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from ..scenarios.model import Scenario
from .engine import Progress, simulate
from .result import Result


def comparison_scenarios(s: Scenario) -> dict[str, Scenario]:
    """The extra runs ``compare`` asks for: same scenario, one thing changed."""
    out: dict[str, Scenario] = {}
    for name in s.compare:
        if name == "baseline":
            ctl = dataclasses.replace(s.control, rate_controller="baseline")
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


def write_outputs(res: Result, out: Path, plots: bool = True) -> dict:
    """metrics.json, timeseries.csv and (unless ``plots`` is False) the figures."""
    from ..metrics.summary import summarize
    from ..metrics.timeseries import write_csv

    out.mkdir(parents=True, exist_ok=True)
    metrics = summarize(res)
    (out / "metrics.json").write_text(json.dumps(json_ready(metrics), indent=2) + "\n")
    write_csv(res, out / "timeseries.csv")
    if plots:
        from ..plots.figures import write_all

        write_all(res, out)
    return metrics


def json_ready(v):
    """JSON has no inf/nan: write them as null."""
    if isinstance(v, dict):
        return {k: json_ready(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_ready(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "item"):
        return json_ready(v.item())
    return v
