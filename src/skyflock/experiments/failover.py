"""``skyflock experiment failover``: SIGKILL the leader mid-run, time the takeover.

The swarm runs as ``skyflock launch`` (one process per vehicle) with backup
leaders (``failover.backups``; ``[1]`` when the scenario names none). At
``kill_at`` the leader's process gets SIGKILL: no goodbye on the wire, its
liveliness simply stops. From the agents' own records (wall-clock stamped):

- ``detect_time``: SIGKILL -> every remaining follower takes the new leader's
  samples as the formation's centre (DDS ownership moved);
- ``failsafe_time_after_kill``: SIGKILL -> every remaining follower in
  failsafe (its leader data older than ``failsafe.timeout``), the earlier
  reaction;
- ``takeover_time``: SIGKILL -> the backup decides it leads;
- ``reform_time``: SIGKILL -> from then on every remaining follower's radius
  error around the new leader within 5 % of r;
- ``min_follower_separation``: over the whole run, between vehicles that are
  followers at that tick; ``min_distance_to_leader`` likewise to the leader.
- ``realtime``: the verdict's criterion of that name (at most 1 % of the agents'
  ticks begun more than ``failsafe.timeout`` late): when it fails the processes fell
  behind each other and the figures above are of the machine's load, not of the laws.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .. import signals
from ..control.modes import Mode
from ..distributed.launch import Action, launch, merge
from ..distributed.records import AgentRecords, load_records, min_separation
from ..metrics.run_mcap import write_mcap
from ..metrics.summary import realtime_criterion
from ..outputs import json_ready, writes_mcap
from ..scenarios import load
from ..scenarios.model import Scenario

REFORM_FRACTION = 0.05  # radius error within 5 % of r


def run_failover(s: Scenario, source: str, overrides: tuple[str, ...], out: Path,
                 kill_at: float | None = None) -> dict:
    """Launch, kill the leader at ``kill_at`` sim seconds, write ``failover.json``."""
    overrides = tuple(overrides)
    if not s.failover.backups:
        if s.followers < 2:
            raise ValueError("followers: failover needs at least 2 followers "
                             "(a backup and one more)")
        overrides += ("failover.backups=[1]",)
        s = load(source, overrides, mode="distributed")
    if kill_at is None:
        kill_at = min(0.5 * s.duration, 15.0)
    if not 1.0 <= kill_at <= s.duration - 5.0:
        raise ValueError(f"--kill-at: must be in [1, duration - 5] = [1, {s.duration - 5.0:g}] s "
                         f"(got {kill_at:g})")
    res = launch(s, source, overrides, out, actions=[Action(kill_at, 0, "kill")])
    if signals.requested() is not None:  # stopped: what the agents recorded, no analysis
        from ..outputs import write_outputs

        write_outputs(res, out, plots=False)
        return {"exit_status": res.exit_status, "reformed": False,
                "exit_codes": res.comm["agent_exit_codes"]}
    if writes_mcap(s):  # the whole run as ROS 2 messages (not cut at the kill), the takeover
        whole = merge(s, out / "agents", res.wall_time, whole=True)  # on /rosout
        whole.comm.update(res.comm)
        whole.exit_status = res.exit_status
        write_mcap(whole, out / "run.mcap")
    rec = load_records(s, out / "agents")
    kill = next(a for a in res.comm["actions"] if a["kind"] == "kill")
    report = analyse(s, rec, out / "agents", kill["wall"], kill["wall"] - res.comm["start_at"])
    report["exit_codes"] = res.comm["agent_exit_codes"]
    report["late_tick_fraction"] = res.comm.get("late_tick_fraction")
    report["realtime"] = realtime_criterion(res.comm)
    (out / "failover.json").write_text(json.dumps(json_ready(report), indent=2) + "\n")
    from ..plots.experiments import failover_figure

    failover_figure(s, rec, report, out / "failover.png", overrides)
    return report


def analyse(s: Scenario, rec: AgentRecords, agents_dir: Path, kill_wall: float,
            kill_t: float) -> dict:
    new = s.failover.backups[0]
    stats = json.loads((agents_dir / f"vehicle-{new}.json").read_text())
    takeovers = [w - kill_wall for w in stats.get("takeovers", []) if w >= kill_wall]
    rest = [v for v in range(1, s.vehicles) if v != new]
    after = rec.times >= kill_t
    leader_ids = rec.leader_id
    detect, failsafe = [], []
    for v in rest:
        walls = rec.wall[:, v]
        ok = after & (leader_ids[:, v] == new)
        detect.append(float(walls[ok][0] - kill_wall) if ok.any() else math.inf)
        fs = after & (rec.modes[:, v] >= int(Mode.HOLD))
        failsafe.append(float(walls[fs][0] - kill_wall) if fs.any() else math.inf)
    k = 3 if s.formation.plane == "3d" else 2
    centre = rec.states[:, new, 0:k]
    err = np.abs(np.linalg.norm(rec.states[:, rest, 0:k] - centre[:, None, :], axis=2)
                 - s.formation.radius)
    good = np.all(err <= REFORM_FRACTION * s.formation.radius, axis=1)
    bad_after = np.flatnonzero(after & ~good)
    last_bad = bad_after[-1] if len(bad_after) else np.flatnonzero(after)[0] - 1
    reformed = bool(good[-1])  # then the last bad tick, if any, is followed by good ones
    reform_t = rec.times[last_bad + 1] - kill_t if reformed else math.inf
    sep, lead_dist = _separations(rec, leader_ids, s)
    return {
        "kill_at": kill_t, "new_leader": new, "backups": list(s.failover.backups),
        "lease": s.failover.lease, "failsafe_timeout": s.failsafe.timeout,
        "detect_time": max(detect),
        "detect_time_per_follower": dict(zip(map(str, rest), detect, strict=True)),
        "failsafe_time_after_kill": max(failsafe),
        "takeover_time": takeovers[0] if takeovers else math.inf,
        "reform_time": float(reform_t), "reformed": reformed,
        "radius_error_final": float(np.max(err[-1])) if len(err) else math.nan,
        "min_follower_separation": sep, "min_distance_to_leader": lead_dist,
        "separation_floor": 0.9 * s.formation.spacing,
        "duration": s.duration, "followers": s.followers,
    }


def _separations(rec: AgentRecords, leader_ids: np.ndarray, s: Scenario) -> tuple[float, float]:
    sep = lead = math.inf
    for i in range(len(rec.times)):
        ids = leader_ids[i]
        leading = [v for v in range(s.vehicles) if ids[v] == v]
        followers = [v for v in range(1, s.vehicles) if v not in leading]
        pos = rec.states[i, :, 0:3]
        sep = min(sep, min_separation(pos[followers]))
        for ld in leading:
            d = np.linalg.norm(pos[followers] - pos[ld], axis=1)
            d = d[np.isfinite(d)]
            if len(d):
                lead = min(lead, float(d.min()))
    return float(sep), float(lead)
