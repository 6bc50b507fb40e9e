"""``skyflock launch``: every vehicle as its own OS process, then one set of outputs.

The launcher picks a discovery tag and a common start time, starts
``skyflock agent`` for the leader and each follower with ``subprocess``
(a fresh interpreter: spawn, never fork, so no DDS state is inherited),
waits for them, forwards SIGINT/SIGTERM as SIGTERM (agents then write what
they recorded and leave), and merges their records into the same
``metrics.json``, ``timeseries.csv`` and figures as an in-process run.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from .. import signals
from ..comms.ages import AgeHistogram
from ..comms.config import new_tag
from ..control import analyse
from ..metrics.geometry import radius_errors
from ..scenarios.model import Scenario
from ..sim.result import AgentSeries, Result
from .records import load_records, min_separation

READY_WAIT = 120.0  # [s] at most this long for every agent to be ready (imports, JIT, DDS)
START_MARGIN = 1.0  # [s] from the last agent ready to the common start: discovery
START_FILE = "start.json"  # where the launcher writes the common start for the agents
GRACE = 15.0  # [s] agents get this long to finish after their duration or a SIGTERM


class LabHost(Protocol):
    """One host of a lab that an agent runs on (``experiments.netlab.Host``).

    Declared here, with :class:`Lab`, so that launching needs nothing from experiments above.
    """

    @property
    def netns(self) -> str: ...  # the host's network namespace

    @property
    def interface(self) -> str: ...  # its network interface, inside that namespace

    def prefix(self) -> list[str]: ...  # the command prefix that runs a program on the host


class Lab(Protocol):
    """Private hosts for the vehicles, one each (``experiments.netlab.NetLab``)."""

    @property
    def hosts(self) -> Sequence[LabHost]: ...  # host k runs vehicle k

    def peers(self, k: int) -> Sequence[str]: ...  # host k's DDS unicast discovery peers


@dataclass(frozen=True)
class Action:
    """Something done to one agent process during a launch, at a sim time."""

    at: float  # [s] sim time (wall time since the common start)
    vid: int
    kind: str  # "kill" (SIGKILL: no goodbye, no flush) | "start" (a new process, same id)


def warm_kernels(s: Scenario) -> None:
    """Compile (or load) the agents' Numba kernels once here, so the agents find them in the
    cache: otherwise each compiles them at once (about 7 s alone, far longer side by side).
    An agent calls it too, before its first tick, to load them from the cache: every call
    below has the argument types of the agent's own call."""
    from ..jit import compiling_once

    with compiling_once():
        _warm(s)


def _warm(s: Scenario) -> None:
    """The calls of :func:`warm_kernels`."""
    from ..comms.contracts import SwarmView
    from ..comms.cvehicle import VEHICLE_C_DTYPE
    from ..comms.links import LinkTable
    from ..comms.validate import SampleValidator
    from ..sim.inner_loop import InnerLoop, attitude_errors, l1_terms
    from ..sim.outer_loop import (
        FollowerGuard,
        follower_acceleration_of,
        leader_acceleration_of,
        outer_params,
        user_formation_law,
        user_position_law,
    )
    from ..sim.plugins import loops_for
    from ..sim.setup import build_trajectory, initial_state
    from . import flight

    full = initial_state(s, build_trajectory(s.leader, s.trajectory_params))
    st = full[1:2].copy()
    inner = InnerLoop(s, st)
    prm = outer_params(s)
    guard = FollowerGuard(prm, 1)
    view = SwarmView(leader_position=full[None, 0, 0:3], leader_velocity=np.zeros((1, 3)),
                     leader_acceleration=np.zeros((1, 3)), leader_age=np.zeros(1),
                     leader_fresh=np.ones(1, bool), peer_position=full[None, 1:, 0:3],
                     peer_velocity=full[None, 1:, 3:6], peer_age=np.zeros((1, s.followers)))
    guard.update(st[:, 0:3], view.leader_age)
    commands, user = loops_for(s).follower_commands, user_formation_law(s)[1]
    inner.set_acceleration(st, follower_acceleration_of(prm, st, view, guard, 1, commands, user))
    leader_acceleration_of(prm, full[0:1], (full[0, 0:3], full[0, 3:6], full[0, 3:6]),
                           loops_for(s).leader_command, user_position_law(s)[1])
    _, info = inner.run(st.copy(), 1)
    one = np.zeros((1, 1))  # the agents' record terms
    attitude_errors(st, inner.euler_des, 0, one)
    l1_terms(inner.params, info.first_x_tilde, info.first_theta_hat, info.first_sigma_hat,
             info.first_sigma, 0, one, one.copy())
    # the receive path: one taken sample through the validator and the link table
    rows = np.zeros(1, VEHICLE_C_DTYPE)
    rows["seq"], rows["values"][0, 0:6], rows["values"][0, 9:15] = 1, full[0, 0:6], full[0, 6:12]
    SampleValidator(s.vehicles, own_id=1).check_batch(rows, 0.0, np.ones(1, np.uint64))
    table = LinkTable(s.vehicles, 0.02)
    SampleValidator(s.vehicles, own_id=1).check_and_keep(
        rows, np.ones(1, np.uint64), 0.0, table, 0.0, np.zeros((s.vehicles, 9)),
        np.zeros(s.vehicles))
    table.record(rows["vehicle_id"], rows["seq"], rows["stamp"], 0.0, np.ones(1, bool))
    table.record_and_keep(np.ones(1, bool), rows, 0.0, 0.0, np.zeros((s.vehicles, 9)),
                          np.zeros(s.vehicles))
    flight.warm(s)  # the whole tick in one compiled loop


@dataclass(frozen=True)
class AgentLine:
    """What every agent of a launch is started with: the scenario as the user named it, the
    overrides, the swarm's discovery tag and the agents' folder."""

    source: str
    overrides: Sequence[str]
    tag: str
    out: Path


def agent_command(line: AgentLine, vid: int, start_at: float | None, interface: str,
                  peers: Sequence[str] | None = None, join: bool = False) -> list[str]:
    """``skyflock agent`` for vehicle ``vid``: at ``start_at`` (UNIX time; None: when the
    launcher says), on ``interface`` with these discovery ``peers``, ``join``-ing a running
    swarm."""
    cmd = [sys.executable, "-m", "skyflock", "agent", line.source, "--id", str(vid), "--tag",
           line.tag, "--out", str(line.out), "--interface", interface]
    cmd += ["--start-at", f"{start_at:.6f}"] if start_at is not None else ["--start-when-ready"]
    if peers is not None:
        cmd += ["--peers", ",".join(peers)]
    if join:
        cmd.append("--join")
    for o in line.overrides:
        cmd += ["--set", o]
    return cmd


# long: start, watch (actions, lab hosts, the sampler) and collect one process per vehicle in
# the order a launch happens; merging the records is _merge's
def launch(s: Scenario, source: str, overrides: Sequence[str], out: Path,
           interface: str = "lo", lab: Lab | None = None,
           actions: Sequence[Action] = (),
           watch: Callable[[Mapping[int, subprocess.Popen]], None] | None = None) -> Result:
    """Run the swarm as separate processes and return the merged result.

    With ``lab``, vehicle k runs on lab host k (its own network namespace,
    interface and address; the other hosts are its discovery peers).
    ``actions`` kill or (re)start agents at given sim times; their wall
    times are returned in ``comm["actions"]``. ``watch`` is called with the live
    processes about every 20 ms while the swarm flies (e.g. to sample their CPU and RSS).
    """
    agents_dir = out / "agents"
    agents_dir.mkdir(parents=True, exist_ok=True)
    for stale in [*agents_dir.glob("vehicle-*"), agents_dir / START_FILE]:
        stale.unlink(missing_ok=True)  # records of an earlier launch into this folder
    if lab is not None and len(lab.hosts) < s.vehicles:
        raise ValueError(f"lab: {len(lab.hosts)} hosts for {s.vehicles} vehicles")
    warm_kernels(s)
    tag = new_tag()
    start_at: float | None = None  # set once every agent is ready
    procs: dict[int, subprocess.Popen] = {}
    history: list[subprocess.Popen] = []
    logs = []

    def start(vid: int, join: bool = False) -> None:
        log = open(agents_dir / f"vehicle-{vid}.log", "a")  # noqa: SIM115 (closed below)
        logs.append(log)
        line = AgentLine(source, overrides, tag, agents_dir)
        if lab is None:
            cmd = agent_command(line, vid, start_at, interface, join=join)
        else:
            h = lab.hosts[vid]
            cmd = [*h.prefix(), *agent_command(line, vid, start_at, h.interface, lab.peers(vid),
                                               join)]
        procs[vid] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL)
        history.append(procs[vid])

    early = signals.requested()  # a stop that came before the launch began
    interrupted: list[int] = [early.signum] if early is not None else []

    def _forward(signum, frame) -> None:
        if not interrupted:
            signals.request(signum)
        interrupted.append(signum)
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)

    old = {sig: signal.signal(sig, _forward) for sig in signals.STOP_SIGNALS}
    t_wall = time.perf_counter()
    pending = sorted(actions, key=lambda a: a.at)
    done: list[dict] = []
    try:
        for vid in range(s.vehicles):
            start(vid)
        # the common start: once every agent has its participant and compiled loop (or one
        # has died, or READY_WAIT passed), with START_MARGIN for discovery to finish
        ready_by = time.time() + READY_WAIT
        while time.time() < ready_by and not interrupted:
            if all((agents_dir / f"vehicle-{v}.ready").exists() for v in range(s.vehicles)):
                break
            if any(p.poll() is not None for p in procs.values()):
                break
            time.sleep(0.02)
        start_at = time.time() + START_MARGIN
        tmp = agents_dir / "start.tmp"
        tmp.write_text(json.dumps({"start_at": start_at}))
        tmp.replace(agents_dir / START_FILE)
        shown_tag = None if s.ros2.shares_domain(s.dds.domain_id) else tag  # agents drop it
        (out / "launch.json").write_text(json.dumps(
            {"tag": shown_tag, "domain_id": s.dds.domain_id, "start_at": start_at,
             "vehicles": s.vehicles, "interface": interface,
             "netns": [h.netns for h in lab.hosts] if lab is not None else None}))
        deadline = start_at + s.duration + GRACE
        while pending or any(p.poll() is None for p in procs.values()):
            now = time.time()
            while pending and not interrupted and now >= start_at + pending[0].at:
                a = pending.pop(0)
                if a.kind == "kill":
                    procs[a.vid].kill()
                else:
                    start(a.vid, join=True)
                done.append({"at": a.at, "vid": a.vid, "kind": a.kind, "wall": time.time()})
            if watch is not None:
                watch(procs)
            if now > deadline + (GRACE if interrupted else 0.0):
                pending.clear()
                for p in procs.values():
                    if p.poll() is None:
                        p.kill()
            time.sleep(0.02)
        for p in history:
            p.wait()
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
        for log in logs:
            log.close()
    res = merge(s, agents_dir, time.perf_counter() - t_wall)
    if interrupted:
        name = signal.Signals(interrupted[0]).name
        t_end = res.times[-1] if len(res.times) else 0.0
        res.exit_status = f"interrupted by {name} at t={t_end:.2f} s"
    res.comm["agent_exit_codes"] = {vid: p.returncode for vid, p in procs.items()}
    res.comm["actions"] = done
    res.comm["start_at"] = start_at
    return res


def merge(s: Scenario, agents_dir: Path, wall: float, whole: bool = False) -> Result:
    """The agents' records as one Result, every process life placed at its ticks
    (missing data: NaN), cut after the last tick that every vehicle recorded (its
    ``agents`` keep the leader ids, modes and wall clocks of every tick, for run.mcap);
    ``whole``: not cut (a vehicle killed for good has NaN to the end)."""
    nf = s.followers
    rec = load_records(s, agents_dir)
    stats = rec.stats
    complete = np.all(np.isfinite(rec.states[:, :, 0]), axis=1)
    last = int(np.flatnonzero(complete)[-1]) + 1 if np.any(complete) else 0
    last = len(rec.times) if whole else last
    sl = slice(0, last)
    rad = np.array([radius_errors(x, s.formation, s.formation_params)
                    for x in rec.states[sl]]).reshape(last, nf)
    sep = np.array([min_separation(x[1:, 0:3]) for x in rec.states[sl]])
    statuses = {vid: st.get("status", "?") for vid, st in stats.items()}
    missing = [vid for vid in range(s.vehicles) if vid not in rec.lives]
    if missing:
        exit_status = f"incomplete: no record from vehicle(s) {missing}"
    elif all(v == "completed" for v in statuses.values()):
        exit_status = "completed"
    else:
        bad = {k: v for k, v in statuses.items() if v != "completed"}
        exit_status = f"agents ended early: {bad}"
    q = s.vehicle
    analysis = analyse(s.l1, q, q.inertia, q.inertia * (1.0 + s.uncertainty.inertia))
    return Result(
        scenario=s, times=rec.times[sl], states=rec.states[sl], reference=rec.reference[sl],
        modes=rec.modes[sl], radius_error=rad, prediction_error=rec.prediction_error[sl],
        lyapunov=rec.lyapunov[sl], attitude_error=rec.attitude_error[sl],
        separation=sep, leader_age=rec.leader_age[sl, 1:],
        min_separation_run=float(np.min(sep)) if len(sep) else math.inf,
        prediction_error_max=max((st.get("prediction_error_max", 0.0) for st in stats.values()),
                                 default=0.0),
        sigma_max=max((st.get("sigma_max", 0.0) for st in stats.values()), default=0.0),
        sigma_rate_max=max((st.get("sigma_rate_max", 0.0) for st in stats.values()), default=0.0),
        exit_status=exit_status,
        analysis=analysis if s.control.rate_controller == "l1" else None, wall_time=wall,
        comm=_merge_stats(s, stats), safety=_safety_stats(s, stats),
        agents=AgentSeries(rec.times, rec.wall, rec.leader_id, rec.modes),  # uncut
        battery=rec.battery[sl],
    )


def _safety_stats(s: Scenario, stats: dict) -> dict:
    """The separation filter's counters over every agent (formation.safety = "cbf")."""
    if s.formation.safety != "cbf":
        return {}
    return {"qp_residual_max": max((st.get("safety_residual_max", 0.0) for st in stats.values()),
                                   default=0.0),
            "conflicts": sum(st.get("safety_conflicts", 0) for st in stats.values())}


def _merge_stats(s: Scenario, stats: dict) -> dict:
    links: dict[str, dict] = {}
    rejected: dict[str, int] = {}  # reason -> samples, over every agent
    events: dict[str, int] = {}  # DDS status event -> count, over every agent
    ages = AgeHistogram()
    sent = received = lost = late = behind = ticks = timeouts = 0
    cpu: dict[str, float | None] = {}
    main_cpu: dict[str, float | None] = {}
    profile: dict[str, dict] = {}
    dds_missed = 0
    fs = 0.0
    for vid, st in stats.items():
        sent += st["sent"]
        late += st["late_ticks"]
        behind += st.get("behind_ticks", 0)
        ticks += st.get("ticks", 0)
        timeouts += st.get("write_timeouts", 0)
        cpu[str(vid)] = st["cpu_time"]
        main_cpu[str(vid)] = st.get("main_thread_cpu_time")
        dds_missed += st.get("dds_deadline_missed", 0)
        if st.get("tick_profile"):
            profile[str(vid)] = st["tick_profile"]
        fs += st["failsafe_time"]
        for k, v in st["rejected"].items():
            rejected[k] = rejected.get(k, 0) + v
        for k, v in st["dds_events"].items():
            events[k] = events.get(k, 0) + v
        for name, ls in st["links"].items():
            links[name] = ls
            received += ls["received"]
            lost += ls["lost"]
        for a in st["ages"].values():
            ages.merge(AgeHistogram.from_json(a))
    return {
        "transport": "dds", "mode": "distributed", "qos": s.dds.qos, "sent": sent,
        "received": received, "lost": lost,
        "delivered_fraction": received / (received + lost) if received + lost else None,
        "sample_age_p50": ages.percentile(50), "sample_age_p99": ages.percentile(99),
        "deadline_misses": sum(ls.get("deadline_misses", 0) for ls in links.values()),
        "dds_deadline_missed": dds_missed,
        "rejected": rejected, "dds_events": events, "late_ticks": late, "ticks": ticks,
        "late_tick_fraction": late / ticks if ticks else None, "behind_ticks": behind,
        "behind_tick_fraction": behind / ticks if ticks else None,
        "write_timeouts": timeouts, "cpu_time": cpu, "main_thread_cpu_time": main_cpu,
        "tick_profile": profile, "failsafe_time": fs, "links": links,
        "cell_moves": (sum(st.get("cell_moves") or 0 for st in stats.values())
                       if s.dds.neighbourhood == "cells" else None),
    }
