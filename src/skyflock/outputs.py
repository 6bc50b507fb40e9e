"""What a run leaves on disk: metrics.json, timeseries.csv, run.mcap and the figures of a Result.

It sits above ``metrics`` and ``plots`` (it writes what they compute and draw) and below
``distributed``, ``experiments`` and the CLI, which all write a Result the same way.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import sys
import tempfile
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, NamedTuple

from .metrics.run_mcap import write_mcap
from .metrics.summary import summarize
from .metrics.timeseries import write_csv, write_parquet
from .scenarios.loader import resolve_timeseries
from .scenarios.model import Scenario
from .sim.result import Result
from .sim.setup import step_counts

# what a run writes into its folder; an earlier run's copies are removed before a run starts
# (other files in the folder are left alone)
RUN_FILES = ("metrics.json", "timeseries.csv", "timeseries.parquet", "run.mcap",
             "trajectories.png", "formation.png", "l1.png", "comparison.png", "links.png",
             "launch.json", "animation.mp4", "animation.gif")


class OutputError(ValueError):
    """The output folder cannot take a run's outputs; the message is one line."""


def prepare_out(out: Path, option: str = "--out") -> None:
    """Make ``out`` ready before anything runs: a folder (created) that can be written."""
    for place in (out, *out.parents):
        if place.exists() or place.is_symlink():
            if not place.is_dir():
                below = "" if place == out else f", so {str(out)!r} cannot be a folder below it"
                raise OutputError(f"{option}: {str(place)!r} is a file, not a folder{below}")
            break
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".skyflock-probe-"):
            pass
    except OSError as exc:
        raise OutputError(f"{option}: cannot write in {str(out)!r} "
                          f"({exc.strerror or exc})") from None


def remove_stale(out: Path) -> list[str]:
    """Remove what an earlier run wrote into ``out`` (:data:`RUN_FILES`); return their names."""
    removed = []
    for name in RUN_FILES:
        if (out / name).is_file():
            (out / name).unlink()
            removed.append(name)
    return removed


CSV_ROW_BYTES = 250  # a timeseries.csv row in flight: 18 values at 9 digits, 4 short ones
PARQUET_ROW_BYTES = 8 * 19 + 4 * 3  # a timeseries.parquet row before compression (at most)
# run.mcap per vehicle per sample written: its messages (compressed about 4:1), their uncompressed
# index entries, the markers (at most 10 Hz); measured 313 B at output.mcap_rate = 10 Hz,
# 285 B at 100 Hz (100 followers, 10 s: 3.2 MB and 28.8 MB)
MCAP_VEHICLE_SAMPLE_BYTES = 320
MCAP_VIEW_BYTES = 64  # the arrays run.mcap is cut from, per vehicle per sample (8 floats)
ANNOUNCE_BYTES = 2**30  # outputs (file or memory) above this are announced before the run


class OutputPlan(NamedTuple):
    """What a run will hold and write, estimated from its scenario before it starts."""

    samples: int  # records of the run
    file_bytes: int  # timeseries.csv or .parquet (0 with output.timeseries = "none")
    memory_bytes: int  # the records in memory, and the tables the files are written from
    mcap_bytes: int = 0  # run.mcap (0 when it is not written)


def writes_mcap(s: Scenario) -> bool:
    """run.mcap is written with output.mcap = true unless output.timeseries = "none" (the way
    to write no per-sample file at all)."""
    return s.output.mcap and s.output.timeseries != "none"


def series_kind(s: Scenario) -> str:
    """The time-series file ``s`` writes: "csv", "parquet" or "none" ("auto" resolved, for a
    scenario built without the loader, which resolves it)."""
    return resolve_timeseries(s).output.timeseries


def output_plan(s: Scenario) -> OutputPlan:
    _, steps, _, rec_div = step_counts(s)
    samples = (steps // rec_div + 1) * (1 + len(s.compare))
    n, nf = s.vehicles, s.followers
    record = 40 + 121 * n + 8 * nf  # bytes of one sample (sim.tick_loop.Records)
    row = {"csv": CSV_ROW_BYTES, "parquet": PARQUET_ROW_BYTES}.get(series_kind(s), 0)
    table = 22 * 8 * n if row else 0  # the float table one sample adds to the file's writer
    mcap = writes_mcap(s)
    # run.mcap holds the run's own samples at output.mcap_rate, not its comparisons'
    own = steps // rec_div // s.output.mcap_every() + 1
    return OutputPlan(samples, samples * n * row,
                      samples * (record + table) + (own * n * MCAP_VIEW_BYTES if mcap else 0),
                      own * n * MCAP_VEHICLE_SAMPLE_BYTES if mcap else 0)


def check_size(s: Scenario, out: Path) -> str | None:
    """A note to print before a big run (its sizes and the ways out), or None; raises
    :class:`OutputError` if the outputs cannot fit on the disk or in memory."""
    plan = output_plan(s)
    name = " and ".join(n for n, b in ((f"timeseries.{series_kind(s)}", plan.file_bytes),
                                       ("run.mcap", plan.mcap_bytes)) if b) or "the files"
    files = plan.file_bytes + plan.mcap_bytes
    if series_kind(s) == "parquet":
        _need_pyarrow()
    way_out = ("lower output.record_rate (--set output.record_rate=10 writes a tenth as "
               "much) or skip the files (--set output.timeseries=none; run.mcap alone: "
               "--set output.mcap=false)")
    free = shutil.disk_usage(out).free
    if files > free:
        raise OutputError(f"output.timeseries: {name} would be about "
                          f"{_size(files)}, more than the {_size(free)} free in "
                          f"{str(out)!r}; {way_out}")
    memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if plan.memory_bytes > memory:
        raise OutputError(f"output.record_rate: the run would hold about "
                          f"{_size(plan.memory_bytes)} of records, more than this machine's "
                          f"{_size(memory)} of memory; lower output.record_rate")
    if max(files, plan.memory_bytes) < ANNOUNCE_BYTES:
        return None
    return (f"this run records {plan.samples:,} samples of {s.vehicles} vehicles: about "
            f"{_size(files)} of {name} and {_size(plan.memory_bytes)} of "
            f"memory; to write less, {way_out}")


def _need_pyarrow() -> None:
    try:
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise OutputError("output.timeseries: 'parquet' needs pyarrow: pip install "
                          "'skyflock[parquet]' (or choose 'csv' or 'none')") from None


def _size(n: int) -> str:
    for unit, size in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n} B"


def write_json(path: Path, doc: dict[str, Any]) -> None:
    """Write ``doc`` as JSON atomically: a reader sees the old file or the new one, never a
    part (a checkpoint interrupted by SIGKILL leaves the previous one)."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(json_ready(doc), indent=2) + "\n")
    os.replace(tmp, path)


def write_checkpoint(res: Result, out: Path) -> None:
    """The metrics of a run still going: ``metrics.json`` with ``exit_status`` "running"."""
    metrics = summarize(res)
    write_json(out / "metrics.json", metrics)


def _lowest_priority() -> None:
    """On Linux, give the calling thread the lowest CPU priority (nice 19): it then runs on
    what the run leaves idle (the control-rate part of each tick is one thread) instead of
    holding back one of the run's physics threads, which every other one waits for at each
    tick's end. Elsewhere a thread has no priority of its own: nothing is changed."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)


def preload(plots: bool = True, arrow: bool = False) -> threading.Thread | None:
    """Import, in a thread started now, matplotlib for the figures (``plots``: about 0.5 s)
    and pyarrow's Parquet writer (``arrow``: 0.2 s; the writer hands it its columns without
    ``pyarrow.array``, which would import pandas too); None when neither is asked for.
    Called before a run, the imports go on beside the compiled simulation, which releases
    the GIL, at the lowest priority; the writers then find them done (mcap is imported where
    it is used)."""
    if not plots and not arrow:
        return None

    def imports() -> None:
        _lowest_priority()
        # an ImportError is raised again, with its message, where the file is written
        if plots:
            with contextlib.suppress(ImportError):
                from .plots import figures  # noqa: F401  (imports matplotlib)
        if arrow:
            with contextlib.suppress(ImportError):
                import pyarrow.parquet  # noqa: F401

    t = threading.Thread(target=imports, name="skyflock-preload", daemon=True)
    t.start()
    return t


def write_outputs(res: Result, out: str | Path, plots: bool = True,
                  overrides: Sequence[str] = ()) -> dict[str, Any]:
    """metrics.json, timeseries.csv or .parquet and run.mcap (unless output.timeseries is
    "none"; run.mcap unless output.mcap is false too) and (unless ``plots`` is False) the
    figures, in the folder ``out``. ``overrides``, the command line's ``--set`` values, are
    recorded in metrics.json (``overrides``) and shown in the figures' titles.

    The time series and run.mcap are written in two threads while this one draws the
    figures: the compiled CSV writer, pyarrow and zstd release the GIL, so where a core is
    free they are written beside the figures (docs/performance.md)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    metrics = summarize(res)
    metrics["overrides"] = list(overrides)
    write_json(out / "metrics.json", metrics)
    with ThreadPoolExecutor(max_workers=2, thread_name_prefix="skyflock-outputs") as pool:
        files = [pool.submit(write, res, out / name) for write, name in _file_writers(res)]
        if plots:
            # matplotlib is imported only when figures are asked for
            from .plots.figures import write_all

            write_all(res, out, overrides)
        for f in files:
            f.result()  # raises what the writer raised
    return metrics


def _file_writers(res: Result) -> list[tuple[Callable[[Result, Path], None], str]]:
    """The per-sample files of ``res``: (writer, file name) each."""
    kind = series_kind(res.scenario)
    writers: list[tuple[Callable[[Result, Path], None], str]] = []
    if kind == "csv":
        writers.append((write_csv, "timeseries.csv"))
    elif kind == "parquet":
        writers.append((write_parquet, "timeseries.parquet"))
    if writes_mcap(res.scenario):
        writers.append((write_mcap, "run.mcap"))
    return writers


def json_ready(v: Any) -> Any:
    """JSON has no inf/nan: write them as null (NumPy scalars as the Python ones they hold)."""
    if isinstance(v, dict):
        return {k: json_ready(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_ready(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "item"):
        return json_ready(v.item())
    return v
