"""Rows of the benchmark table, timing helpers and a description of the machine."""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field


@dataclass(frozen=True)
class Row:
    """One figure: a value, the baseline measured in the same run, their ratio, the target."""

    name: str
    value: float
    unit: str
    baseline: str = ""  # what the value is compared with
    baseline_value: float = math.nan
    target: str = ""  # e.g. ">= 100" (on the value or, with "ratio", on the ratio)
    met: bool | None = None
    note: str = ""
    raw: dict = field(default_factory=dict)

    @property
    def ratio(self) -> float:
        if not self.baseline or not self.baseline_value or not math.isfinite(self.baseline_value):
            return math.nan
        return self.value / self.baseline_value

    def to_json(self) -> dict:
        d = asdict(self)
        d["ratio"] = self.ratio
        return d


@dataclass(frozen=True)
class Skipped:
    """A benchmark that could not run here, and why."""

    name: str
    reason: str


def check(value: float, op: str, limit: float) -> bool:
    return value >= limit if op == ">=" else value <= limit


def best_of(fn: Callable[[], object], repeats: int) -> tuple[float, object]:
    """Smallest wall time of ``repeats`` calls (the least disturbed one) and the last result."""
    best, out = math.inf, None
    for _ in range(max(1, repeats)):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def machine() -> dict:
    """What the figures were measured on."""
    model = ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            names = (ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name"))
            model = next(names, "")
    except OSError:
        pass
    try:
        load = os.getloadavg()
    except OSError:
        load = (math.nan,) * 3
    return {
        "cpus": os.cpu_count(), "cpu_model": model, "python": platform.python_version(),
        "system": platform.platform(), "load_average_at_start": load,
    }


def fmt(x: float) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    a = abs(x)
    if a >= 1e6:
        return f"{x:.3g}"
    if a >= 100:
        return f"{x:,.0f}"
    if a >= 1:
        return f"{x:.3g}"
    return f"{x:.3g}"


def table(rows: list[Row], skipped: list[Skipped]) -> str:
    """A Markdown table of the rows (and the skipped benchmarks with their reasons)."""
    head = ("| benchmark | value | unit | baseline (same run) | baseline value | ratio | target "
            "| met |")
    lines = [head, "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        met = "" if r.met is None else ("yes" if r.met else "NO")
        lines.append(f"| {r.name} | {fmt(r.value)} | {r.unit} | {r.baseline} | "
                     f"{fmt(r.baseline_value)} | {fmt(r.ratio)} | {r.target} | {met} |")
    for s in skipped:
        lines.append(f"| {s.name} | skipped: {s.reason} | | | | | | |")
    return "\n".join(lines)
