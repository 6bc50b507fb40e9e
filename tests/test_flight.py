"""An agent's ticks in one compiled loop (distributed/flight.py) against the Python tick."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from skyflock.comms.cvehicle import owner_digest
from skyflock.distributed import flight
from skyflock.scenarios import load

CMD = [sys.executable, "-m", "skyflock"]
# the leader's own physics: sensors (it flies on the estimate), battery, gusts, motor lag
REALISM = ["sensors.enabled=true", "energy.enabled=true", "wind.gusts='moderate'",
           "motors.time_constant=0.02"]


def _sets(over: list[str]) -> list[str]:
    return [a for o in over for a in ("--set", o)]


@pytest.mark.slow
def test_a_leader_flies_the_same_records_in_the_loop_and_tick_by_tick(tmp_path: Path) -> None:
    """The leader hears nothing: its flight is its own laws' alone, so the compiled loop and
    the Python tick give the same records, bit for bit (all but the wall clock)."""
    records = {}
    for loop in ("compiled", "python"):
        out = tmp_path / loop
        p = subprocess.run([*CMD, "agent", "paper-fig6", "--id", "0", "--out", str(out),
                            *_sets(["duration=1.5", f"dds.agent_loop='{loop}'", *REALISM])],
                           capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stdout + p.stderr
        records[loop] = np.load(out / "vehicle-0.npz")
        stats = json.loads((out / "vehicle-0.json").read_text())
        assert stats["status"] == "completed" and stats["ticks"] == stats["sent"] == 151
        assert stats["tick_profile"]["ticks"] == 151
        assert stats["agent_loop"] == ("compiled" if loop == "compiled"
                                       else 'python: dds.agent_loop = "python"')
    fast, slow = records["compiled"], records["python"]
    assert set(fast.files) == set(slow.files) and "battery" in fast.files
    for name in fast.files:
        if name != "wall":
            assert np.array_equal(fast[name], slow[name], equal_nan=True), name
    assert np.all(np.diff(fast["wall"]) > 0)


@pytest.mark.slow
def test_a_swarm_flies_alike_in_the_loop_and_tick_by_tick(tmp_path: Path) -> None:
    """Four agents over DDS: the followers' samples arrive, are checked and counted the same
    way in the loop, and the swarm flies as it does tick by tick."""
    metrics = {}
    for loop in ("compiled", "python"):
        out = tmp_path / loop
        p = subprocess.run([*CMD, "launch", "paper-fig6", "--out", str(out), "--no-plots",
                            *_sets(["duration=4", "followers=3", f"dds.agent_loop='{loop}'"])],
                           capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stdout + p.stderr
        metrics[loop] = m = json.loads((out / "metrics.json").read_text())
        assert m["exit_status"] == "completed"
        c = m["comms"]
        assert c["rejected"] == {}
        for i in range(1, 4):
            stats = json.loads((out / "agents" / f"vehicle-{i}.json").read_text())
            assert stats["dds_events"]["matched"] >= 3  # the other three vehicles' writers
            assert stats["tick_profile"]["ticks"] == stats["ticks"] == 401
            for j in range(4):
                if j != i:
                    assert c["links"][f"{j}->{i}"]["received"] >= 0.95 * 401
            ages = np.load(out / "agents" / f"vehicle-{i}.npz")["leader_age"][10:]
            assert np.all(np.isfinite(ages)) and np.percentile(ages, 50) < 0.01
    fast, slow = metrics["compiled"], metrics["python"]
    for key in ("formation_radius_error_rms", "min_follower_separation"):
        assert fast[key] == pytest.approx(slow[key], rel=0.02), key


@pytest.mark.parallel
def test_the_features_with_python_in_their_tick_fly_tick_by_tick() -> None:
    s = load("paper-fig6")
    assert flight.python_only(s) is None
    for over, why in [("dds.agent_loop='python'", "dds.agent_loop"),
                      ("failover.backups=[1]", "failover.backups"),
                      ("faults.delay=0.01", "faults.delay"),
                      ("formation.safety='cbf'", "formation.safety")]:
        reason = flight.python_only(load("paper-fig6", overrides=[over]))
        assert reason is not None and why in reason


@pytest.mark.parallel
def test_the_owner_digest_is_the_same_compiled_and_in_python() -> None:
    """Python's ticks and the loop's must name a writer's owner alike (the validator pins it)."""
    rng = np.random.default_rng(7)
    for n in (8, 16):
        for _ in range(50):
            key = rng.integers(0, 256, n, dtype=np.uint8)
            with np.errstate(over="ignore"):
                plain = owner_digest.py_func(key)
            assert owner_digest(key) == plain and plain & np.uint64(1)


def test_a_sample_heard_through_both_writers_of_a_move_is_given_once() -> None:
    """After a move a vehicle writes each sample through its new and its last home's writer:
    a reader matched with both gets the copy once (counted as a repeat), while a repeat
    through the same writer stays for the validator to reject, and newer samples pass."""
    from skyflock.comms.cvehicle import SAMPLE_INFO_DTYPE, VEHICLE_C_DTYPE

    samples = [(2, 40, 7), (2, 40, 9), (3, 12, 9), (2, 41, 9), (2, 41, 7), (2, 41, 9),
               (2, 42, 7)]  # (vehicle, seq, the writer's publication handle)
    kept = np.zeros(len(samples), VEHICLE_C_DTYPE)
    kept["vehicle_id"], kept["seq"], handles = zip(*samples, strict=True)
    writers = np.array(handles, np.uint64)
    io = flight.Io(kept[:1], kept[:1], np.zeros(1, SAMPLE_INFO_DTYPE), 0, kept, writers,
                   np.zeros(4, np.int64), np.zeros(2, np.int64), *flight.owner_table(),
                   np.zeros(4, np.int64), *flight.twin_table(4), np.zeros(1, np.int64))
    tally = np.zeros(flight.RET + 1, np.int64)
    m = flight._twins(io, len(samples), tally)
    got = list(zip(kept["vehicle_id"][:m].tolist(), kept["seq"][:m].tolist(),
                   writers[:m].tolist(), strict=True))
    assert got == [(2, 40, 7), (3, 12, 9), (2, 41, 9), (2, 41, 9), (2, 42, 7)]
    assert tally[flight.REPEATS] == 2
