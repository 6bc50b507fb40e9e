"""Running a sweep: check everything, skip what a resumed folder holds, run the rest on an
engine, record each row as it finishes, and write the tables, summary and figures.

A folder holds one sweep: ``sweep.json`` (what was asked), ``rows.jsonl`` (the journal),
``sweep.csv``, ``sweep.parquet``, ``summary.md``, ``figures/`` and ``runs/NAME/metrics.json``.
"""

from __future__ import annotations

import json
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import signals
from ..outputs import OutputError, preload, prepare_out
from .sweep import (
    Job,
    SweepError,
    SweepSpec,
    check_spec,
    jobs,
    run_job,
    validate,
    warm_job,
)
from .sweep_engines import EngineConfig, JobFn, check_engine, results
from .sweep_summary import write_summary
from .sweep_tables import (
    append,
    columns,
    entry,
    flat,
    job_key,
    read_journal,
    row_key,
    start_journal,
    write_csv,
    write_parquet,
)

MANIFEST = "sweep.json"


@dataclass(frozen=True)
class SweepOutcome:
    """What a sweep did."""

    rows: list[dict[str, Any]]  # the table, one row per run, in the sweep's order
    ran: int  # runs finished by this command
    resumed: int  # rows kept from the folder's earlier sweep
    failed: int  # rows whose run failed
    stopped: signals.StopRequest | None  # the signal that stopped it, if one did
    parquet: bool  # sweep.parquet written (pyarrow installed)


def _manifest(spec: SweepSpec) -> dict[str, Any]:
    return {"scenario": spec.source, "overrides": list(spec.overrides),
            "grid": {a.key: list(a.texts) for a in spec.grid},
            "seeds": None if spec.seeds is None else list(spec.seeds), "seed_key": spec.seed_key}


def _resumed(out: Path, spec: SweepSpec, todo: Sequence[Job]) -> list[dict[str, Any]]:
    """The finished rows of ``out``'s earlier sweep that this one asks for again; refuses a
    folder that holds a sweep of another scenario or other ``--set`` overrides."""
    path = out / MANIFEST
    if not path.is_file():
        return []
    was = json.loads(path.read_text())
    now = _manifest(spec)
    for k, option in (("scenario", "SCENARIO"), ("overrides", "--set"), ("seed_key",
                                                                         "--seed-key")):
        if was.get(k) != now[k]:
            raise SweepError(f"--resume: {out} holds a sweep with {option} {was.get(k)!r}, not "
                             f"{now[k]!r}; resume it as it was, or choose another --out")
    wanted = {job_key(j) for j in todo}
    return [e for e in read_journal(out)
            if e.get("status") == "ok" and row_key(e["values"], e["seed"]) in wanted]


def prepare(spec: SweepSpec, cfg: EngineConfig, out: Path,
            resume: bool) -> tuple[list[Job], list[dict[str, Any]]]:
    """Every check before anything runs (one line each, :class:`SweepError`); the jobs left
    to run and the rows kept from a resumed folder. Starts the folder's journal."""
    check_spec(spec)
    check_engine(cfg)
    todo = jobs(spec, out)
    for w in validate(spec, todo):
        print(f"skyflock: warning: {w}", file=sys.stderr)
    try:
        prepare_out(out)
    except OutputError as exc:
        raise SweepError(str(exc)) from None
    kept = _resumed(out, spec, todo) if resume else []
    done = {row_key(e["values"], e["seed"]) for e in kept}
    start_journal(out, kept)
    (out / MANIFEST).write_text(json.dumps(_manifest(spec), indent=2) + "\n")
    return [j for j in todo if job_key(j) not in done], kept


def drive(cfg: EngineConfig, fn: JobFn, todo: Sequence[Job], out: Path,
          log: Callable[[str], None] = print,
          on_row: Callable[[list[dict[str, Any]]], None] | None = None,
          preload: Callable[[Job], None] | None = None) -> list[dict[str, Any]]:
    """Run ``todo`` on the engine (``preload``: see :func:`results`); each result goes into
    the journal as it arrives (then ``on_row`` gets the entries so far). Returns the new
    entries; stops on a stop signal."""
    new: list[dict[str, Any]] = []
    for job, result in results(cfg, fn, todo, preload):
        e = entry(job, result)
        append(out, e)
        new.append(e)
        what = result.get("exit_status") if result.get("status") == "ok" else result["error"]
        log(f"[{len(new)}/{len(todo)}] {job.label()}: {what} "
            f"({result.get('run_wall_time', float('nan')):.1f} s)")
        if on_row is not None:
            on_row(new)
    if (stop := signals.requested()) is not None:
        log(f"stopped by {stop.name} after {len(new)} of {len(todo)} runs; the rows that "
            "finished are kept")
    return new


def write_results(spec: SweepSpec, entries: Sequence[dict[str, Any]], out: Path,
                  plots: bool = True) -> tuple[list[dict[str, Any]], bool]:
    """sweep.csv, sweep.parquet, summary.md and the figures from the journal's ``entries``,
    in the sweep's order; returns the rows and whether the parquet file was written."""
    order = {job_key(j): j.index for j in jobs(spec, out)}
    ordered = sorted(entries, key=lambda e: order.get(row_key(e["values"], e["seed"]), 1 << 60))
    rows = [flat(e) for e in ordered]
    cols = columns(rows, spec.keys)
    write_csv(rows, cols, out / "sweep.csv")
    parquet = write_parquet(rows, cols, out / "sweep.parquet")
    seeds = [] if spec.seeds is None else [f"--seeds {len(spec.seeds)}"]
    heading = " ".join(["skyflock sweep", spec.source,
                        *(f"--grid {a.key}={','.join(a.texts)}" for a in spec.grid), *seeds,
                        *(f"--set {o}" for o in spec.overrides)])
    write_summary(rows, cols, spec.keys, out, heading, plots and bool(rows))
    return rows, parquet


def run_sweep(spec: SweepSpec, cfg: EngineConfig, out: Path, resume: bool = False,
              plots: bool = True, log: Callable[[str], None] = print,
              fn: JobFn = run_job) -> SweepOutcome:
    """The whole sweep: :func:`prepare`, :func:`drive`, :func:`write_results`."""
    todo, kept = prepare(spec, cfg, out, resume)
    if kept:
        log(f"resuming: {len(kept)} finished rows kept, {len(todo)} runs left")
    imports: list[threading.Thread | None] = []

    def first_row(new: list[dict[str, Any]]) -> None:
        # the tables' and figures' imports while the runs go on: from the first row, when a
        # forked pool's workers are all started (no thread may run while it forks)
        if not imports:
            imports.append(preload(plots=plots, arrow=True))

    new = drive(cfg, fn, todo, out, log, first_row, warm_job if fn is run_job else None)
    if imports and imports[0] is not None:
        imports[0].join()
    rows, parquet = write_results(spec, [*kept, *new], out, plots)
    failed = sum(r["status"] != "ok" for r in rows)
    return SweepOutcome(rows, len(new), len(kept), failed, signals.requested(), parquet)
