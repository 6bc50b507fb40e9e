"""``skyflock launch`` with 16 and with 32 agent processes at 100 Hz for 60 s
(scenarios/bench-launch16.toml, bench-launch32.toml; ``--quick``: the first, 4 agents, 3 s).

Each agent is its own interpreter with its own participant, in real time. The
figures come from the launch's merged ``metrics.json``: DDS deadline misses
(Cyclone's requested-deadline-missed count of every reader; with 16 agents, 240 links),
the links that carried samples (with neighbourhoods by cell, far fewer than every follower
hearing every vehicle), late ticks (a control tick that started a period
or more late), CPU time per agent, and the p99 age of the samples used.

:func:`wake_rows` measures what bounds an agent's tick on a given machine: the same
piece of a tick's work (an agent's receive step on 15 taken states) run right after
a sleep of one control period, as each tick runs, and back to back.
"""

from __future__ import annotations

import glob
import json
import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np

from .common import Row, check

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
SCENARIO = SCENARIOS / "bench-launch16.toml"
SCENARIO32 = SCENARIOS / "bench-launch32.toml"
QUICK = ["followers=3", "duration=3", "formation.radius=3", "initial.radius=7"]


def launch_rows(quick: bool, out: Path, scenario: Path = SCENARIO) -> tuple[list[Row], dict]:
    """The rows of one launch of ``scenario`` (with ``quick``: 4 agents for 3 s)."""
    run_dir = out / scenario.stem.replace("bench-", "")
    if run_dir.exists():
        shutil.rmtree(run_dir)
    cmd = [sys.executable, "-m", "skyflock", "launch", str(scenario), "--out", str(run_dir),
           "--no-plots"]
    for o in QUICK if quick else []:
        cmd += ["--set", o]
    steal0 = _steal_seconds()
    proc = subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True)
    steal = _steal_seconds() - steal0
    if not (run_dir / "metrics.json").exists():
        raise RuntimeError(f"skyflock launch wrote no metrics (exit {proc.returncode}): "
                           f"{proc.stderr.strip()[-300:]}")
    m = json.loads((run_dir / "metrics.json").read_text())
    comm, sc = m["comms"], m["scenario"]
    agents, duration = sc["followers"] + 1, float(sc["duration"])
    every = agents * (agents - 1) - (agents - 1)  # every follower hearing every other vehicle
    heard = sum(1 for ls in comm["links"].values() if ls["received"])
    cells = sc["dds"].get("neighbourhood") == "cells"
    # by cell, the links a follower has are those of the cells around it
    expected = (comm["received"] + comm["lost"] if cells
                else every * duration * sc["control"]["outer_rate"])
    cpu = [float(v) for v in comm["cpu_time"].values() if v is not None]
    cpu_share = sum(cpu) / len(cpu) / duration if cpu else float("nan")
    misses = int(comm["deadline_misses"])
    dds_missed = int(comm.get("dds_deadline_missed", 0))
    raw = {"agents": agents, "duration": duration, "exit_status": m["exit_status"],
           "launch_exit_code": proc.returncode, "simulated_time": m.get("simulated_time"),
           "agents_reporting_cpu": len(cpu), "agent_exit_codes": comm.get("agent_exit_codes"),
           "deadline_misses": misses, "dds_deadline_missed": dds_missed,
           "tick_profile": comm.get("tick_profile"),
           "main_thread_cpu_time": comm.get("main_thread_cpu_time"),
           "dds_events": comm.get("dds_events", {}),
           "late_ticks": comm["late_ticks"], "cpu_time": comm["cpu_time"],
           "sample_age_p99": comm["sample_age_p99"],
           "delivered_fraction": comm["delivered_fraction"],
           "write_timeouts": comm.get("write_timeouts")}
    period = 1.0 / sc["control"]["outer_rate"]
    stalls, worst = swarm_stalls(run_dir / "agents", period)
    raw.update(steal_seconds=steal, swarm_stalls=stalls, worst_lateness_outside_stalls=worst)
    how = ", neighbourhoods by cell" if cells else ""
    raw.update(links_heard=heard, cell_moves=comm.get("cell_moves"))
    rows = [
        Row(f"launch, {agents} agent processes{how}, 100 Hz, {duration:g} s: deadline misses "
            "(Cyclone's requested-deadline-missed count, every reader, in flight)", dds_missed,
            "misses", "samples received" if cells else "samples expected", expected, "== 0",
            check(dds_missed, "<=", 0)),
        Row(f"launch, {agents} agents{how}: links that carried samples", heard, "links",
            "every follower hearing every vehicle", every),
        Row(f"launch, {agents} agents: reception gaps > 20 ms seen at the control ticks", misses,
            "gaps", "samples expected", expected),
        Row(f"launch, {agents} agents: late ticks (all agents)", comm["late_ticks"], "ticks",
            "ticks flown", agents * duration / period),
        Row(f"launch, {agents} agents: sample age p99", 1e3 * comm["sample_age_p99"], "ms",
            "control period", 1e3 * period, "", None),
        Row(f"launch, {agents} agents: agents that flew to the end (exit 0)",
            sum(1 for c in (comm.get("agent_exit_codes") or {}).values() if c == 0), "agents",
            "agents launched", agents),
    ]
    rows += [
        Row(f"launch, {agents} agents: swarm-wide stalls (half the agents or more a period "
            "late in the same tick)", stalls, "ticks", "ticks of the run",
            duration / period),
        Row(f"launch, {agents} agents: latest tick start outside those stalls", 1e3 * worst, "ms",
            "control period", 1e3 * period),
        Row(f"launch, {agents} agents: CPU time the hypervisor took from this machine during "
            "the launch (steal, /proc/stat)", steal, "CPU-s", "CPU-s of the launch's wall time",
            agents and (m.get("wall_time") or float("nan")) * (os.cpu_count() or 1)),
    ]
    if cpu:  # agents the launcher had to kill report no CPU time
        rows.insert(2, Row(f"launch, {agents} agents: CPU per agent ({len(cpu)} of {agents} "
                           "reported)", cpu_share, "of one core", "one core", 1.0))
    return rows, raw


def _steal_seconds() -> float:
    """CPU time stolen from this (virtual) machine so far, all CPUs [s] (0 off Linux)."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
    except OSError:
        return 0.0
    return int(fields[8]) / os.sysconf("SC_CLK_TCK") if len(fields) > 8 else 0.0


def swarm_stalls(agents_dir: Path, period: float) -> tuple[int, float]:
    """Moments at which half the agents or more were a period or more late within the same
    two periods of wall time (the whole machine paused), and the latest tick start [s]
    away from those moments (five periods either side left out: the agents catch up). An
    agent the launcher had to kill may have left no readable record: it is left out."""
    start = json.loads((agents_dir / "start.json").read_text())["start_at"]
    agents = []
    for f in sorted(glob.glob(str(agents_dir / "vehicle-*.npz"))):
        try:
            d = np.load(f)
        except (OSError, ValueError, zipfile.BadZipFile):
            continue
        lateness = d["wall"] - d["times"] - start
        lateness -= np.median(lateness)  # the vehicle's phase in the period
        agents.append((np.floor((d["wall"] - start) / period).astype(np.int64), lateness))
    slots = int(max(s.max() for s, _ in agents)) + 2
    late_agents = np.zeros(slots, np.int64)
    for slot, lateness in agents:
        hit = np.zeros(slots, bool)
        for shift in (0, 1):  # a late tick counts in its own slot and the next
            hit[np.clip(slot[lateness >= period] + shift, 0, slots - 1)] = True
        late_agents += hit
    stalled = late_agents >= len(agents) / 2
    starts = np.flatnonzero(stalled & ~np.r_[False, stalled[:-1]])  # one count per pause
    near = np.convolve(stalled, np.ones(11), "same") > 0
    worst = max((float(lat[~near[np.clip(slot, 0, slots - 1)]].max(initial=-np.inf))
                 for slot, lat in agents), default=float("nan"))
    return len(starts), worst


def wake_rows(quick: bool) -> tuple[list[Row], dict]:
    """The receive step's time right after a 10 ms sleep against back to back, same run."""
    from skyflock.comms.cvehicle import VEHICLE_C_DTYPE
    from skyflock.comms.links import LinkTable
    from skyflock.comms.validate import SampleValidator

    rows = np.zeros(15, VEHICLE_C_DTYPE)
    rows["vehicle_id"], rows["role"], rows["values"][:, 2] = np.arange(1, 16), 1, 5.0
    writers = np.arange(1, 16, dtype=np.uint64)
    n = 100 if quick else 1000
    times = {}
    for pause in (0.0, 0.01):
        v, links = SampleValidator(16, own_id=0), LinkTable(16, 0.02)
        known, stamps = np.zeros((16, 9)), np.zeros(16)
        took = []
        for k in range(n + 20):
            rows["seq"] = k + 1
            if pause:
                time.sleep(pause)
            t0 = time.perf_counter()
            v.check_and_keep(rows, writers, 1.0, links, 0.0, known, stamps)
            took.append(time.perf_counter() - t0)
        times[pause] = float(np.median(took[20:])) * 1e6
    raw = {"back_to_back_us": times[0.0], "after_sleep_us": times[0.01], "repeats": n}
    return [Row("an agent's receive step on 15 states (validation, link table and known "
                "states: one compiled call), right after a 10 ms sleep (median)", times[0.01],
                "us", "the same, back to back (same run)", times[0.0])], raw
