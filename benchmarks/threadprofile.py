"""Where a large swarm's run spends its time: the physics steps alone against the whole run.

``python -m benchmarks.threadprofile [--followers 10000] [--duration 0.5] [--set KEY=VALUE]``:
paper-fig3 on the ring :func:`simbench.swarm` sizes (with the ``--set`` overrides, e.g.
``wind.gusts=moderate``), on 1 and on 2 threads; for each, the physics steps alone
(``inner_steps`` / ``inner_steps_threads`` called on the run's own buffers, 10 steps per
call as between two 100 Hz ticks, best of 3) and the whole ``simulate()`` (best of 2), in
vehicle-steps/s. The rest of a run's time per vehicle-step (the control-rate tick:
formation law, neighbour grid, guard, thrust and attitude, records) is the difference of
the two inverses; it runs on one thread.

The physics steps are timed on a swarm in flight: the run's loop first flies
``FLIGHT_TICKS`` ticks, and every call starts again from that state. (Timed on the level
swarm of the first tick they looked half as costly: the sine and cosine of an angle of
exactly zero take libm's shortcut.)

The last line is the host's own ceiling for two workers: the same one-thread physics
steps in two processes at once (nothing shared but the machine), their summed rate over
one process alone. ``--physics-only`` prints the one-thread rate alone (what each of the
two processes runs); ``--parts`` times each part of a tick in flight on one thread.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

STEPS = 10  # physics steps per call: one 100 Hz tick at 1 kHz
FLIGHT_TICKS = 30  # ticks flown before the physics steps are timed (0.3 s: in flight)


def _flying(s):
    """The run's loop parameters, buffers, records, user laws and references after
    FLIGHT_TICKS ticks of ``s``."""
    from skyflock.sim import engine
    from skyflock.sim.setup import build_trajectory
    from skyflock.sim.transports import IdealTransport

    traj = build_trajectory(s.leader, s.trajectory_params)
    p, ib, ob, rec, loops, user = engine._set_up(s, IdealTransport(s.followers), traj)
    rec = engine._reserve(rec, FLIGHT_TICKS + 2, FLIGHT_TICKS + 2)
    refs = engine._references(traj, 0, FLIGHT_TICKS, p.outer_div, p.steps, p.inner.dt)
    loops.run_ticks(p, user, refs, FLIGHT_TICKS, False, ib, ob, rec)
    return p, ib, ob, rec, user, refs


def parts(s) -> list[tuple[str, float]]:
    """(part, us per vehicle-step) of one tick of ``s`` in flight, one thread each part
    (10 physics steps per tick; a record's parts at every tick, as if records were at 100
    Hz: divide by 10 for the runs here)."""
    from skyflock.sim import tick_loop as tl

    p, ib, ob, rec, user, refs = _flying(s)
    rate, shape, pos = (user[0], user[1]), user[2], user[3]
    calls = {
        "view: leader, repulsion grid": lambda: tl._ideal_view(p, 0.3, ib.state, ob),
        "laws: leader, guard, followers, thrust and attitude":
            lambda: tl._outer_tick(p, (shape, pos), refs[0], ib.state, ib, ob),
        "closest pair": lambda: tl._separation(p, ib.state, ob),
        "checks: finite, ground": lambda: (tl._finite(ib.state),
                                           tl.crashed(ib.state, ob.modes, p.ground)),
        "a record": lambda: (tl._record_before(p, shape, 1, (0.3, refs[0, 0:3], 1.0), ib, ob,
                                               rec), tl._record_after(p, 1, ib, rec)),
        "physics steps (this thread count)": lambda: tl._physics(p, ib, rate, STEPS, True),
    }
    out = []
    for name, call in calls.items():
        call()
        t = time.perf_counter()
        for _ in range(10):
            call()
        out.append((name, 1e6 * (time.perf_counter() - t) / (10 * s.vehicles * STEPS)))
    return out


def steps_rate(s, threads: int) -> float:
    """Vehicle-steps/s of the physics steps alone for the scenario ``s``, in flight."""
    from skyflock.jit import set_threads
    from skyflock.sim import inner_loop as il

    p, ib, _, _, user, _ = _flying(s)
    rate_user = (user[0], user[1])
    start = ib.state.copy()
    steps = il.inner_steps_threads if threads > 1 else il.inner_steps
    set_threads(threads)
    steps(p.inner, ib, rate_user, STEPS, True)
    calls = max(1, int(2e6 // (s.vehicles * STEPS)))
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(calls):
            ib.state[:] = start  # every call from the same state in flight
            steps(p.inner, ib, rate_user, STEPS, True)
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


def pair_rates(followers: int, overrides: list[str]) -> tuple[float, float]:
    """(one process alone, two processes at once summed) [vehicle-steps/s] of the one-thread
    physics steps of ``followers``, each in a process of its own."""
    cmd = [sys.executable, "-m", "benchmarks.threadprofile", "--physics-only",
           "--followers", str(followers), *(a for o in overrides for a in ("--set", o))]

    def rates(n: int) -> list[float]:
        procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(n)]
        outs = [p.communicate()[0] for p in procs]
        if any(p.returncode for p in procs):
            raise RuntimeError(f"{' '.join(cmd)} failed")
        return [float(o.split()[-1]) for o in outs]

    return rates(1)[0], sum(rates(2))


def main(argv: list[str] | None = None) -> int:
    from skyflock.scenarios import load

    from .simbench import swarm, warm_up  # simbench uses this module's rates

    ap = argparse.ArgumentParser(prog="python -m benchmarks.threadprofile")
    ap.add_argument("--followers", type=int, default=10_000)
    ap.add_argument("--duration", type=float, default=0.5)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario override (repeatable)")
    ap.add_argument("--physics-only", action="store_true",
                    help="print the one-thread physics steps' rate alone")
    ap.add_argument("--parts", action="store_true",
                    help="time each part of a tick on one thread instead")
    a = ap.parse_args(argv)
    over = [*swarm(a.followers, a.duration), *a.set]
    if a.physics_only:
        print(f"{steps_rate(load('paper-fig3', [*over, 'physics.threads=1']), 1):.6g}")
        return 0
    if a.parts:
        print("| part of a tick | us per vehicle-step |\n|---|---|")
        for name, us in parts(load("paper-fig3", [*over, "physics.threads=1"])):
            print(f"| {name} | {us:.4f} |")
        return 0
    warm_up()
    print("| threads | physics steps alone [vehicle-steps/s] | whole run [vehicle-steps/s] "
          "| the rest [us per vehicle-step] |")
    print("|---|---|---|---|")
    for threads in (1, 2):
        s = load("paper-fig3", [*over, f"physics.threads={threads}"])
        inner, run = steps_rate(s, threads), _run_rate(s)
        rest = 1e6 * (1.0 / run - 1.0 / inner)
        print(f"| {threads} | {inner:.3g} | {run:.3g} | {rest:.3f} |")
    one, two = pair_rates(a.followers, a.set)
    print(f"\ntwo one-thread processes at once: {two:.3g} vehicle-steps/s summed, "
          f"{two / one:.2f}x one process alone ({one:.3g})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
