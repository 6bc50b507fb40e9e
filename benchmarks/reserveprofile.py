"""What growing the records costs a run: reserved for the whole run at once, or grown.

``python -m benchmarks.reserveprofile [--followers 1000] [--duration 10] [--pairs 4]``:
``simulate()`` of paper-fig3 with ``followers`` on the scaling rows' ring and the default
100 Hz records, each time in a process of its own, the two ways in turn: records reserved
for the whole run at its start (the default) and grown between kernel calls, 64 MB at once
and then doubling (``engine.WHOLE_RUN_BYTES = 0``). Prints each process's wall time of
``simulate()`` and the medians.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time


def _one(followers: int, duration: float, grow: bool) -> float:
    """Wall time [s] of simulate() (its compiled loop loaded first by a short run)."""
    from skyflock.scenarios import load
    from skyflock.sim import engine

    from .simbench import swarm

    if grow:
        engine.WHOLE_RUN_BYTES = 0
    over = [o for o in swarm(followers, duration) if not o.startswith("output.record_rate")]
    engine.simulate(load("paper-fig3", [*over, "duration=0.05"]))
    s = load("paper-fig3", over)
    t = time.perf_counter()
    engine.simulate(s)
    return time.perf_counter() - t


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.reserveprofile")
    ap.add_argument("--followers", type=int, default=1000)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--pairs", type=int, default=4)
    ap.add_argument("--one", choices=("whole", "grow"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print(f"{_one(a.followers, a.duration, a.one == 'grow'):.3f}")
        return 0
    times: dict[str, list[float]] = {"whole": [], "grow": []}
    for _ in range(a.pairs):
        for way in times:
            cmd = [sys.executable, "-m", "benchmarks.reserveprofile", "--one", way,
                   "--followers", str(a.followers), "--duration", str(a.duration)]
            out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
            times[way].append(float(out.split()[-1]))
    for way, ts in times.items():
        print(f"{way}: {', '.join(f'{t:.2f}' for t in ts)} s (median {statistics.median(ts):.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
