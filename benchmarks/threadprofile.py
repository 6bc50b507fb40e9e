"""Where a large swarm's run spends its time: the physics steps alone against the whole run.

``python -m benchmarks.threadprofile [--followers 10000] [--duration 0.5] [--set KEY=VALUE]``:
paper-fig3 on the ring :func:`simbench.swarm` sizes (with the ``--set`` overrides, e.g.
``wind.gusts=moderate``), on 1 and on 2 threads; for each, the physics steps
alone (``inner_steps`` / ``inner_steps_threads`` called on the run's own buffers, 10 steps
per call as between two 100 Hz ticks, best of 3) and the whole ``simulate()`` (best of 2),
in vehicle-steps/s. The rest of a run's time per vehicle-step (the control-rate tick:
formation law, neighbour grid, guard, thrust and attitude, records) is the difference of
the two inverses; it runs on one thread.
"""

from __future__ import annotations

import argparse
import time

from .simbench import swarm, warm_up

STEPS = 10  # physics steps per call: one 100 Hz tick at 1 kHz


def _steps_rate(s, threads: int) -> float:
    """Vehicle-steps/s of the physics steps alone for the scenario ``s``."""
    from skyflock.jit import set_threads
    from skyflock.sim import inner_loop as il
    from skyflock.sim.setup import build_trajectory, initial_state

    ib = il.inner_buffers(s, initial_state(s, build_trajectory(s.leader, s.trajectory_params)))
    p, user = il.inner_params(s), il.user_rate(s, ib.state)
    steps = il.inner_steps_threads if threads > 1 else il.inner_steps
    set_threads(threads)
    steps(p, ib, user, STEPS, True)
    calls = max(1, int(2e6 // (s.vehicles * STEPS)))
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(calls):
            steps(p, ib, user, STEPS, True)
        best = min(best, time.perf_counter() - t)
    return s.vehicles * STEPS * calls / best


def _run_rate(s) -> float:
    from skyflock.sim.engine import simulate

    best = float("inf")
    for _ in range(2):
        t = time.perf_counter()
        simulate(s)
        best = min(best, time.perf_counter() - t)
    return s.vehicles * s.duration * s.physics.rate / best


def main(argv: list[str] | None = None) -> int:
    from skyflock.scenarios import load

    ap = argparse.ArgumentParser(prog="python -m benchmarks.threadprofile")
    ap.add_argument("--followers", type=int, default=10_000)
    ap.add_argument("--duration", type=float, default=0.5)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario override (repeatable)")
    a = ap.parse_args(argv)
    warm_up()
    print("| threads | physics steps alone [vehicle-steps/s] | whole run [vehicle-steps/s] "
          "| the rest [us per vehicle-step] |")
    print("|---|---|---|---|")
    for threads in (1, 2):
        s = load("paper-fig3", [*swarm(a.followers, a.duration), *a.set,
                                f"physics.threads={threads}"])
        inner, run = _steps_rate(s, threads), _run_rate(s)
        rest = 1e6 * (1.0 / run - 1.0 / inner)
        print(f"| {threads} | {inner:.3g} | {run:.3g} | {rest:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
