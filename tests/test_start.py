"""Agents started by hand (``skyflock agent --start-at``): a start in the past is refused, a
start too near to prepare for is said before flying, and every agent ends with its count and
fraction of late ticks, also in its records. Real child processes and DDS participants, on
loopback, each test with its own discovery tag."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from skyflock.comms.config import new_tag
from skyflock.distributed.launch import warm_kernels
from skyflock.scenarios import load

pytestmark = pytest.mark.slow
CMD = [sys.executable, "-m", "skyflock"]
LATE = r"(\d+) of (\d+) ticks late \((\d+\.\d) %\)"


def agent(vid: int, start_at: float, out: Path, tag: str, *sets: str) -> subprocess.Popen:
    args = [a for s in ("followers=2", *sets) for a in ("--set", s)]
    return subprocess.Popen([*CMD, "agent", "paper-fig6", "--id", str(vid), "--tag", tag,
                             "--start-at", f"{start_at:.6f}", "--out", str(out), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_start_in_the_past_is_refused(tmp_path: Path) -> None:
    """--start-at already past (without --join): one line, exit 2, before anything is prepared
    or written."""
    t = time.time() - 5.0
    p = subprocess.run([*CMD, "agent", "paper-fig6", "--id", "0", "--start-at", f"{t:.3f}",
                        "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and p.stdout == ""
    assert re.fullmatch(
        rf"skyflock: error: --start-at: must be a UNIX time in the future, a few seconds ahead "
        rf"for the agents to prepare, or past with --join \(a restart into the running swarm\) "
        rf"\(got {t:.3f}, \d+\.\d s ago\)\n", p.stderr), p.stderr
    assert not (tmp_path / "o").exists()


def test_start_too_near_is_said_before_flying(tmp_path: Path) -> None:
    """A start nearer than the agent can prepare for (imports alone take longer than 1 s): a
    warning with the numbers before the first tick, and the late ticks counted at the end."""
    p = agent(0, time.time() + 1.0, tmp_path, new_tag(), "duration=1")
    out, err = p.communicate(timeout=180)
    assert p.returncode == 0, err
    lines = err.splitlines()
    ready = re.fullmatch(r"vehicle 0: warning: ready (\d+\.\d\d) s after the start \(preparing "
                         r"took (\d+\.\d) s, compiling (\d+\.\d) s of it\): its first (\d+) "
                         r"ticks fly late to catch up; start at least (\d+) s ahead", lines[0])
    assert ready, err
    assert re.fullmatch(rf"vehicle 0: warning: {LATE}: they began more than a period after "
                        r"they were due", lines[-1]), err
    done = re.fullmatch(rf"vehicle 0: completed, {LATE}\n", out)
    assert done, out
    st = json.loads((tmp_path / "vehicle-0.json").read_text())
    late, ticks = int(done[1]), int(done[2])
    assert (st["late_ticks"], st["ticks"]) == (late, ticks) and ticks == 101
    assert st["ready_after_start"] == pytest.approx(float(ready[1]), abs=0.01)
    assert st["ready_after_start"] > 0.0
    assert late >= min(ticks, int(ready[4])) - 1 and st["late_fraction"] == late / ticks
    assert int(ready[5]) > float(ready[2]) > 1.0


def test_three_agents_by_hand_fly_on_time(tmp_path: Path) -> None:
    """Three agents started by hand, the start 12 s ahead (kernels compiled): none says it was
    ready late, and each reports a late fraction under 2 % (its records agree). They need
    about 4 s on an idle 2-core machine; the rest is for a machine shared with other jobs."""
    warm_kernels(load("paper-fig6", ["followers=2"]))  # a fresh cache would be compiled first
    tag, start = new_tag(), time.time() + 12.0
    procs = [agent(v, start, tmp_path, tag, "duration=5") for v in range(3)]
    results = [p.communicate(timeout=180) for p in procs]
    for vid, (p, (out, err)) in enumerate(zip(procs, results, strict=True)):
        assert p.returncode == 0, err
        assert "warning: ready" not in err, err
        done = re.fullmatch(rf"vehicle {vid}: completed, {LATE}\n", out)
        assert done, out
        late, ticks = int(done[1]), int(done[2])
        st = json.loads((tmp_path / f"vehicle-{vid}.json").read_text())
        assert ticks == st["ticks"] == 501 and late == st["late_ticks"]
        assert st["late_fraction"] < 0.02 and st["ready_after_start"] < 0.0
