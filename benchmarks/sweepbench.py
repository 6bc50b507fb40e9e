"""skyflock sweep: the parallel efficiency of 2 workers against 1, per engine.

The same sweep, paper-fig3 on ``--grid formation.radius=3,4 --grid followers=4,6 --seeds 4``
(16 runs; ``--quick``: one seed, 2 s runs), is run whole (checks, worker start-up, runs,
tables; no figures) with 1 worker and with 2, on the local process pool and on a Dask
LocalCluster, each in a fresh interpreter that has done what any process does once before
its first sweep (:func:`_ready`: the imports, Numba's compiler set up). Efficiency = T(1) /
(2 T(2)); the row's ratio is the speed-up T(1) / T(2), so 85 % efficiency is a ratio of 1.7.
Each wall time is the best of ``REPEATS`` (``--quick``: one), 1 and 2 workers measured in
turn. A third row runs the local engine on the same grid with 300 s runs (ten times the work
per run, the same start-up). The raw numbers also give the pace from the first finished run
to the last (workers started, code loaded) and the efficiency of that pace, the same
efficiency of the whole processes (start to exit, the interpreter and imports included), and
what the machine gave two plain CPU-bound processes against one (:func:`machine_efficiency`)
before and after: on cores that other jobs share, that is the ceiling.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .common import Row, Skipped, check

REPEATS = 3  # sweeps of 30 s runs: a few seconds each (the 300 s row: once)
TARGET = 0.85  # parallel efficiency of 2 workers


ROOT = Path(__file__).resolve().parent.parent  # where ``benchmarks`` is a package
LONG = 300.0  # [s] the runs of the long-run row: start-up a small share of the sweep


def _spec(quick: bool, duration: float | None = None):
    from skyflock.experiments.sweep import SweepSpec, parse_grid

    grid = (parse_grid("formation.radius=3,4"), parse_grid("followers=4,6"))
    seeds = (0,) if quick else (0, 1, 2, 3)
    if duration is None and quick:
        duration = 2.0
    return SweepSpec("paper-fig3", grid, () if duration is None else (f"duration={duration:g}",),
                     seeds)


def _sweep_here(engine: str, workers: int, quick: bool,
                duration: float | None) -> tuple[float, float]:
    """(wall time [s] of one whole sweep in this process, its runs per second from the first
    finished run to the last)."""
    from skyflock.experiments.sweep_engines import EngineConfig
    from skyflock.experiments.sweep_run import run_sweep

    with tempfile.TemporaryDirectory() as d:
        ends: list[float] = []
        t = time.perf_counter()
        done = run_sweep(_spec(quick, duration), EngineConfig(engine, workers), Path(d),
                         plots=False, log=lambda line: ends.append(time.perf_counter()))
        wall = time.perf_counter() - t
    if done.failed:
        raise RuntimeError(f"sweep on {engine}: {done.failed} runs failed")
    span = ends[len(done.rows) - 1] - ends[0] if len(ends) > 1 else float("nan")
    return wall, (len(done.rows) - 1) / span


def _ready() -> None:
    """What any process pays once before its first sweep, done before the clock starts: the
    imports (the tables' pyarrow, with what its first array imports, pandas where installed,
    and scipy among them) and Numba's compiler set up (its typing and target registries,
    0.2 s, loaded at a process's first compiled call)."""
    import numba
    import pyarrow
    import pyarrow.parquet
    import scipy.special  # noqa: F401

    import skyflock.experiments.sweep_run  # noqa: F401

    pyarrow.array([0.0])
    numba.njit(lambda x: x + 1)(1)


def sweep_wall(engine: str, workers: int, quick: bool, duration: float | None = None,
               repeats: int = REPEATS) -> tuple[float, float, float]:
    """(wall time [s] of the whole sweep on ``engine`` with ``workers`` processes, the rate of
    runs [1/s] from its first finished run to its last: the pace once the workers are up, and
    the wall time [s] of the process that ran it, start to exit), best of ``repeats``. Each
    sweep runs in a fresh interpreter (``python -m benchmarks.sweepbench``), so none finds
    its loop already loaded by another or Numba's threads started by other sections."""
    best = (float("inf"), float("nan"), float("nan"))
    for _ in range(repeats):
        args = [engine, str(workers), "quick" if quick else "full",
                "" if duration is None else f"{duration:g}"]
        t = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "benchmarks.sweepbench", *args],
                              capture_output=True, text=True, check=False, cwd=ROOT)
        process = time.perf_counter() - t
        if proc.returncode != 0:
            raise RuntimeError(f"sweep on {engine}: {proc.stderr.strip().splitlines()[-1:]}")
        wall, pace = json.loads(proc.stdout.strip().splitlines()[-1])
        if wall < best[0]:
            best = (wall, pace, process)
    return best


SPIN = 20_000_000  # loop iterations of the machine check (about 2 s of one core)


def _spin(n: int) -> float:
    """CPU time [s] of ``n`` iterations of a plain Python loop (no I/O, no memory traffic)."""
    c = time.process_time()
    x = 0
    for i in range(n):
        x += i
    return time.process_time() - c


def machine_efficiency(n: int = SPIN) -> float:
    """What this machine gives two processes now: T(one process alone) / T(two at once), each
    with the same CPU-bound loop; 1.0 on two idle cores, about 0.5 when others take one."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        pool.map(_spin, [1000, 1000])  # both interpreters up before timing
        t = time.perf_counter()
        pool.apply(_spin, (n,))
        one = time.perf_counter() - t
        t = time.perf_counter()
        pool.map(_spin, [n, n], chunksize=1)
        two = time.perf_counter() - t
    return one / two


def _row(name: str, engine: str, quick: bool, duration: float | None) -> tuple[Row, dict]:
    runs = 4 if quick else 16
    best = {1: (float("inf"), float("nan"), float("nan")), 2: (float("inf"), 0.0, 0.0)}
    # 1 and 2 workers in turn: this machine's pace drifts over tens of seconds, and in turn
    # neither count gets only the slow stretch
    for _ in range(1 if quick or (duration is not None and duration >= LONG) else REPEATS):
        for workers in (1, 2):
            best[workers] = min(best[workers], sweep_wall(engine, workers, quick, duration, 1))
    (t1, pace1, p1), (t2, pace2, p2) = best[1], best[2]
    eff, steady, whole = t1 / (2.0 * t2), pace2 / (2.0 * pace1), p1 / (2.0 * p2)
    raw = {"runs": runs, "wall_1_worker_s": t1, "wall_2_workers_s": t2, "efficiency": eff,
           "runs_per_s_after_first_1_worker": pace1, "runs_per_s_after_first_2_workers": pace2,
           "steady_efficiency": steady, "process_1_worker_s": p1, "process_2_workers_s": p2,
           "process_efficiency": whole}
    return Row(name, runs / t2, "runs/s", "1 worker, runs/s", runs / t1,
               f"ratio >= {2 * TARGET:g} ({TARGET:.0%} efficiency)", check(eff, ">=", TARGET),
               note=f"efficiency {eff:.1%}; from the first run's end: {steady:.1%}; whole "
                    f"processes: {whole:.1%}", raw=raw), raw


def sweep_rows(quick: bool) -> tuple[list[Row], list[Skipped], dict]:
    """A row per engine: runs/s with 2 workers against 1 worker, measured here; and (not with
    ``quick``) the local engine on the same grid with runs of ``LONG`` seconds."""
    rows: list[Row] = []
    skipped: list[Skipped] = []
    raw: dict = {"machine_efficiency_before": machine_efficiency(SPIN // (10 if quick else 1))}
    size = "2 x 2, 1 seed, 2 s" if quick else "2 x 2 x 4 seeds"
    for engine in ("local", "dask"):
        name = f"sweep, {engine} engine, paper-fig3 {size}: 2 workers"
        if engine == "dask":
            try:
                import distributed  # noqa: F401
            except ImportError:
                skipped.append(Skipped(name, "dask.distributed not installed"))
                continue
        row, raw[engine] = _row(name, engine, quick, None)
        rows.append(row)
    if not quick:
        name = f"sweep, local engine, paper-fig3 {size}, {LONG:g} s runs: 2 workers"
        row, raw["local_long"] = _row(name, "local", quick, LONG)
        rows.append(row)
    raw["machine_efficiency_after"] = machine_efficiency(SPIN // (10 if quick else 1))
    return rows, skipped, raw


if __name__ == "__main__":  # one sweep, timed, in this fresh process: sweep_wall's child
    _ready()
    _engine, _workers, _size, _duration = sys.argv[1:5]
    print(json.dumps(_sweep_here(_engine, int(_workers), _size == "quick",
                                 float(_duration) if _duration else None)))
