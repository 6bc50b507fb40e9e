"""Simulation speed: the paper scenario, swarms of 10 to 10,000 followers, cost exponent, memory.

Physics and the L1 rate loop run at 1 kHz (``physics.rate``, the paper scenarios'
rate), the position loop and formation law at 100 Hz, in every row. The
baseline of each row is the NumPy oracle of the test suite (``tests/oracle``, the laws as
whole-swarm NumPy arrays) on the same scenario in the same run.
"""

from __future__ import annotations

import math
import time
import tracemalloc

import numpy as np

from skyflock.formation.potentials import min_ring_radius
from skyflock.jit import njit, prange, set_threads
from skyflock.scenarios import load
from skyflock.sim.engine import simulate

from . import threadprofile
from .common import Row, Skipped, best_of, check
from .reference import simulate_reference

SIZES = (10, 100, 1_000, 10_000)
QUICK_SIZES = (2, 10, 40)
SCALING_RECORD_RATE = 10.0  # [Hz] records of the large swarms (every vehicle, every field)


def swarm(followers: int, duration: float) -> list[str]:
    """Overrides: paper-fig3 with ``followers`` on a ring sized for them (spacing 2 m)."""
    r = max(3.0, 1.001 * min_ring_radius(followers, 2.0))
    start = max(7.0, (2.4 + 0.6) / (2.0 * math.sin(math.pi / max(followers, 2))) * 1.05)
    periods = duration * SCALING_RECORD_RATE  # a run is a whole number of record periods
    rate = SCALING_RECORD_RATE if abs(periods - round(periods)) < 1e-9 else 1.0 / duration
    return [f"followers={followers}", f"formation.radius={r:.6f}", f"initial.radius={start:.6f}",
            "initial.jitter=0.3", f"duration={duration}", f"output.record_rate={rate:g}"]


def _timed(over: list[str], fast: bool, repeats: int) -> tuple[float, float, int]:
    """(best wall time [s], simulated time [s], vehicles) of simulate() on paper-fig3 + over."""
    s = load("paper-fig3", over)
    run = simulate if fast else simulate_reference
    wall, res = best_of(lambda: run(s), repeats)
    assert res.exit_status == "completed", res.exit_status
    return wall, s.duration, s.vehicles


def warm_up() -> float:
    """Load the compiled kernels (Numba's on-disk cache) once; return how long it took [s]."""
    t = time.perf_counter()
    simulate(load("paper-fig3", ["duration=0.05"]))
    simulate(load("paper-fig3", swarm(60, 0.02)))
    return time.perf_counter() - t


def paper_rows(quick: bool) -> tuple[list[Row], list[Skipped], dict]:
    """RTF of paper-fig3, ideal and through in-process DDS (qos2, every state at 100 Hz), and
    with a plain-Python rate law (skipped by ``quick``: compiling its loop takes ~45 s)."""
    dur = 2.0 if quick else 30.0
    rows, raw = [], {}
    wall, sim, n = _timed([f"duration={dur}"], True, 1 if quick else 3)
    rwall, rsim, _ = _timed([f"duration={min(dur, 2.0 if quick else 10.0)}"], False, 1)
    rtf, rrtf = sim / wall, rsim / rwall
    raw["paper_ideal"] = {"duration": sim, "wall": wall, "vehicles": n, "reference_wall": rwall,
                          "reference_duration": rsim}
    rows.append(Row("paper-fig3, ideal: real-time factor", rtf, "x real time",
                    "reference path (NumPy)", rrtf, ">= 100", check(rtf, ">=", 100.0)))
    vps = n * sim * 1000.0 / wall
    raw["paper_ideal"]["vehicle_steps_per_s"] = vps
    over = [f"duration={dur}", "transport='dds'", "dds.qos='qos2'"]
    dwall, dsim, _ = _timed(over, True, 1 if quick else 2)
    rdwall, rdsim, _ = _timed([f"duration={min(dur, 2.0 if quick else 10.0)}", "transport='dds'",
                               "dds.qos='qos2'"], False, 1)
    drtf = dsim / dwall
    raw["paper_dds"] = {"duration": dsim, "wall": dwall, "reference_wall": rdwall,
                        "reference_duration": rdsim}
    rows.append(Row("paper-fig3, in-process DDS (qos2, 100 Hz): real-time factor", drtf,
                    "x real time", "reference path (NumPy), same DDS", rdsim / rdwall, ">= 20",
                    check(drtf, ">=", 20.0)))
    if quick:
        return rows, [Skipped(PYTHON_LAW_ROW, "--quick: its loop is compiled for the law at "
                              "every run (not cached: it calls Python), ~45 s")], raw
    rows.append(_python_law_row(dur, raw, rtf))
    return rows, [], raw


PYTHON_LAW = "examples.python_rates:PythonPi"  # a plain-Python rate controller


PYTHON_LAW_ROW = (f"paper-fig3, ideal, plain-Python rate controller ({PYTHON_LAW}): real-time "
                  "factor")


def _python_law_row(dur: float, raw: dict, builtin_rtf: float) -> Row:
    """The paper scenario with a plain-Python rate controller, called at every physics step
    of every vehicle from the compiled loop (after a warm-up run that compiles the loop)."""
    over = [f"duration={dur}", f"control.rate_controller='{PYTHON_LAW}'"]
    simulate(load("paper-fig3", [*over[1:], "duration=0.05"]))  # compile the loop once
    wall, sim, _ = _timed(over, True, 1)
    raw["paper_python_rate_law"] = {"duration": sim, "wall": wall, "law": PYTHON_LAW}
    rtf = sim / wall
    return Row(PYTHON_LAW_ROW, rtf, "x real time", "paper-fig3, ideal, built-in laws (same run)",
               builtin_rtf, ">= 10", check(rtf, ">=", 10.0))


def scaling_rows(quick: bool) -> tuple[list[Row], dict]:
    """Vehicle-steps/s and RTF for each swarm size; the fitted exponent of cost against N."""
    sizes = QUICK_SIZES if quick else SIZES
    rows, raw = [], {}
    cost, rcost = {}, {}
    for f in sizes:
        dur = {10: 10.0, 100: 5.0, 1_000: 2.0, 10_000: 0.5}.get(f, 0.5)
        rdur = {10: 1.0, 100: 0.5, 1_000: 0.1, 10_000: 0.02}.get(f, 0.2)
        if quick:
            dur, rdur = 0.3, 0.1
        one = [*swarm(f, dur), "physics.threads=1"]  # these rows: one thread (threads_rows: two)
        wall, sim, n = _timed(one, True, 1 if quick or f >= 1000 else 2)
        rwall, rsim, _ = _timed(swarm(f, rdur), False, 1)
        vps, rvps = n * sim * 1000.0 / wall, n * rsim * 1000.0 / rwall
        cost[n], rcost[n] = wall / sim, rwall / rsim
        raw[f"followers_{f}"] = {"vehicles": n, "duration": sim, "wall": wall, "rtf": sim / wall,
                                 "reference_duration": rsim, "reference_wall": rwall}
        target, met = ("", None)
        if f == 1_000:
            target, met = ">= 1e6 (1x real time)", check(vps, ">=", 1e6)
        rows.append(Row(f"{f:,} followers, ideal, 1 kHz, 1 thread: vehicle-steps/s (RTF "
                        f"{sim / wall:.3g})",
                        vps, "vehicle-steps/s", "reference path (NumPy)", rvps, target, met))
    lo, hi = (101, 10_001) if not quick else (min(cost), max(cost))
    xs = [v for v in cost if lo <= v <= hi]
    expo = float(np.polyfit(np.log(xs), np.log([cost[v] for v in xs]), 1)[0])
    rexpo = float(np.polyfit(np.log(xs), np.log([rcost[v] for v in xs]), 1)[0])
    raw["cost_exponent"] = {"vehicles": xs, "fast": expo, "reference": rexpo}
    rows.append(Row(f"cost exponent, N = {xs[0] - 1:,} to {xs[-1] - 1:,} (log-log fit)", expo, "",
                    "reference path (NumPy)", rexpo, "<= 1.15", check(expo, "<=", 1.15)))
    return rows, raw


THREAD_SIZES = (100, 1_000, 10_000, 100_000)
QUICK_THREAD_SIZES = (10, 40, 300)
THREAD_DURATION = {100: 5.0, 1_000: 2.0, 10_000: 0.5, 100_000: 0.05}


def _vehicle_steps(over: list[str], repeats: int) -> tuple[float, float]:
    """(vehicle-steps/s, RTF) of simulate() on paper-fig3 + over, best of ``repeats``."""
    wall, sim, n = _timed(over, True, repeats)
    return n * sim * 1000.0 / wall, sim / wall


@njit(cache=False, parallel=True, fastmath=True)
def _trivial_kernel(x, reps):  # pragma: no cover - compiled
    """Independent multiply-adds, one chain per element, spread over Numba's threads: a
    loop with nothing to share, the machine's ceiling of a 2-thread speedup."""
    out = np.empty_like(x)
    for i in prange(x.shape[0]):
        a, s = x[i], 0.0
        for _ in range(reps):
            s = s * 0.999 + a
        out[i] = s
    return out


def _kernel_speedup() -> tuple[float, float]:
    """(1-thread time, 2-thread time) [s] of the trivial kernel, best of 3 each."""
    x = np.random.default_rng(0).random(32_768)
    _trivial_kernel(x, 10)
    times = []
    for n in (1, 2):
        set_threads(n)
        times.append(best_of(lambda: _trivial_kernel(x, 20_000), 3)[0])
    set_threads(0)
    return times[0], times[1]


def _flight_rate(followers: int, quick: bool) -> float:
    """Vehicle-steps/s of the physics steps alone of ``followers`` in flight, on 2 threads."""
    s = load("paper-fig3", [*swarm(followers, 0.1 if quick else 0.5), "physics.threads=2"])
    return threadprofile.steps_rate(s, 2)


def threads_rows(quick: bool) -> tuple[list[Row], dict]:
    """The physics steps on two threads (``physics.threads = 2``): 10,000 and 100,000
    followers against the 1-thread run, the cost exponent on two threads, and the speedup
    against a trivial kernel's."""
    sizes = QUICK_THREAD_SIZES if quick else THREAD_SIZES
    raw: dict = {"sizes": {}}
    cost = {}
    for f in sizes:
        dur = 0.1 if quick else THREAD_DURATION[f]
        vps, rtf = _vehicle_steps([*swarm(f, dur), "physics.threads=2"], 1)
        raw["sizes"][f] = {"vehicle_steps_per_s": vps, "rtf": rtf, "duration": dur}
        cost[f + 1] = 1.0 / rtf
    big, huge = sizes[-2], sizes[-1]
    one, one_rtf = _vehicle_steps([*swarm(big, 0.1 if quick else 0.5), "physics.threads=1"], 1)
    two, two_rtf = raw["sizes"][big]["vehicle_steps_per_s"], raw["sizes"][big]["rtf"]
    t1, t2 = _kernel_speedup()
    flight, (_, pair) = _flight_rate(big, quick), threadprofile.pair_rates(big, [])
    xs = sorted(cost)
    expo = float(np.polyfit(np.log(xs), np.log([cost[v] for v in xs]), 1)[0])
    raw.update(one_thread={"vehicle_steps_per_s": one, "rtf": one_rtf},
               kernel={"one_thread_s": t1, "two_threads_s": t2}, cost_exponent=expo,
               physics_in_flight={"two_threads": flight, "two_processes": pair})
    rows = [
        Row(f"{big:,} followers, ideal, 1 kHz, 2 threads: vehicle-steps/s (RTF {two_rtf:.3g})",
            two, "vehicle-steps/s", "the same on 1 thread (same run)", one,
            ">= 1e7 (1x real time)" if not quick else "", None if quick else check(two, ">=", 1e7)),
        Row(f"{huge:,} followers, ideal, 1 kHz, 2 threads: real-time factor",
            raw["sizes"][huge]["rtf"], "x real time", f"{big:,} followers, 2 threads (same run)",
            two_rtf, ">= 0.1" if not quick else "",
            None if quick else check(raw["sizes"][huge]["rtf"], ">=", 0.1)),
        Row(f"cost exponent on 2 threads, N = {xs[0] - 1:,} to {xs[-1] - 1:,} (log-log fit)", expo,
            "", "1 (cost proportional to N)", 1.0, "" if quick else "<= 1.1",
            None if quick else check(expo, "<=", 1.1)),
        Row(f"2-thread speedup of {big:,} followers (2 threads over 1)", two / one, "x",
            "2-thread speedup of a trivial kernel of independent multiply-adds (same run)",
            t1 / t2),
        Row(f"physics steps of {big:,} followers in flight, 2 threads: vehicle-steps/s", flight,
            "vehicle-steps/s", "two one-thread processes of the same at once, summed (same run):"
            " the host's ceiling for two workers", pair),
    ]
    return rows, raw


def _peak_bytes(over: list[str], fast: bool) -> float:
    s = load("paper-fig3", over)
    tracemalloc.start()
    try:
        (simulate if fast else simulate_reference)(s)
        return float(tracemalloc.get_traced_memory()[1])
    finally:
        tracemalloc.stop()


def memory_row(quick: bool) -> tuple[list[Row], dict]:
    """Peak traced allocation of one run per vehicle (records at 10 Hz included)."""
    f = 100 if quick else 10_000
    dur = 0.1 if quick else 1.0
    peak = _peak_bytes(swarm(f, dur), True)
    rpeak = _peak_bytes(swarm(f, 0.02), False)
    n = f + 1
    raw = {"followers": f, "duration": dur, "record_rate": SCALING_RECORD_RATE, "peak": peak,
           "reference_peak": rpeak, "records": int(dur * SCALING_RECORD_RATE) + 1}
    row = Row(f"memory per vehicle, {f:,} followers, {dur:g} s, records at "
              f"{SCALING_RECORD_RATE:g} Hz (tracemalloc peak / N)", peak / n, "bytes",
              "reference path (NumPy)", rpeak / n)
    return [row], raw
