"""The benchmark harness at its reduced size: it runs, and its JSON is complete and finite.

No timing is asserted here: speed targets live only in ``python -m benchmarks``.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SECTIONS = {
    "paper-fig3, ideal: real-time factor", "paper-fig3, in-process DDS",
    "followers, ideal, 1 kHz, 1 thread: vehicle-steps/s",
    "followers, ideal, 1 kHz, 2 threads: vehicle-steps/s", "2 threads: real-time factor",
    "cost exponent on 2 threads", "2-thread speedup", "cost exponent", "memory per vehicle",
    "DDS round trip p50", "DDS throughput", "launch,", "with formation.safety = 'cbf'",
    "timeseries.csv writer", "wind.gusts = 'moderate' and motors.time_constant",
    "run.mcap writer", "sensors.enabled (mocap", "energy.enabled = true", "sweep, local engine",
    "sweep, dask engine", "whole process (start to exit)", "an agent's receive step",
}


@pytest.mark.slow
def test_quick_benchmark_writes_a_complete_table(tmp_path: Path) -> None:
    """python -m benchmarks --quick prints the table and writes every row with a finite ratio."""
    out = tmp_path / "bench" / "bench.json"
    proc = subprocess.run([sys.executable, "-m", "benchmarks", "--quick", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=900, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "| benchmark | value |" in proc.stdout
    doc = json.loads(out.read_text())
    assert doc["quick"] is True and doc["physics_rate_hz"] == 1000.0
    assert doc["machine"]["cpus"] >= 1 and doc["command"].startswith("python -m benchmarks")
    names = [r["name"] for r in doc["rows"]] + [s["name"] for s in doc["skipped"]]
    for section in SECTIONS:
        assert any(section in n for n in names), section
    for r in doc["rows"]:
        assert {"name", "value", "unit", "baseline", "baseline_value", "ratio", "target", "met",
                "raw"} <= set(r)
        assert r["value"] is not None and math.isfinite(r["value"]), r["name"]
        if r["baseline"] and r["baseline_value"]:
            assert r["ratio"] is not None and math.isfinite(r["ratio"]), r["name"]
        if r["target"]:
            assert isinstance(r["met"], bool), r["name"]
    for s in doc["skipped"]:
        assert s["reason"]
    assert doc["raw"]["paper_ideal"]["wall"] > 0.0
