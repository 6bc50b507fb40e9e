"""A run's life through the CLI: stop signals, checkpoints, checks before anything runs,
honest verdicts and the ground plane. Every test runs ``skyflock`` as a child process."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

CMD = [sys.executable, "-m", "skyflock"]
LONG = ["--set", "duration=3000", "--set", "output.record_rate=10", "--no-plots"]


def cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*CMD, *args], capture_output=True, text=True, timeout=timeout)


def start(*args: str) -> subprocess.Popen:
    # a shell's background job starts with SIGINT ignored, which the child would inherit; a
    # user's Ctrl-C reaches a program with the default disposition
    return subprocess.Popen([*CMD, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def wait_for(path: Path, timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        assert time.monotonic() < end, f"{path} never appeared"
        time.sleep(0.1)


def one_error_line(p: subprocess.CompletedProcess, starts: str) -> None:
    """Exit 2 with exactly one line on stderr, beginning with ``starts``."""
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"skyflock: error: {starts}"), p.stderr


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143),
                                           (signal.SIGHUP, 129)])
def test_stop_signal_writes_outputs_and_exits_with_its_code(tmp_path: Path, sig: int,
                                                            code: int) -> None:
    """SIGINT, SIGTERM and SIGHUP stop a run: metrics and time series so far are written,
    exit_status names the signal, and the exit status is 128 + its number."""
    out = tmp_path / "o"
    proc = start("run", "paper-fig3", "--out", str(out), "--checkpoint", "1", *LONG)
    wait_for(out / "metrics.json")  # the first checkpoint: the loop is flying
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert "Traceback" not in err
    name = signal.Signals(sig).name
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"].startswith(f"interrupted by {name} at t=")
    assert 0.0 < m["simulated_time"] < 3000.0
    assert m["converged"] is False and m["verdict"]["completed"]["pass"] is False
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert len(rows) == 1 + 4 * round(m["simulated_time"] * 10 + 1)


def test_sigkill_leaves_the_last_checkpoint(tmp_path: Path) -> None:
    """Even SIGKILL leaves metrics.json: the last checkpoint, marked as one."""
    out = tmp_path / "o"
    proc = start("run", "paper-fig3", "--out", str(out), "--checkpoint", "1", *LONG)
    wait_for(out / "metrics.json")
    time.sleep(1.5)
    proc.kill()
    proc.communicate(timeout=30)
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"].startswith("running: checkpoint at t=")
    assert m["simulated_time"] > 0.0 and m["scenario"]["duration"] == 3000.0


def test_out_that_is_a_file_fails_before_running(tmp_path: Path) -> None:
    f = tmp_path / "f"
    f.write_text("x")
    one_error_line(cli("run", "paper-fig3", "--out", str(f)), f"--out: '{f}' is a file")
    one_error_line(cli("run", "paper-fig3", "--out", str(f / "below")),
                   f"--out: '{f}' is a file, not a folder, so '{f / 'below'}' cannot")
    assert f.read_text() == "x"


def test_out_that_cannot_be_written_fails_before_running() -> None:
    """/proc takes no new folders, not even from root."""
    one_error_line(cli("run", "paper-fig3", "--out", "/proc/skyflock-out"),
                   "--out: cannot write in '/proc/skyflock-out'")


def test_stale_outputs_of_an_earlier_run_are_replaced(tmp_path: Path) -> None:
    """A run into a used folder removes the files a run writes (old figures too) and keeps
    the user's own."""
    out = tmp_path / "o"
    out.mkdir()
    for name in ("comparison.png", "trajectories.png", "metrics.json"):
        (out / name).write_text("old")
    (out / "notes.txt").write_text("mine")
    p = cli("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=0.5")
    assert p.returncode == 0, p.stderr
    assert "replacing an earlier run's metrics.json, trajectories.png, comparison.png" in p.stderr
    assert sorted(x.name for x in out.iterdir()) == ["metrics.json", "notes.txt", "run.mcap",
                                                     "timeseries.csv"]
    assert json.loads((out / "metrics.json").read_text())["exit_status"] == "completed"


@pytest.mark.parametrize(("setting", "error"), [
    ("dds.xmit_loss=0.1", "dds.xmit_loss: does nothing with transport = 'ideal'"),
    ("dds.qos='qos1'", "dds.qos: does nothing with transport = 'ideal'"),
    ("qos.depth=3", "qos.depth: does nothing with transport = 'ideal'"),
    ("leader.period=20", "leader.period: does nothing with leader.trajectory = 'hover'"),
    ("failover.backups=[1]", "failover.backups: does nothing with 'skyflock run'"),
    ("l1.filter_gain=20", None),  # acts: the run flies L1
])
def test_settings_that_do_nothing_are_errors(tmp_path: Path, setting: str,
                                             error: str | None) -> None:
    p = cli("run", "paper-fig3", "--out", str(tmp_path / "o"), "--no-plots", "--set",
            "duration=0.1", "--set", setting)
    if error is None:
        assert p.returncode == 0, p.stderr
    else:
        one_error_line(p, error)
        assert not (tmp_path / "o").exists()


def test_interface_with_the_ideal_transport_is_an_error(tmp_path: Path) -> None:
    one_error_line(cli("run", "paper-fig3", "--interface", "lo", "--out", str(tmp_path / "o")),
                   "dds.interface: does nothing with transport = 'ideal'")


def test_qos_table_with_a_named_profile_is_an_error(tmp_path: Path) -> None:
    one_error_line(cli("run", "paper-fig5", "--set", "qos.depth=3", "--out", str(tmp_path)),
                   "qos.depth: does nothing with dds.qos = 'qos1'")


def test_rates_that_do_not_divide_are_errors(tmp_path: Path) -> None:
    o = str(tmp_path / "o")
    one_error_line(cli("run", "paper-fig3", "--set", "output.record_rate=33", "--out", o),
                   "output.record_rate: must divide physics.rate (1000 Hz) into whole steps "
                   "(25 Hz and 40 Hz do) (got 33)")
    one_error_line(cli("run", "paper-fig3", "--set", "duration=1.005", "--out", o),
                   "duration: must be a whole number of record periods")
    one_error_line(cli("launch", "paper-fig3", "--set", "output.record_rate=500", "--out", o),
                   "output.record_rate: must divide control.outer_rate (100 Hz)")


WAYPOINTS = """followers = 3
[leader]
trajectory = "waypoints"
waypoints = [[0, 0, 0, 5], [10, 0, 0, -5]]
"""


def test_file_keys_an_override_makes_idle_are_warned_about(tmp_path: Path) -> None:
    """Changing the path with --set leaves the file's semicircle keys idle: a warning each,
    not an error (the file was consistent), they go back to their defaults, the run flies."""
    out = tmp_path / "o"
    p = cli("run", "l1-torque-disturbance", "--out", str(out), "--no-plots", "--set",
            "duration=0.1", "--set", "leader.trajectory='hover'")
    assert p.returncode == 0, p.stderr
    assert p.stderr.splitlines() == [
        f"skyflock: warning: leader.{k} (from the scenario file) does nothing with "
        f"leader.trajectory = 'hover'" for k in ("start_time", "travel_time")]
    leader = json.loads((out / "metrics.json").read_text())["scenario"]["leader"]
    assert leader["start_time"] == 0.0 and leader["travel_time"] == 30.0


def test_leader_path_below_the_ground_is_refused(tmp_path: Path) -> None:
    (tmp_path / "down.toml").write_text(WAYPOINTS)
    p = cli("run", str(tmp_path / "down.toml"), "--out", str(tmp_path / "o"))
    one_error_line(p, "leader.waypoints: the leader would be at z = -5 m at t=10.000 s, not "
                   "above the ground plane ground.height = 0 m")
    assert not (tmp_path / "o").exists()


def test_leader_path_beyond_the_thrust_is_refused(tmp_path: Path) -> None:
    """1 km in 1 s: the horizontal force needed is far beyond the tilt limit."""
    (tmp_path / "far.toml").write_text(WAYPOINTS)
    p = cli("run", str(tmp_path / "far.toml"), "--out", str(tmp_path / "o"), "--set",
            "leader.waypoints=[[0, 0, 0, 5], [1, 1000, 0, 5], [30, 1000, 0, 5]]")
    one_error_line(p, "leader.waypoints: the leader's path needs a thrust of")
    assert "the vehicle gives at most" in p.stderr


def test_verdict_names_each_criterion(tmp_path: Path) -> None:
    """metrics.json's verdict: every criterion with value, threshold and pass; converged is
    their conjunction; the CLI prints the failing ones, one line each."""
    out = tmp_path / "o"
    p = cli("run", "l1-torque-disturbance", "--out", str(out), "--no-plots",
            "--set", "compare=[]")
    assert p.returncode == 0, p.stderr
    m = json.loads((out / "metrics.json").read_text())
    v = m["verdict"]
    assert set(v) == {"completed", "radius_error_final", "separation", "settling", "tracking",
                      "ground"}
    assert m["converged"] is all(c["pass"] for c in v.values())
    # the disturbance keeps the formation unsettled until late in the run
    assert v["settling"]["pass"] is False and v["settling"]["value"] > v["settling"]["threshold"]
    assert v["completed"]["pass"] and v["ground"]["pass"]
    failed = [line for line in p.stdout.splitlines() if line.startswith("not met: ")]
    names = [line[len("not met: "):].split(":", 1)[0] for line in failed]
    assert names == [k for k, c in v.items() if not c["pass"]]
    s = v["settling"]
    assert f"not met: settling: {s['value']:.4g} > {s['threshold']:.4g} (" in p.stdout


def test_ground_collision_ends_the_run(tmp_path: Path) -> None:
    """A vehicle the baseline cannot hold against a large torque falls: the run ends at the
    ground with its own exit_status and exit code 1."""
    out = tmp_path / "o"
    p = cli("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=10",
            "--set", "uncertainty.torque=[0, 2, 0]", "--set", "control.rate_controller='baseline'")
    assert p.returncode == 1, p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"].startswith("ground collision: vehicle ")
    assert "below the ground plane z=0 m at t=" in m["exit_status"]
    assert m["simulated_time"] < 10.0 and m["verdict"]["ground"]["pass"] is False
    # without the ground plane the same flight goes on below it
    p = cli("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=3",
            "--set", "uncertainty.torque=[0, 2, 0]", "--set", "control.rate_controller='baseline'",
            "--set", "ground.enabled=false")
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "completed" and m["verdict"]["ground"]["threshold"] is None
    assert m["verdict"]["ground"]["pass"] is True


def read_until(proc: subprocess.Popen, text: str, timeout: float = 120.0) -> str:
    """Lines of the child's stderr up to the one holding ``text``."""
    seen = []
    end = time.monotonic() + timeout
    assert proc.stderr is not None
    while time.monotonic() < end:
        line = proc.stderr.readline()
        assert line, "".join(seen)
        seen.append(line)
        if text in line:
            return "".join(seen)
    raise AssertionError("".join(seen))


def test_big_outputs_are_announced_before_the_run(tmp_path: Path) -> None:
    """A day at 100 Hz: the sizes and the ways out come before the run starts; records that
    cannot fit in memory are refused."""
    out = tmp_path / "o"
    proc = start("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=86400")
    note = read_until(proc, "skyflock: note: this run records")
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=120)
    assert proc.returncode == 143
    assert "8,640,001 samples of 4 vehicles" in note and "--set output.timeseries=none" in note
    assert "GB of timeseries.parquet" in note  # output.timeseries = auto: Parquet this big
    (out / "metrics.json").write_text("kept")
    one_error_line(cli("run", "paper-fig3", "--out", str(out), "--set", "duration=86400",
                       "--set", "output.record_rate=1000", "--set", "output.timeseries=none"),
                   "output.record_rate: the run would hold about")
    assert (out / "metrics.json").read_text() == "kept"  # a refused run removes nothing


@pytest.mark.slow
def test_launch_stops_on_sigterm_with_what_the_agents_recorded(tmp_path: Path) -> None:
    """SIGTERM to `skyflock launch`: the agents stop, their records are merged and written,
    the launch says which signal and exits 143."""
    out = tmp_path / "o"
    proc = start("launch", "paper-fig6", "--out", str(out), "--no-plots", "--set",
                 "duration=60")
    wait_for(out / "launch.json")
    time.sleep(3.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"].startswith("interrupted by SIGTERM at t=")
    assert 0.5 < m["simulated_time"] < 60.0
    assert set(m["comms"]["agent_exit_codes"].values()) == {143}
    assert (out / "timeseries.csv").stat().st_size > 0


@pytest.mark.slow
def test_agent_stops_on_sighup(tmp_path: Path) -> None:
    """A hand-started agent (a closed ssh session: SIGHUP) writes its records and exits
    129."""
    proc = start("agent", "paper-fig6", "--id", "0", "--out", str(tmp_path), "--start-at",
                 f"{time.time() + 3.0:.3f}", "--set", "duration=60")
    time.sleep(7.0)
    proc.send_signal(signal.SIGHUP)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 129, err
    assert "vehicle 0: interrupted by SIGHUP at t=" in out
    stats = json.loads((tmp_path / "vehicle-0.json").read_text())
    assert stats["status"].startswith("interrupted by SIGHUP")


@pytest.mark.slow
def test_experiment_stops_on_sigint_with_the_rows_so_far(tmp_path: Path) -> None:
    """Ctrl-C during a loss sweep: the run in flight ends, its row is written, exit 130."""
    out = tmp_path / "o"
    proc = start("experiment", "loss", "paper-fig6", "--loss", "0,10", "--qos", "qos2",
                 "--seeds", "1", "--injector", "cyclone", "--set", "duration=30",
                 "--out", str(out))
    wait_for(out / "runs" / "qos2-loss0-seed1" / "launch.json")
    time.sleep(3.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    rows = (out / "loss.csv").read_text().splitlines()
    assert len(rows) == 2  # the header and the interrupted run, no second run
    assert not (out / "runs" / "qos2-loss10-seed1").exists()


def test_divergence_ends_the_run_with_exit_code_1(tmp_path: Path) -> None:
    """Without the ground and without drag, a vehicle the baseline cannot hold falls past
    the finite range (1e5 m): the run ends there, says so, exit code 1."""
    out = tmp_path / "o"
    p = cli("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=1000",
            "--set", "output.record_rate=1", "--set", "ground.enabled=false",
            "--set", "uncertainty.torque=[0, 2, 0]", "--set", "control.rate_controller='baseline'",
            "--set", "vehicle.drag_translational=0")
    assert p.returncode == 1, p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"].startswith("diverged: state left the finite range by t=")
    assert m["verdict"]["completed"]["pass"] is False and m["converged"] is False


def _agent_pid(launcher: int, vid: int) -> int:
    """The process id of vehicle ``vid``'s agent among the launcher's children."""
    kids = " ".join(p.read_text() for p in Path(f"/proc/{launcher}/task").glob("*/children"))
    for pid in map(int, kids.split()):
        args = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        if b"agent" in args and args[args.index(b"--id") + 1] == str(vid).encode():
            return pid
    raise AssertionError(f"no agent --id {vid} among {kids!r}")


@pytest.mark.slow
def test_an_agent_that_falls_behind_fails_the_realtime_criterion(tmp_path: Path) -> None:
    """One agent process stopped for 3 s (SIGSTOP: a process the machine does not run) flies
    its next ticks seconds behind the others' while it catches up: the launch's verdict has
    `realtime` failing with that agent's share of such ticks, and says so."""
    out = tmp_path / "o"
    proc = start("launch", "paper-fig6", "--out", str(out), "--no-plots", "--set",
                 "duration=12")
    wait_for(out / "launch.json")
    start_at = json.loads((out / "launch.json").read_text())["start_at"]
    while time.time() < start_at + 2.0:
        time.sleep(0.1)
    pid = _agent_pid(proc.pid, 2)
    os.kill(pid, signal.SIGSTOP)
    time.sleep(3.0)
    os.kill(pid, signal.SIGCONT)
    stdout, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    m = json.loads((out / "metrics.json").read_text())
    rt = m["verdict"]["realtime"]
    behind = {v: json.loads((out / "agents" / f"vehicle-{v}.json").read_text())["behind_ticks"]
              for v in range(4)}
    ticks = m["comms"]["ticks"]
    assert behind[2] >= 100 and rt["value"] == pytest.approx(sum(behind.values()) / ticks)
    assert rt["pass"] is False and rt["threshold"] == 0.01 and m["converged"] is False
    assert f"not met: realtime: {rt['value']:.4g} > 0.01 (" in stdout
