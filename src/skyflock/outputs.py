"""What a run leaves on disk: metrics.json, timeseries.csv and the figures of a Result.

It sits above ``metrics`` and ``plots`` (it writes what they compute and draw) and below
``distributed``, ``experiments`` and the CLI, which all write a Result the same way.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from .metrics.summary import summarize
from .metrics.timeseries import write_csv
from .sim.result import Result


def write_outputs(res: Result, out: Path, plots: bool = True) -> dict[str, Any]:
    """metrics.json, timeseries.csv and (unless ``plots`` is False) the figures."""
    out.mkdir(parents=True, exist_ok=True)
    metrics = summarize(res)
    (out / "metrics.json").write_text(json.dumps(json_ready(metrics), indent=2) + "\n")
    write_csv(res, out / "timeseries.csv")
    if plots:
        # matplotlib is imported only when figures are asked for
        from .plots.figures import write_all

        write_all(res, out)
    return metrics


def json_ready(v: Any) -> Any:
    """JSON has no inf/nan: write them as null (NumPy scalars as the Python ones they hold)."""
    if isinstance(v, dict):
        return {k: json_ready(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_ready(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "item"):
        return json_ready(v.item())
    return v
