"""Outputs: the compiled timeseries.csv writer against numpy.savetxt with the same formats.

The table is that of a real run (paper-fig3 with 100 followers, 10 s at 100 Hz: 101,101 rows
of 22 columns); both write it to the same folder, best of three; the files are compared
byte for byte.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from .common import Row, best_of, check


def output_rows(quick: bool) -> tuple[list[Row], dict]:
    from skyflock.metrics.timeseries import COLUMNS, KINDS, _table, write_csv
    from skyflock.scenarios import load
    from skyflock.sim.runner import run

    duration = 2.0 if quick else 10.0
    res = run(load("paper-fig3", [f"duration={duration:g}", "followers=100",
                                  "formation.radius=40", "initial.radius=55"]))
    table = _table(res)
    fmt = ["%.4f" if k == 2 else "%d" if k == 1 else "%.9g" for k in KINDS]
    with tempfile.TemporaryDirectory() as d:
        ours, ref = Path(d) / "ours.csv", Path(d) / "ref.csv"
        t_ours, _ = best_of(lambda: write_csv(res, ours), 3)
        t_ref, _ = best_of(lambda: np.savetxt(ref, table, fmt=fmt, delimiter=",",
                                              header=COLUMNS, comments=""), 3)
        same = ours.read_bytes() == ref.read_bytes()
        size = ours.stat().st_size
    mb = size / 1e6
    raw = {"rows": len(table), "bytes": size, "writer_s": t_ours, "savetxt_s": t_ref,
           "identical": same}
    row = Row(f"timeseries.csv writer, {len(table):,} rows x 22 ({mb:.1f} MB)", mb / t_ours,
              "MB/s", "numpy.savetxt MB/s", mb / t_ref, "ratio >= 3, identical bytes",
              check(t_ref / t_ours, ">=", 3.0) and same, raw=raw)
    return [row], raw
