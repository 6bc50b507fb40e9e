"""An agent's records: what it flew, tick by tick, and how its ticks went.

:class:`Recorder` keeps the decimated time series of one vehicle in arrays sized
for the flight (state, mode, reference, prediction error, attitude error,
Lyapunov value, leader age, leader id, wall time of the tick; with energy.enabled the
battery's SoC, energy, power, voltage and current) and writes them,
with the statistics the agent hands it, as ``NAME.npz`` and ``NAME.json``: each
replaced in one rename, so a killed agent leaves its last complete set. A
running agent's checkpoints are written by a thread from copies, so the tick
after one is not late. :class:`TickProfile` sums the wall time of each part of
the control tick.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import numpy as np

from ..comms.links import LinkTable
from ..dynamics.battery import SAMPLE, SAMPLE_NAMES
from ..jit import entry
from ..scenarios.model import Scenario
from ..sim.inner_loop import InnerLoop, attitude_errors, l1_terms


class TickProfile:
    """Wall time of each part of the control tick, summed over the run (cheap to keep)."""

    # hand_back: with the compiled loop (distributed/flight.py), Python's work between its
    # calls (the counts, the readers' statuses, a move to another cell), checkpoints apart
    PARTS = ("publish", "receive", "command", "physics", "record", "checkpoint", "hand_back")

    def __init__(self) -> None:
        self.total = [0.0] * len(self.PARTS)
        self.ticks = 0

    def add(self, *clock: float) -> None:
        """One tick: the clock at the start and at the end of each part, in order."""
        for i in range(len(clock) - 1):
            self.total[i] += clock[i + 1] - clock[i]
        self.ticks += 1

    def summary(self) -> dict:
        """Mean microseconds per tick of each part."""
        n = max(self.ticks, 1)
        per_part = zip(self.PARTS, self.total, strict=True)
        return {"ticks": self.ticks, **{p: 1e6 * t / n for p, t in per_part}}


class Recorder:
    """The records of vehicle ``vid``: ``n`` rows at most, written to ``out``/``name``."""

    def __init__(self, s: Scenario, inner: InnerLoop, n: int, out: Path, name: str) -> None:
        self.inner, self.out, self.name = inner, out, name
        self.r = 0
        self.rec: dict[str, np.ndarray] = {  # one row per recorded tick
            "times": np.zeros(n), "states": np.zeros((n, 12)), "modes": np.zeros(n, np.int8),
            "reference": np.full((n, 3), np.nan), "prediction_error": np.zeros(n),
            "attitude_error": np.zeros(n), "lyapunov": np.zeros(n),
            "leader_age": np.full(n, np.nan), "wall": np.zeros(n),
            "leader_id": np.full(n, -1, np.int32),
        }
        if s.energy.enabled:  # SoC, energy, power, voltage, current (dynamics.battery)
            self.rec["battery"] = np.zeros((n, len(SAMPLE_NAMES)))
        self._writer: threading.Thread | None = None  # the checkpoint being written
        self._terms = (np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)))
        self._l1_terms: Any = None

    def record(self, t: float, state: np.ndarray, info, mode: int, wall: float,
               leader_age: float, leader_id: int, reference: np.ndarray | None) -> None:
        """One row: ``state`` (1, 12) before the step whose ``info`` the inner loop gave."""
        if self.r >= len(self.rec["times"]):
            return
        i, inner, rec = self.r, self.inner, self.rec
        rec["times"][i] = t
        rec["states"][i] = state[0]
        rec["modes"][i] = mode
        rec["wall"][i] = wall
        rec["leader_age"][i] = leader_age
        rec["leader_id"][i] = leader_id
        if reference is not None:
            rec["reference"][i] = reference
        att, pe, lyap = self._terms  # the lockstep records' compiled terms, one row
        attitude_errors(state, inner.euler_des, 0, att)
        args = (inner.params, info.first_x_tilde, info.first_theta_hat, info.first_sigma_hat,
                info.first_sigma, 0, pe, lyap)
        if self._l1_terms is None:  # the same types at every tick: Numba's dispatch once
            self._l1_terms = entry(l1_terms, *args)
        self._l1_terms(*args)
        rec["attitude_error"][i], rec["prediction_error"][i] = att[0, 0], pe[0, 0]
        rec["lyapunov"][i] = lyap[0, 0]
        if "battery" in rec:  # the sample of the step's first physics step
            rec["battery"][i] = inner.buffers.battery[0, SAMPLE]
        self.r += 1

    def write(self, stats: dict, table: LinkTable, sources: list[int], leader_links: dict,
              wait: bool = True) -> None:
        """The records so far and ``stats`` (with the link table's summaries added).

        ``wait=False`` (the checkpoints of a running agent): only copies are made here; a
        thread writes them. ``stats`` and ``leader_links`` must not change afterwards.
        """
        if self._writer is not None:
            self._writer.join()  # one checkpoint at a time, in order
            self._writer = None
        job = (self.out, self.name, {k: v[: self.r].copy() for k, v in self.rec.items()}, stats,
               table.copy(), list(sources), leader_links)
        if wait:
            _write_records(*job)
        else:
            self._writer = threading.Thread(target=_write_records, args=job, daemon=True)
            self._writer.start()


def _write_records(out: Path, name: str, rec: dict, stats: dict, table: LinkTable,
                   sources: list[int], leader_links: dict) -> None:
    """``name``.npz and ``name``.json in ``out``, each replaced in one rename."""
    out.mkdir(parents=True, exist_ok=True)
    base = out / name
    tmp = base.with_suffix(".tmp.npz")
    np.savez(tmp, **rec)
    tmp.replace(base.with_suffix(".npz"))
    vid = stats["vehicle"]
    stats = {**stats,
             "links": {f"{i}->{vid}": table.summary(i) for i in sources},
             "leader_links": {k: ls.summary() for k, ls in leader_links.items()},
             "ages": {str(i): table.histogram(i).to_json() for i in sources}}
    jtmp = base.with_suffix(".tmp.json")
    jtmp.write_text(json.dumps(stats))
    jtmp.replace(base.with_suffix(".json"))
