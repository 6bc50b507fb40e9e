"""Where a sweep's jobs run: this process, a local process pool, or Dask.

Each engine takes the jobs and a job function (``fn(job) -> dict``, a module-level function
or a ``functools.partial`` of one, so that it pickles) and yields ``(job, result)`` as the
jobs finish, in whatever order they finish. Each stops yielding once a stop signal has been
requested (:mod:`skyflock.signals`): queued jobs are cancelled and running ones abandoned
(their workers ended), so the caller keeps exactly the rows that finished.

- ``inline``: one job after another in this process (the loss experiment's launches, which
  start processes of their own);
- ``local``: a :class:`concurrent.futures.ProcessPoolExecutor` of ``workers`` processes.
  Where it is safe (:func:`start_method`) they are forked once the sweep has imported the
  runner and loaded the first run's compiled loop (``preload``), so a worker starts in
  milliseconds instead of seconds (a fresh interpreter, the imports, the loop out of
  Numba's cache); elsewhere they are started with ``spawn``. The workers ignore SIGINT and
  SIGHUP, so a Ctrl-C in the terminal reaches the sweep, which stops them; each runs its
  physics on its share of the cores (one thread each when the workers are as many as the
  cores);
- ``dask``: :mod:`dask.distributed`, on a ``LocalCluster`` of ``workers`` processes (one
  thread each) listening on 127.0.0.1 only, without a dashboard, or on an existing cluster
  (``scheduler``, e.g. ``tcp://127.0.0.1:8786`` or one that dask-jobqueue started on SLURM).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent import futures as cf
from dataclasses import dataclass
from typing import Any

from .. import signals
from ..jit import cap_threads, fork_ready
from .sweep import Job, SweepError, failed_row

ENGINES = ("local", "dask")  # what the command line offers; "inline" is for the experiments
POLL = 0.2  # how often a waiting engine looks for a stop request [s]
DASK_CONNECT_TIMEOUT = "10s"  # to reach an existing scheduler

JobFn = Callable[[Job], dict[str, Any]]


@dataclass(frozen=True)
class EngineConfig:
    """Which engine, with how many workers (``local``, and ``dask`` on its own cluster)."""

    name: str = "local"  # local | dask | inline
    workers: int = 1  # worker processes
    scheduler: str | None = None  # dask only: an existing scheduler's address


def check_engine(cfg: EngineConfig) -> None:
    """One line (:class:`SweepError`) for an engine that cannot run as asked; for dask, also
    that it is installed."""
    if cfg.name not in (*ENGINES, "inline"):
        raise SweepError(f"--engine: choose one of {', '.join(ENGINES)} (got {cfg.name!r})")
    if cfg.workers < 1:
        raise SweepError(f"--workers: must be an integer >= 1 (got {cfg.workers})")
    if cfg.scheduler is not None and cfg.name != "dask":
        raise SweepError("--scheduler: needs --engine dask (it is the address of a Dask "
                         "scheduler)")
    if cfg.name == "dask":
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise SweepError("--engine dask: needs dask.distributed: pip install "
                             "'skyflock[sweep]'") from None


def results(cfg: EngineConfig, fn: JobFn, todo: Sequence[Job],
            preload: Callable[[Job], None] | None = None) -> Iterator[tuple[Job, dict]]:
    """``(job, result)`` of each job as it finishes, on the engine ``cfg`` names;
    ``preload(first job)`` readies this process before a local pool forks from it."""
    if not todo:
        return iter(())
    if cfg.name == "inline":
        return _inline(fn, todo)
    if cfg.name == "dask":
        return _dask(cfg, fn, todo)
    return _pool(cfg, fn, todo, preload)


def _inline(fn: JobFn, todo: Sequence[Job]) -> Iterator[tuple[Job, dict]]:
    for job in todo:
        if signals.requested() is not None:
            return
        yield job, fn(job)


def _worker_start(threads: int) -> None:
    """In each pool worker: leave SIGINT and SIGHUP to the sweep, which ends the workers, and
    step the physics on at most ``threads`` threads."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    cap_threads(threads)


def start_method() -> str:
    """``fork`` where it is safe, else ``spawn``: on Linux, with no other Python thread in
    this process, no DDS binding loaded (its participants' threads would not survive a fork)
    and Numba's threads on a fork-safe layer or not started."""
    alone = threading.active_count() == 1 and "cyclonedds" not in sys.modules
    if sys.platform.startswith("linux") and alone and fork_ready():
        return "fork"
    return "spawn"


def _pool(cfg: EngineConfig, fn: JobFn, todo: Sequence[Job],
          preload: Callable[[Job], None] | None) -> Iterator[tuple[Job, dict]]:
    workers = min(cfg.workers, len(todo))
    method = start_method()
    if method == "fork" and preload is not None:
        preload(todo[0])
    pool = cf.ProcessPoolExecutor(max_workers=workers,
                                  mp_context=multiprocessing.get_context(method),
                                  initializer=_worker_start,
                                  initargs=(max(1, (os.cpu_count() or 1) // workers),))
    running = {pool.submit(fn, job): job for job in todo}
    pending = set(running)
    try:
        while pending and signals.requested() is None:
            done, pending = cf.wait(pending, timeout=POLL, return_when=cf.FIRST_COMPLETED)
            for f in done:
                exc = f.exception()
                yield running[f], (failed_row(exc) if exc is not None else f.result())
    finally:
        _stop_pool(pool, bool(pending))


def _stop_pool(pool: cf.ProcessPoolExecutor, abandon: bool) -> None:
    """Shut the pool down; with jobs left (a stop signal), cancel them and end the workers.
    With none left the workers exit by themselves while the tables are written (the pool's
    own thread joins them)."""
    if not abandon:
        pool.shutdown(wait=False)
        return
    pool.shutdown(wait=False, cancel_futures=True)
    workers = multiprocessing.active_children()  # this process starts no others
    for p in workers:
        p.terminate()
    for p in workers:
        p.join(timeout=5.0)


def _dask_client(cfg: EngineConfig) -> tuple[Any, Any]:
    """(client, the LocalCluster it started or None)."""
    import logging

    from distributed import Client, LocalCluster

    if cfg.scheduler is not None:
        try:
            return Client(cfg.scheduler, timeout=DASK_CONNECT_TIMEOUT), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise SweepError(f"--scheduler: cannot reach {cfg.scheduler!r} ({exc})") from None
    # network safety: scheduler and workers on loopback only and no dashboard; the scheduler's
    # HTTP routes that remain (health, Prometheus metrics) on a free loopback port
    cluster = LocalCluster(n_workers=cfg.workers, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address=None,
                           worker_dashboard_address=None, silence_logs=logging.ERROR,
                           scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    return Client(cluster), cluster


def _dask(cfg: EngineConfig, fn: JobFn, todo: Sequence[Job]) -> Iterator[tuple[Job, dict]]:
    from distributed import wait

    client, cluster = _dask_client(cfg)
    # pure=False: every job a task of its own, under a fresh key (two sweeps on one
    # scheduler never share a result)
    running = {client.submit(fn, job, pure=False): job for job in todo}
    pending = set(running)
    try:
        while pending and signals.requested() is None:
            try:
                done, pending = wait(pending, timeout=POLL, return_when="FIRST_COMPLETED")
            except TimeoutError:
                continue
            for f in done:
                ok = f.status == "finished"
                yield running[f], (f.result() if ok else failed_row(f.exception()))
    finally:
        if pending:
            client.cancel(list(pending))
        client.close()
        if cluster is not None:
            cluster.close()
