"""``python -m benchmarks [--quick] [--out FILE] [--only SECTION ...] [--against COMMIT]``.

Prints the table (Markdown) and writes it, with the raw numbers and the machine,
as JSON. ``--quick`` runs every section at a reduced size (seconds, not minutes):
the harness check of the test suite uses it; its figures are not the targets'.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from .common import Row, Skipped, check, machine, table

SECTIONS = ("sim", "regression", "safety", "realism", "outputs", "rotorpy", "dds", "launch",
            "sweep")


def _clean(v):
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def run(quick: bool, out: Path, only: tuple[str, ...] = SECTIONS,
        against: str = "") -> dict:
    """Every section asked for; returns the JSON document (also written to ``out``).
    ``against``: the commit the regression section compares with (default its BEFORE)."""
    from . import simbench
    from .regression import BEFORE

    against = against or BEFORE

    rows: list[Row] = []
    skipped: list[Skipped] = []
    raw: dict = {}
    t0 = time.perf_counter()
    host = machine()  # load average before the benchmark adds its own
    raw["compiled_code_load_s"] = simbench.warm_up()
    paper_vps = None
    if "sim" in only:
        r, s, x = simbench.paper_rows(quick)
        rows += r
        skipped += s
        raw.update(x)
        paper_vps = x["paper_ideal"]["vehicle_steps_per_s"]
        for fn in (simbench.scaling_rows, simbench.threads_rows, simbench.memory_row):
            r, x = fn(quick)
            rows += r
            raw.update(x)
    if "regression" in only:
        from .regression import regression_rows

        r, s, x = regression_rows(quick, against)
        rows += r
        skipped += s
        raw["regression"] = x
    if "safety" in only:
        from .safetybench import safety_rows

        r, x = safety_rows(quick)
        rows += r
        raw["safety"] = x
    if "realism" in only:
        from .realismbench import realism_rows

        r, x = realism_rows(quick)
        rows += r
        raw["realism"] = x
    if "outputs" in only:
        from .outputbench import output_rows
        from .processbench import process_rows

        r, x = output_rows(quick)
        rows += r
        raw["outputs"] = x
        r, x = process_rows(quick)
        rows += r
        raw["outputs_process"] = x
    if "rotorpy" in only:
        from . import rotorpy_bench

        why = rotorpy_bench.available()
        if why:
            skipped.append(Skipped("RotorPy 3.0, 1 vehicle, 1 kHz", why))
            print(f"skipping RotorPy: {why}", file=sys.stderr)
        else:
            vps, x = rotorpy_bench.rotorpy_steps_per_s(0.5 if quick else 5.0)
            raw["rotorpy"] = dict(x, vehicle_steps_per_s=vps)
            if paper_vps is not None:
                rows.append(Row("paper-fig3, ideal: vehicle-steps/s against RotorPy 3.0 "
                                "(1 vehicle, 1 kHz, Environment.run)", paper_vps,
                                "vehicle-steps/s", "RotorPy 3.0 vehicle-steps/s", vps,
                                "ratio >= 25", check(paper_vps / vps, ">=", 25.0)))
    if "dds" in only:
        from .ddsbench import dds_rows

        r, s, x = dds_rows(quick)
        rows += r
        skipped += s
        raw["dds"] = x
    if "launch" in only:
        from .launchbench import SCENARIO, SCENARIO32, launch_rows, wake_rows

        r, x = wake_rows(quick)
        rows += r
        raw["wake"] = x
        for key, scenario in (("launch", SCENARIO), ("launch32", SCENARIO32))[:1 if quick else 2]:
            try:
                r, x = launch_rows(quick, out.parent, scenario)
                rows += r
                raw[key] = x
            except (RuntimeError, OSError, KeyError, ValueError) as exc:
                skipped.append(Skipped(f"skyflock launch, {scenario.stem}", f"failed: {exc}"))
    if "sweep" in only:
        from .sweepbench import sweep_rows

        r, s, x = sweep_rows(quick)
        rows += r
        skipped += s
        raw["sweep"] = x
    doc = {
        "command": "python -m benchmarks" + (" --quick" if quick else ""), "quick": quick,
        "machine": host, "physics_rate_hz": 1000.0, "outer_rate_hz": 100.0,
        "benchmark_wall_s": time.perf_counter() - t0,
        "rows": [r.to_json() for r in rows],
        "skipped": [{"name": s.name, "reason": s.reason} for s in skipped], "raw": raw,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(_clean(doc), indent=2) + "\n")
    print(table(rows, skipped))
    m = doc["machine"]
    print(f"\n{m['cpus']} x {m['cpu_model']}, Python {m['python']}; physics 1 kHz, outer loop "
          f"100 Hz; written to {out}")
    return doc


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/bench/bench.json"))
    ap.add_argument("--quick", action="store_true", help="every section at a reduced size")
    ap.add_argument("--only", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    ap.add_argument("--against", default="", metavar="COMMIT",
                    help="the commit the regression section measures beside this checkout")
    a = ap.parse_args(argv)
    try:
        run(a.quick, a.out, tuple(a.only), a.against)
    except KeyboardInterrupt:
        print("python -m benchmarks: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
