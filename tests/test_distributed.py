"""One process per vehicle over real DDS: launch, leader loss (SIGKILL), return."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from skyflock.comms import cells
from skyflock.comms.config import cyclone_xml, new_tag
from skyflock.comms.dds import close
from skyflock.comms.messages import VEHICLE_STATE_TOPIC, VehicleState
from skyflock.control.modes import Mode
from skyflock.distributed.neighbourhood import GRACE
from skyflock.metrics.summary import summarize
from skyflock.scenarios import load
from skyflock.sim.runner import run

pytestmark = pytest.mark.slow
CMD = [sys.executable, "-m", "skyflock"]


def test_launch_paper_fig6_converges(tmp_path: Path) -> None:
    """skyflock launch paper-fig6 (4 processes) converges like the in-process run."""
    out = tmp_path / "o"
    p = subprocess.run([*CMD, "launch", "paper-fig6", "--out", str(out), "--set", "duration=12"],
                       capture_output=True, text=True, timeout=240)
    assert p.returncode == 0, p.stdout + p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "completed" and m["converged"] is True
    assert m["formation_radius_error_final"] < 0.05 * 3.0
    assert m["min_follower_separation"] >= 0.9 * 2.0
    assert m["l1_prediction_error_max"] <= m["l1_prediction_error_bound"]
    c = m["comms"]
    assert c["mode"] == "distributed" and c["lost"] == 0
    assert set(c["agent_exit_codes"].values()) == {0}
    for fig in ("trajectories.png", "formation.png", "l1.png", "links.png"):
        assert (out / fig).exists()
    # the same scenario in one process: trajectories agree within the documented 0.1 m
    ref = run(load("paper-fig6", ["duration=12"]))
    data = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    pos = np.stack((data["x"], data["y"], data["z"]), axis=1).reshape(-1, 4, 3)
    n = min(len(pos), len(ref.times))
    assert n >= 1000
    assert np.max(np.linalg.norm(pos[:n] - ref.states[:n, :, 0:3], axis=2)) < 0.1
    mi = summarize(ref)
    assert abs(m["settling_time"] - mi["settling_time"]) < 0.1


class Watcher:
    """A real DDS reader in the test: what modes do the followers publish, and when?"""

    def __init__(self, domain_id: int, tag: str) -> None:
        self.dom = Domain(domain_id, cyclone_xml(tag))
        self.dp = DomainParticipant(domain_id)
        q = Qos(Policy.Reliability.Reliable(0), Policy.History.KeepAll)
        topic = Topic(self.dp, VEHICLE_STATE_TOPIC, VehicleState, qos=q)
        self.reader = DataReader(self.dp, topic, qos=q)
        self.log: list[tuple[float, int, int]] = []  # (wall, vehicle, mode)

    def poll(self, seconds: float) -> None:
        end = time.time() + seconds
        while time.time() < end:
            for s in self.reader.take(N=4096):
                if s.sample_info.valid_data:
                    self.log.append((time.time(), s.vehicle_id, s.mode))
            time.sleep(0.005)

    def first_time_all(self, followers, mode: int, after: float) -> float | None:
        seen = {}
        for t, v, m in self.log:
            if t >= after and v in followers and m == mode and v not in seen:
                seen[v] = t
        return max(seen.values()) if len(seen) == len(followers) else None

    def close(self) -> None:
        close(self.dp, self.dom)


def _agent(vid: int, tag: str, start_at: float, out: Path, over: list[str],
           join: bool = False) -> subprocess.Popen:
    cmd = [*CMD, "agent", "paper-fig6", "--id", str(vid), "--tag", tag, "--start-at",
           f"{start_at:.6f}", "--out", str(out), *(["--join"] if join else [])]
    for o in over:
        cmd += ["--set", o]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def test_leader_sigkill_failsafe_and_return(tmp_path: Path) -> None:
    """SIGKILL the leader: every follower publishes HOLD within two deadline periods; a new
    leader process brings them back to FORMATION."""
    tag = new_tag()
    domain_id = 200 + os.getpid() % 30
    over = ["duration=40", f"dds.domain_id={domain_id}"]
    timeout = 0.2  # failsafe.timeout: the follower's deadline on leader data
    start_at = time.time() + 5.0
    procs = {v: _agent(v, tag, start_at, tmp_path, over) for v in range(4)}
    w = Watcher(domain_id, tag)
    try:
        w.poll(start_at + 6.0 - time.time())  # formation forms
        assert w.first_time_all({1, 2, 3}, Mode.FORMATION, start_at) is not None
        procs[0].send_signal(signal.SIGKILL)
        t_kill = time.time()
        procs[0].wait(timeout=10)
        w.poll(3.0)
        t_hold = w.first_time_all({1, 2, 3}, Mode.HOLD, t_kill)
        assert t_hold is not None, "followers never published HOLD"
        assert t_hold - t_kill <= 2 * timeout, f"failsafe after {t_hold - t_kill:.3f} s"
        # no follower flew on in formation mode after the failsafe time
        late = [m for t, v, m in w.log
                if v > 0 and t > t_kill + 2 * timeout and m == Mode.FORMATION]
        assert not late
        procs[0] = _agent(0, tag, start_at, tmp_path, over, join=True)  # a leader returns
        t_back = time.time()
        w.poll(15.0)
        t_resume = w.first_time_all({1, 2, 3}, Mode.FORMATION, t_back)
        assert t_resume is not None, "followers did not resume formation"
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs.values():
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        w.close()
    # the followers' own records agree: hold while the leader was gone
    rec = np.load(tmp_path / "vehicle-1.npz")
    assert Mode.HOLD in set(rec["modes"].tolist()) and Mode.FORMATION in set(rec["modes"].tolist())


def test_monitor_shows_every_vehicle(tmp_path: Path) -> None:
    """skyflock monitor prints a table row per vehicle it hears, with role, mode and sample age."""
    from cyclonedds.pub import DataWriter

    from skyflock.comms.messages import FORMATION_CONFIG_TOPIC, FormationConfig
    from skyflock.comms.qos import CONFIG_QOS, QOS2

    tag = new_tag()
    domain_id = 150 + os.getpid() % 40
    dom = Domain(domain_id, cyclone_xml(tag))
    dp = DomainParticipant(domain_id)
    q = QOS2.to_qos()
    w = DataWriter(dp, Topic(dp, VEHICLE_STATE_TOPIC, VehicleState, qos=q), qos=q)
    cq = CONFIG_QOS.to_qos()
    cw = DataWriter(dp, Topic(dp, FORMATION_CONFIG_TOPIC, FormationConfig, qos=cq), qos=cq)
    cw.write(FormationConfig(0, 3.0, 2.0, 2.0, 15.0, 2.5, "absolute", "horizontal", 0.0, "ring"))
    mon = subprocess.Popen([*CMD, "monitor", "--tag", tag, "--domain", str(domain_id),
                            "--duration", "20"], stdout=subprocess.PIPE, text=True)
    try:
        for k in range(300):
            for vid, x in ((0, 0.0), (1, 3.5), (2, -2.0)):
                role, mode = (0, 0) if vid == 0 else (1, 2)
                w.write(VehicleState(vid, k + 1, time.time(), [x, 0.0, 5.0], [0.0] * 3, [0.0] * 3,
                                     [0.0] * 3, [0.0] * 3, role, mode))
            time.sleep(0.01)
        mon.terminate()
        text, _ = mon.communicate(timeout=20)
    finally:
        if mon.poll() is None:
            mon.kill()
        close(dp, dom)
    last = text.strip().split("\n\n")[-1].splitlines()
    assert last[0].split()[:3] == ["id", "role", "mode"]
    rows = {int(r.split()[0]): r.split() for r in last[1:]}
    assert set(rows) == {0, 1, 2}
    assert rows[0][1:3] == ["leader", "track"] and rows[2][1:3] == ["follower", "hold"]
    assert float(rows[1][6]) == pytest.approx(0.5, abs=1e-6)  # radius error: 3.5 m - r
    assert float(rows[2][6]) == pytest.approx(-1.0, abs=1e-6)


def _homes(pos: np.ndarray, size: float) -> list[list[tuple[int, ...]]]:
    """Each follower's home cell at each record, as its agent moves it (comms.cells)."""
    out = []
    for v in range(1, pos.shape[1]):
        h = None
        seq = []
        for x in pos[:, v]:
            h = cells.home(x, size, 2, h)
            seq.append(h)
        out.append(seq)
    return out


def _written(homes: list[tuple[int, ...]], grace: int) -> list[set[tuple[int, ...]]]:
    """The cells a follower writes to at each record: its home, and for ``grace`` records
    after a move the home it left."""
    out, left, since = [], None, grace
    for k, h in enumerate(homes):
        if k and h != homes[k - 1]:
            left, since = homes[k - 1], 0
        out.append({h, left} if left is not None and since < grace else {h})
        since += 1
    return out


def test_launch_with_neighbourhoods_by_cell(tmp_path: Path) -> None:
    """dds.neighbourhood = "cells": a follower hears a follower only while that one writes
    to a cell next to its own home (its home, and for GRACE after a move the home it left),
    never otherwise, the leader always; the swarm converges; the samples heard through
    both a vehicle's writers are given once (nothing rejected)."""
    out = tmp_path / "o"
    over = ["duration=12", "followers=8", "formation.radius=4", "initial.radius=6",
            "dds.neighbourhood='cells'"]
    p = subprocess.run([*CMD, "launch", "paper-fig6", "--out", str(out),
                        *[a for o in over for a in ("--set", o)]],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "completed" and m["converged"] is True
    assert m["min_follower_separation"] >= 0.9 * 2.0
    c = m["comms"]
    assert c["cell_moves"] > 0 and c["rejected"] == {}
    data = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    pos = np.stack((data["x"], data["y"], data["z"]), axis=1).reshape(-1, 9, 3)
    homes = _homes(pos, cells.size_for(2.0))
    grace = round(GRACE / float(np.diff(np.unique(data["t"]))[0]))
    written = [_written(h, grace) for h in homes]
    ticks = pos.shape[0]
    near = never = 0
    for i in range(8):
        assert c["links"][f"0->{i + 1}"]["received"] >= 0.95 * ticks
        for j in range(8):
            if i == j:
                continue
            heard = c["links"][f"{j + 1}->{i + 1}"]["received"]
            inside = sum(any(cells.partition(h) in cells.around(hi) for h in hj)
                         for hi, hj in zip(homes[i], written[j], strict=True))
            if inside == 0:
                never += 1
                assert heard == 0, (i, j, heard)
            else:
                near += 1
                assert inside - 10 <= heard <= inside + 10, (i, j, heard, inside)
    assert near and never  # both kinds of pair flew


def test_the_leader_flies_with_its_nice_value(tmp_path: Path) -> None:
    """dds.leader_nice: every thread of the leader's process (Cyclone's included) has it, a
    follower's process keeps the launcher's; where this process may not lower a nice value,
    the launch says so in one line before any agent starts. Out of range: one line too."""
    from skyflock.distributed import priority
    from skyflock.scenarios import ScenarioError

    with pytest.raises(ScenarioError, match=r"^dds\.leader_nice: .*-20.*19"):
        load("paper-fig6", ["dds.leader_nice=-30"])
    out = tmp_path / "o"
    p = subprocess.run([*CMD, "launch", "paper-fig6", "--out", str(out), "--no-plots",
                        *[a for o in ["duration=2", "followers=1", "dds.leader_nice=-5"]
                          for a in ("--set", o)]],
                       capture_output=True, text=True, timeout=240)
    own = os.getpriority(os.PRIO_PROCESS, 0)
    if own > -5 and not priority._may_lower(-5):
        assert p.returncode != 0 and not out.exists(), p.stdout + p.stderr
        assert p.stderr.strip().count("\n") == 0 and "dds.leader_nice" in p.stderr
        return
    assert p.returncode == 0, p.stdout + p.stderr
    leader = json.loads((out / "agents" / "vehicle-0.json").read_text())
    follower = json.loads((out / "agents" / "vehicle-1.json").read_text())
    assert leader["thread_nice"] == [-5] and follower["thread_nice"] == [own]


def test_snapshot_delay_is_checked_before_a_launch() -> None:
    """dds.snapshot_delay: above 0, below half a control period, and only with
    dds.tick_phase = "snapshot" and only in agents (one line each, before anything runs)."""
    from skyflock.scenarios import ScenarioError

    snap = "dds.tick_phase='snapshot'"
    assert load("paper-fig6", [snap, "dds.snapshot_delay=0.003"], mode="distributed")
    for over, error in (
            ([snap, "dds.snapshot_delay=0.005"], r"^dds\.snapshot_delay: must be below half a "
             r"control period \(0\.005 s at control\.outer_rate = 100 Hz\).*\(got 0\.005\)$"),
            ([snap, "dds.snapshot_delay=0"], r"^dds\.snapshot_delay: must be a number in \(0,"),
            (["dds.snapshot_delay=0.003"], r"^dds\.snapshot_delay: does nothing with "
             r"dds\.tick_phase = 'staggered'")):
        with pytest.raises(ScenarioError, match=error):
            load("paper-fig6", over, mode="distributed")
    with pytest.raises(ScenarioError, match=r"^dds\.snapshot_delay: does nothing with "
                                            r"'skyflock run'"):
        load("paper-fig6", [snap, "dds.snapshot_delay=0.003"], mode="run")


@pytest.mark.parametrize("loop", ["compiled", "python"])
def test_snapshot_ticks_read_every_vehicles_state_of_the_same_tick(tmp_path: Path,
                                                                   loop: str) -> None:
    """dds.tick_phase = "snapshot": every vehicle ticks on the common grid and each follower
    reads dds.snapshot_delay after it, so it flies on the leader's state of its own tick
    (leader age 0 at most ticks: staggered ticks give k/N of a period) and hears its peers'
    states of that tick: a link's median sample age is the delay, not half a period."""
    out, delay = tmp_path / "o", 0.003
    over = ["duration=3", "dds.tick_phase='snapshot'", f"dds.snapshot_delay={delay}",
            f"dds.agent_loop='{loop}'"]
    p = subprocess.run([*CMD, "launch", "paper-fig6", "--out", str(out), "--no-plots",
                        *[a for o in over for a in ("--set", o)]],
                       capture_output=True, text=True, timeout=240)
    assert p.returncode in (0, 1), p.stdout + p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "completed" and m["comms"]["lost"] == 0
    for vid in (1, 2, 3):
        agent = json.loads((out / "agents" / f"vehicle-{vid}.json").read_text())
        assert agent["agent_loop"].startswith(loop) and agent["status"] == "completed"
        ages = np.load(out / "agents" / f"vehicle-{vid}.npz")["leader_age"]
        assert np.median(ages) == 0.0 and np.mean(ages == 0.0) > 0.8, ages
        for j in {0, 1, 2, 3} - {vid}:
            link = m["comms"]["links"][f"{j}->{vid}"]
            assert 0.8 * delay <= link["sample_age_p50"] <= delay + 0.002, (j, vid, link)
    ref = run(load("paper-fig6", ["duration=3"]))
    data = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    pos = np.stack((data["x"], data["y"], data["z"]), axis=1).reshape(-1, 4, 3)
    n = min(len(pos), len(ref.times))
    assert np.max(np.linalg.norm(pos[:n] - ref.states[:n, :, 0:3], axis=2)) < 0.1
