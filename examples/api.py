"""skyflock from Python, as in a notebook: fly, read, compare, save.

    python examples/api.py [OUT_DIR]

Each block below is a notebook cell: run a scenario with keyword overrides, read its verdict
and metrics, take its time series as a table, sweep one key, save a run's outputs.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import skyflock

# %% the built-in scenarios
for name, description in skyflock.scenarios().items():
    print(f"{name:24s} {description[:60]}")

# %% eight followers on a 4 m ring, overrides as keywords (a section as a dict, or dotted)
res = skyflock.run("paper-fig3", followers=8, duration=10, formation={"radius": 4},
                   **{"initial.radius": 9})
print(res)
for name, c in res.verdict.items():
    value = f"{c['value']:.3g}" if isinstance(c["value"], float) else c["value"]
    print(f"  {name:20s} {'pass' if c['pass'] else 'FAIL'}  {value} {c['must']} {c['threshold']}")

# %% the time series: one row per vehicle per sample, the columns of timeseries.csv
table = res.to_records()
followers = table[table.role == 1]
last = followers[followers.t == followers.t.max()]
print(f"radius errors at t = {last.t[0]:g} s: {np.round(last.radius_error, 4)}")

# %% one key swept: the ring's radius error at the end against the centre gain
for gain in (0.5, 1.0, 2.0):
    r = skyflock.run("paper-fig3", duration=10, formation={"center_gain": gain})
    print(f"center_gain {gain:3.1f}: settling {r.metrics['settling_time']} s, "
          f"final radius error {r.metrics['formation_radius_error_final']:.2e} m")

# %% save a run the way `skyflock run` does
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out/api-example")
print(f"saved in {res.save(out, plots=False)}/")
