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
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..comms.config import new_tag
from ..control import analyse
from ..metrics.geometry import min_pairwise_distance, radius_errors
from ..scenarios.model import Scenario
from ..sim.result import Result

STARTUP = 4.0  # [s] from launch to the common start: imports, DDS discovery
GRACE = 15.0  # [s] agents get this long to finish after their duration or a SIGTERM


def agent_command(source: str, overrides: Sequence[str], vid: int, tag: str, start_at: float,
                  out: Path, interface: str) -> list[str]:
    cmd = [sys.executable, "-m", "skyflock", "agent", source, "--id", str(vid), "--tag", tag,
           "--start-at", f"{start_at:.6f}", "--out", str(out), "--interface", interface]
    for o in overrides:
        cmd += ["--set", o]
    return cmd


def launch(s: Scenario, source: str, overrides: Sequence[str], out: Path,
           interface: str = "lo") -> Result:
    """Run the swarm as separate processes and return the merged result."""
    agents_dir = out / "agents"
    agents_dir.mkdir(parents=True, exist_ok=True)
    tag = new_tag()
    start_at = time.time() + STARTUP + 0.1 * s.vehicles
    (out / "launch.json").write_text(json.dumps(
        {"tag": tag, "domain_id": s.dds.domain_id, "start_at": start_at, "vehicles": s.vehicles,
         "interface": interface}))
    procs: list[subprocess.Popen] = []
    logs = []
    for vid in range(s.vehicles):
        log = open(agents_dir / f"vehicle-{vid}.log", "w")  # noqa: SIM115 (closed below)
        logs.append(log)
        procs.append(subprocess.Popen(
            agent_command(source, overrides, vid, tag, start_at, agents_dir, interface),
            stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL))
    interrupted = []

    def _forward(signum, frame) -> None:
        interrupted.append(signum)
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)

    old = {sig: signal.signal(sig, _forward) for sig in (signal.SIGINT, signal.SIGTERM)}
    t_wall = time.perf_counter()
    try:
        deadline = start_at + s.duration + GRACE
        for p in procs:
            while p.poll() is None:
                if time.time() > deadline + (GRACE if interrupted else 0.0):
                    p.kill()
                try:
                    p.wait(timeout=0.2)
                except subprocess.TimeoutExpired:
                    pass
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
        for log in logs:
            log.close()
    res = merge(s, agents_dir, time.perf_counter() - t_wall)
    if interrupted:
        res.exit_status = f"interrupted at t={res.times[-1] if len(res.times) else 0:.2f} s"
    codes = {vid: p.returncode for vid, p in enumerate(procs)}
    res.comm["agent_exit_codes"] = codes
    return res


def merge(s: Scenario, agents_dir: Path, wall: float) -> Result:
    """Align the agents' records by tick and build one Result (missing data: NaN)."""
    n, nf = s.vehicles, s.followers
    recs = {}
    stats = {}
    for vid in range(n):
        f = agents_dir / f"vehicle-{vid}.npz"
        if f.exists():
            with np.load(f) as z:
                recs[vid] = {k: z[k] for k in z.files}
        j = agents_dir / f"vehicle-{vid}.json"
        if j.exists():
            stats[vid] = json.loads(j.read_text())
    r = max((len(v["times"]) for v in recs.values()), default=0)
    times = np.arange(r) / (s.control.outer_rate / max(1, round(s.control.outer_rate / s.output.record_rate)))
    states = np.full((r, n, 12), np.nan)
    modes = np.full((r, n), -1, np.int8)
    pe = np.full((r, n), np.nan)
    lyap = np.full((r, n), np.nan)
    att = np.full((r, n), np.nan)
    ref = np.full((r, 3), np.nan)
    for vid, rec in recs.items():
        m = len(rec["times"])
        states[:m, vid] = rec["states"]
        modes[:m, vid] = rec["modes"]
        pe[:m, vid] = rec["prediction_error"]
        lyap[:m, vid] = rec["lyapunov"]
        att[:m, vid] = rec["attitude_error"]
        if vid == 0:
            ref[:m] = rec["reference"]
    complete = np.all(np.isfinite(states[:, :, 0]), axis=1)
    last = int(np.flatnonzero(complete)[-1]) + 1 if np.any(complete) else 0
    sl = slice(0, last)  # keep the ticks every vehicle recorded
    rad = np.array([radius_errors(x, s.formation) for x in states[sl]]).reshape(last, nf)
    sep = np.array([min_pairwise_distance(x[1:, 0:3]) if nf > 1 else math.inf for x in states[sl]])
    statuses = {vid: st.get("status", "?") for vid, st in stats.items()}
    missing = [vid for vid in range(n) if vid not in recs]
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
        scenario=s, times=times[sl], states=states[sl], reference=ref[sl], modes=modes[sl],
        radius_error=rad, prediction_error=pe[sl], lyapunov=lyap[sl], attitude_error=att[sl],
        separation=sep, min_separation_run=float(np.min(sep)) if len(sep) else math.inf,
        prediction_error_max=max((st.get("prediction_error_max", 0.0) for st in stats.values()),
                                 default=0.0),
        sigma_max=max((st.get("sigma_max", 0.0) for st in stats.values()), default=0.0),
        sigma_rate_max=max((st.get("sigma_rate_max", 0.0) for st in stats.values()), default=0.0),
        exit_status=exit_status,
        analysis=analysis if s.control.rate_controller == "l1" else None, wall_time=wall,
        comm=_merge_stats(s, stats),
    )


def _merge_stats(s: Scenario, stats: dict) -> dict:
    links, ages, rejected, events = {}, [], {}, {}
    sent = received = lost = late = timeouts = 0
    cpu = {}
    fs = 0.0
    for vid, st in stats.items():
        sent += st["sent"]
        late += st["late_ticks"]
        timeouts += st.get("write_timeouts", 0)
        cpu[str(vid)] = st["cpu_time"]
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
            ages.extend(a)
    a = np.asarray(ages) if ages else np.zeros(1)
    return {
        "transport": "dds", "mode": "distributed", "qos": s.dds.qos, "sent": sent,
        "received": received, "lost": lost,
        "delivered_fraction": received / (received + lost) if received + lost else None,
        "sample_age_p50": float(np.percentile(a, 50)), "sample_age_p99": float(np.percentile(a, 99)),
        "rejected": rejected, "dds_events": events, "late_ticks": late, "write_timeouts": timeouts, "cpu_time": cpu,
        "failsafe_time": fs, "links": links,
    }
