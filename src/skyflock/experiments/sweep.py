"""``skyflock sweep``: one scenario over a grid of overrides and seeds, a run per cell and seed.

A sweep is data (:class:`SweepSpec`): the scenario, the ``--set`` overrides every run gets,
the grid (:class:`GridAxis`, one per ``--grid KEY=V1,V2,...``) and the seeds. It expands into
:class:`Job` records, one per grid cell and seed, each carrying the whole override list of
that run, in this order: the ``--set`` overrides, the cell's grid values, then the seed. A job
is the same run as ``skyflock run SCENARIO --set ...`` with that list: :func:`run_job` loads
the scenario the same way, flies it with the same runner and summarises it into the same
``metrics.json``.

Every job's scenario is loaded and checked (:func:`validate`) before any run starts; a run
that fails later (a user law raising, say) is a row with its error, not a stopped sweep.
"""

from __future__ import annotations

import itertools
import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..scenarios import ScenarioError, load, parse_override

SEED_KEY = "seed"  # what --seeds N varies by default: the scenario's top-level seed
RUN_MODE = "run"  # the loader's mode: the checks of `skyflock run`


class SweepError(ValueError):
    """A sweep that cannot run as asked; the message is one line naming the option."""


@dataclass(frozen=True)
class GridAxis:
    """One ``--grid KEY=V1,V2,...``: a scenario key and its values as typed."""

    key: str
    texts: tuple[str, ...]  # each value as on the command line (TOML, or a bare string)

    @property
    def values(self) -> tuple[Any, ...]:
        """The values as the loader reads them (``3`` -> 3, ``"a"`` -> 'a', ``[1, 2]``)."""
        return tuple(parse_override(f"{self.key}={t}")[1] for t in self.texts)

    def override(self, i: int) -> str:
        return f"{self.key}={self.texts[i]}"


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep runs."""

    source: str  # a built-in scenario name or a TOML path
    grid: tuple[GridAxis, ...] = ()
    overrides: tuple[str, ...] = ()  # --set KEY=VALUE of every run
    seeds: tuple[int, ...] | None = None  # None: the scenario's own seed, once
    seed_key: str = SEED_KEY  # the scenario key the seeds go into
    mode: str = RUN_MODE  # the loader's mode ("run", or "distributed" for launches)

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(a.key for a in self.grid)


@dataclass(frozen=True)
class Job:
    """One run of a sweep: a grid cell with one seed."""

    index: int  # position in the sweep (cell-major, seeds innermost)
    source: str
    overrides: tuple[str, ...]  # every override of the run: --set, the cell, the seed
    values: tuple[tuple[str, Any], ...]  # the swept keys and this cell's values
    seed: int | None  # None: the scenario's own
    out: str  # this run's folder (its metrics.json)

    def label(self) -> str:
        """``formation.radius=3 followers=4 seed=1`` (the seed only when the sweep sets it)."""
        parts = [f"{k}={_text(v)}" for k, v in self.values]
        if self.seed is not None:
            parts.append(f"seed={self.seed}")
        return " ".join(parts) or "(scenario as it is)"


def _text(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def split_values(text: str) -> list[str]:
    """``3,4.5,[1,2],"a,b"`` -> ['3', '4.5', '[1,2]', '"a,b"']: commas inside brackets or
    quotes belong to the value."""
    out: list[str] = []
    cur: list[str] = []
    depth, quote = 0, ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    out.append("".join(cur).strip())
    return out


def parse_grid(text: str) -> GridAxis:
    """``KEY=V1,V2,...`` -> :class:`GridAxis`; a missing key or value is a :class:`SweepError`."""
    key, eq, raw = text.partition("=")
    key = key.strip()
    texts = tuple(split_values(raw)) if eq else ()
    if not key or not texts or any(not t for t in texts):
        raise SweepError(f"--grid {text!r}: expected KEY=V1,V2,... (a scenario key and "
                         "comma-separated values)")
    if len(set(texts)) != len(texts):
        raise SweepError(f"--grid {key}: a value is given twice (got {raw!r})")
    return GridAxis(key, texts)


def check_spec(spec: SweepSpec) -> None:
    """The grid's keys are distinct and none is the seed key when seeds are swept."""
    seen: set[str] = set()
    for key in spec.keys:
        if key in seen:
            raise SweepError(f"--grid {key}: given twice; list all its values in one --grid")
        seen.add(key)
    if spec.seeds is not None and spec.seed_key in seen:
        raise SweepError(f"--grid {spec.seed_key}: the seed key is swept by --seeds; use one "
                         "or the other")
    if spec.seeds is not None and not spec.seeds:
        raise SweepError("--seeds: must be an integer >= 1 (got 0)")


def cells(spec: SweepSpec) -> list[tuple[int, ...]]:
    """Every grid cell as indices into its axes, the last axis fastest."""
    return list(itertools.product(*(range(len(a.texts)) for a in spec.grid)))


def jobs(spec: SweepSpec, out: Path) -> list[Job]:
    """Every run of the sweep: each cell with each seed, their runs' folders under ``out``."""
    seeds: Sequence[int | None] = spec.seeds if spec.seeds is not None else (None,)
    found: list[Job] = []
    for cell in cells(spec):
        ov = [a.override(i) for a, i in zip(spec.grid, cell, strict=True)]
        values = tuple((a.key, a.values[i]) for a, i in zip(spec.grid, cell, strict=True))
        for seed in seeds:
            extra = [] if seed is None else [f"{spec.seed_key}={seed}"]
            n = len(found)
            name = run_name(values, seed, n)
            found.append(Job(n, spec.source, (*spec.overrides, *ov, *extra), values, seed,
                             str(out / "runs" / name)))
    return found


def run_name(values: Sequence[tuple[str, Any]], seed: int | None, index: int) -> str:
    """A run's folder name: ``0003-formation.radius=3-followers=4-seed=1`` (safe characters)."""
    parts = [f"{k}={_text(v)}" for k, v in values]
    if seed is not None:
        parts.append(f"seed={seed}")
    raw = "-".join([f"{index:04d}", *parts])
    return "".join(c if c.isalnum() or c in "=.-_+" else "_" for c in raw)[:120]


def validate(spec: SweepSpec, todo: Sequence[Job]) -> list[str]:
    """Load every job's scenario as its run will (and check the leader's path can be flown):
    a refused key or value raises :class:`SweepError` naming it, before anything runs. Returns
    the loader's warnings, each once."""
    from ..sim.reach import check_reach
    from ..sim.setup import SetupError

    said: dict[str, None] = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _check_fixed(spec)
        for job in todo:
            try:
                check_reach(load(job.source, job.overrides, mode=spec.mode))
            except (ScenarioError, SetupError) as exc:
                raise SweepError(f"--grid {_cell_text(job)}: {exc}") from None
        said.update((str(w.message), None) for w in caught)
    return list(said)


def _check_fixed(spec: SweepSpec) -> None:
    """The scenario with --set alone, then each grid value alone: the error names its option."""
    try:
        load(spec.source, spec.overrides, mode=spec.mode)
    except ScenarioError as exc:
        raise SweepError(str(exc)) from None
    if spec.seeds:
        try:
            load(spec.source, [*spec.overrides, f"{spec.seed_key}={spec.seeds[0]}"],
                 mode=spec.mode)
        except ScenarioError as exc:
            raise SweepError(f"--seed-key {spec.seed_key}: {exc}") from None
    for a in spec.grid:
        for i in range(len(a.texts)):
            try:
                load(spec.source, [*spec.overrides, a.override(i)], mode=spec.mode)
            except ScenarioError as exc:
                raise SweepError(f"--grid {a.override(i)}: {exc}") from None


def _cell_text(job: Job) -> str:
    return ", ".join(f"{k}={_text(v)}" for k, v in job.values) or "(no grid)"


def scalar_metrics(m: dict[str, Any]) -> dict[str, Any]:
    """The scalar entries of a run's metrics (numbers, booleans, strings, null), and those of
    its tables of scalars as ``table.key`` (``comms.sample_age_p99``); the verdict, the
    scenario and the lists are left to the run's metrics.json."""
    out: dict[str, Any] = {}
    for k, v in m.items():
        if k in ("verdict", "scenario", "overrides", "comparison"):
            continue
        if v is None or isinstance(v, (bool, int, float, str)):
            out[k] = v
        elif isinstance(v, dict):
            out.update((f"{k}.{s}", x) for s, x in v.items()
                       if x is None or isinstance(x, (bool, int, float, str)))
    return out


def run_job(job: Job) -> dict[str, Any]:
    """Fly one job in this process, as ``skyflock run`` would, and write its metrics.json:
    the row's result (``status`` ok or failed, ``error``, ``run_wall_time`` [s] and the scalar
    metrics). Any exception of the run is the row's error."""
    from ..metrics.summary import summarize
    from ..outputs import json_ready, write_json
    from ..sim.runner import run

    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the sweep said them once, before it started
            res = run(load(job.source, job.overrides, mode=RUN_MODE))
        metrics = summarize(res)
        metrics["overrides"] = list(job.overrides)
        Path(job.out).mkdir(parents=True, exist_ok=True)
        write_json(Path(job.out) / "metrics.json", metrics)
        row = {"status": "ok", "error": ""} | scalar_metrics(json_ready(metrics))
    except Exception as exc:  # a failing cell is a row with its error, not a stopped sweep
        row = {"status": "failed", "error": f"{type(exc).__name__}: {exc}".splitlines()[0],
               "exit_status": "failed"}
    row["run_wall_time"] = time.perf_counter() - t0
    return row


def warm_job(job: Job) -> None:
    """Import what :func:`run_job` needs and load the compiled loop ``job``'s run flies, in
    this process: the workers a pool forks after it start with both. A scenario that cannot
    be set up here is left to its run, which makes it the row's error."""
    from ..metrics.summary import summarize  # noqa: F401 (imported for the workers)
    from ..sim.engine import warm

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            warm(load(job.source, job.overrides, mode=RUN_MODE))
    except Exception:  # the run reports it, as its row
        return


def failed_row(exc: BaseException, wall: float = math.nan) -> dict[str, Any]:
    """The result of a job whose worker never answered (it died, or the cluster lost it)."""
    msg = f"{type(exc).__name__}: {exc}".splitlines()[0] if str(exc) else type(exc).__name__
    return {"status": "failed", "error": msg, "exit_status": "failed", "run_wall_time": wall}
