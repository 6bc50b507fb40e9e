"""skyflock sweep: rows on a process pool and on a Dask LocalCluster equal single runs, resume
runs only what is missing, a failing cell is a row, a stop signal keeps the finished rows,
bad input is one line.

Every run is tiny (paper-fig3, 2 followers, 1 s) so the real worker processes, not the
simulation, are what is exercised.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from skyflock import cli

ROOT = Path(__file__).resolve().parent.parent
CMD = [sys.executable, "-m", "skyflock"]
TINY = ["--set", "duration=1", "--set", "followers=2"]
# metrics that depend on the wall clock, not on the run
WALL = {"wall_time", "real_time_factor"}


def _have(module: str) -> bool:
    try:
        __import__(module)
    except ImportError:
        return False
    return True


needs_dask = pytest.mark.skipif(not _have("distributed"),
                                reason="dask.distributed not installed (pip install "
                                "'skyflock[sweep]')")
needs_pyarrow = pytest.mark.skipif(not _have("pyarrow"), reason="pyarrow not installed")


def _sweep(args: list[str], env: dict | None = None, timeout: float = 240.0):
    return subprocess.run([*CMD, "sweep", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, env=env)


def _csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _single_run(tmp_path: Path, overrides: list[str]) -> dict:
    out = tmp_path / "single"
    sets = [x for o in overrides for x in ("--set", o)]
    p = subprocess.run([*CMD, "run", "paper-fig3", *sets, "--no-plots", "--out", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode in (0, 1), p.stderr
    return json.loads((out / "metrics.json").read_text())


@needs_pyarrow
@pytest.mark.parametrize("engine", ["local", pytest.param("dask", marks=needs_dask)])
def test_sweep_row_equals_a_single_run(tmp_path: Path, engine: str) -> None:
    """On 2 workers (local: forked from the sweep; dask: a LocalCluster), a row's metrics are
    bit-identical to skyflock run's with the same overrides (seed included); the Parquet and
    CSV tables agree."""
    import pyarrow.parquet as pq

    out = tmp_path / "sw"
    p = _sweep(["paper-fig3", "--grid", "formation.radius=3,4", "--seeds", "2", *TINY,
                "--engine", engine, "--workers", "2", "--no-plots", "--out", str(out)])
    assert p.returncode == 0, p.stdout + p.stderr
    rows = pq.read_table(out / "sweep.parquet").to_pylist()
    assert [(r["formation.radius"], r["seed"]) for r in rows] == [(3, 0), (3, 1), (4, 0), (4, 1)]
    assert all(r["status"] == "ok" for r in rows)
    m = _single_run(tmp_path, ["duration=1", "followers=2", "formation.radius=4", "seed=1"])
    row = rows[3]
    scalars = {k: v for k, v in m.items() if v is None or isinstance(v, (bool, int, float, str))}
    assert len(scalars) > 15
    for k, v in scalars.items():
        if k not in WALL:
            assert row[k] == v, (k, row[k], v)
    assert row["l1_bound_assumptions.sigma_max"] == m["l1_bound_assumptions"]["sigma_max"]
    text = _csv(out / "sweep.csv")[3]
    assert float(text["formation_radius_error_rms"]) == m["formation_radius_error_rms"]
    run_m = json.loads(next((out / "runs").glob("0003-*/metrics.json")).read_text())
    assert run_m["formation_radius_error_final"] == m["formation_radius_error_final"]


PROBE = """
import json, os, sys, threading, time
from pathlib import Path
from skyflock.experiments.sweep import SweepSpec, jobs, warm_job
from skyflock.experiments.sweep_engines import EngineConfig, results, start_method

def probe(job):
    from skyflock.jit import thread_cap
    from skyflock.sim import tick_loop
    # a job this short could all go to one worker: each waits until two workers hold one
    seen = Path(sys.argv[1]) / "pids"
    seen.mkdir(exist_ok=True)
    (seen / str(os.getpid())).touch()
    end = time.monotonic() + 60
    while len(list(seen.iterdir())) < 2 and time.monotonic() < end:
        time.sleep(0.01)
    return {"loaded": len(tick_loop.run_ticks.signatures), "cap": thread_cap(),
            "pid": os.getpid()}

todo = jobs(SweepSpec("paper-fig3", seeds=(0, 1, 2, 3)), Path(sys.argv[1]))
method = start_method()
rows = [r for _, r in results(EngineConfig("local", 2), probe, todo, warm_job)]
print(json.dumps({"method": method, "rows": rows}))
"""


def test_local_workers_are_forked_with_the_loop_loaded_and_a_share_of_the_cores(
        tmp_path: Path) -> None:
    """From a process with one thread, the pool's workers are forked once the first run's
    loop is loaded: each starts with it loaded (no interpreter, import or cache load of its
    own) and steps its physics on its share of the cores."""
    p = subprocess.run([sys.executable, "-c", PROBE, str(tmp_path)], cwd=ROOT,
                       capture_output=True, text=True, timeout=240)
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout.splitlines()[-1])
    assert got["method"] == "fork"
    rows = got["rows"]
    assert len(rows) == 4 and all(r["loaded"] >= 1 for r in rows), rows
    assert {r["cap"] for r in rows} == {max(1, (os.cpu_count() or 1) // 2)}
    assert len({r["pid"] for r in rows}) == 2


FORK_CHECK = """
import os, sys, threading
import numpy as np
from numba import njit, prange
from skyflock.experiments.sweep_engines import start_method

@njit(parallel=True)
def total(a):
    s = 0.0
    for i in prange(a.size):
        s += a[i]
    return s

print(start_method())
total(np.ones(1000))  # Numba's threads started, on the layer the environment asks for
print(start_method())
if start_method() == "fork":
    pid = os.fork()
    if pid == 0:
        os._exit(0 if total(np.ones(1000)) == 1000.0 else 3)
    print(os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]))
t = threading.Thread(target=threading.Event().wait, args=(5,), daemon=True)
t.start()
print(start_method())
"""


@pytest.mark.parametrize("layer, says", [("", "fork"), ("workqueue", "fork"),
                                         ("omp", "spawn")])
def test_workers_are_spawned_where_a_fork_is_unsafe(layer: str, says: str) -> None:
    """Forked only where the child can run compiled code: not when Numba's threads run (or
    are asked to run) on GNU OpenMP, whose children end at once, and not while another
    thread runs. Unless the environment names a layer, the threads start on a fork-safe one
    once a sweep has asked, and a child forked after they started runs a parallel loop."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_THREADING_LAYER"}
    if layer:
        env["NUMBA_THREADING_LAYER"] = layer
    p = subprocess.run([sys.executable, "-c", FORK_CHECK], cwd=ROOT, capture_output=True,
                       text=True, timeout=240, env=env)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.split()
    assert lines[:2] == [says, says]
    assert lines[2:] == (["0", "spawn"] if says == "fork" else ["spawn"])


@needs_dask
def test_dask_local_cluster_listens_on_loopback_only(tmp_path: Path) -> None:
    """The LocalCluster's scheduler, workers and HTTP routes are on 127.0.0.1, no dashboard;
    a sweep given its address (--scheduler) runs on it."""
    from skyflock.experiments.sweep_engines import EngineConfig, _dask_client

    client, cluster = _dask_client(EngineConfig("dask", 1))
    try:
        p = _sweep(["paper-fig3", *TINY, "--engine", "dask", "--scheduler",
                    cluster.scheduler_address, "--no-plots", "--out", str(tmp_path / "sw")])
        assert p.returncode == 0, p.stdout + p.stderr
        (row,) = _csv(tmp_path / "sw" / "sweep.csv")
        assert row["status"] == "ok" and row["exit_status"] == "completed"
        info = client.scheduler_info()
        addrs = [info["address"], *info["workers"]]
        assert addrs and all(a.startswith("tcp://127.0.0.1:") for a in addrs), addrs
        assert all(s.getsockname()[0] == "127.0.0.1"
                   for s in cluster.scheduler.http_server._sockets.values())
        # the scheduler's HTTP routes (its "dashboard" service) answer health, not the dashboard
        port = info["services"]["dashboard"]
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=10) as r:
            assert r.read() == b"ok"
        with pytest.raises(urllib.error.HTTPError, match="404"):
            urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=10)
    finally:
        client.close()
        cluster.close()


def test_local_sweep_writes_table_summary_and_figures(tmp_path: Path) -> None:
    """The process pool: one row per cell and seed, swept keys first, the summary's interval
    per cell, a figure per varying metric; the table equals the runs' metrics.json."""
    out = tmp_path / "sw"
    p = _sweep(["paper-fig3", "--grid", "followers=2,3", "--seeds", "2", "--set", "duration=1",
                "--workers", "2", "--out", str(out)])
    assert p.returncode == 0, p.stdout + p.stderr
    rows = _csv(out / "sweep.csv")
    assert [(r["followers"], r["seed"]) for r in rows] == [("2", "0"), ("2", "1"), ("3", "0"),
                                                          ("3", "1")]
    assert list(rows[0])[:6] == ["followers", "seed", "status", "error", "exit_status",
                                 "run_wall_time"]
    for r, d in zip(rows, sorted((out / "runs").iterdir()), strict=True):
        m = json.loads((d / "metrics.json").read_text())
        assert float(r["min_follower_separation"]) == m["min_follower_separation"]
        assert m["scenario"]["followers"] == int(r["followers"])
    summary = (out / "summary.md").read_text()
    assert "## formation_radius_error_rms" in summary and "95 % interval" in summary
    assert summary.count("| 2 | 2 |") >= 1  # followers=2, n=2
    assert (out / "figures" / "formation_radius_error_rms.png").stat().st_size > 5_000
    assert not (out / "figures" / "l1_g_norm.png").exists()  # the same in every run


def test_failing_cell_is_a_row_with_its_error(tmp_path: Path) -> None:
    """A run that raises (here: its folder cannot be made, a file is in the way) is a row with
    status failed and its error; the other cell runs; the sweep exits 1; --resume runs the
    failed row again, and only it."""
    out = tmp_path / "sw"
    args = ["paper-fig3", "--grid", "formation.radius=3,4", *TINY, "--workers", "2",
            "--no-plots", "--out", str(out)]
    blocker = out / "runs" / "0001-formation.radius=4"
    blocker.parent.mkdir(parents=True)
    blocker.write_text("in the way")
    p = _sweep(args)
    assert p.returncode == 1, p.stdout + p.stderr
    ok, bad = _csv(out / "sweep.csv")
    assert ok["status"] == "ok" and ok["exit_status"] == "completed" and ok["error"] == ""
    assert bad["status"] == "failed" and bad["exit_status"] == "failed"
    assert bad["error"].startswith("FileExistsError: ") and str(blocker) in bad["error"]
    assert bad["formation_radius_error_rms"] == ""  # no metrics: the run did not finish
    assert "(2 run now, 0 resumed, 1 failed)" in p.stdout
    blocker.unlink()
    again = _sweep([*args, "--resume"])
    assert again.returncode == 0, again.stdout + again.stderr
    assert "(1 run now, 1 resumed, 0 failed)" in again.stdout
    assert [r["status"] for r in _csv(out / "sweep.csv")] == ["ok", "ok"]


def test_sigint_keeps_finished_rows_and_resume_runs_the_rest(tmp_path: Path) -> None:
    """SIGINT to a running skyflock sweep: exit 130, every finished row in sweep.csv; then
    --resume runs exactly the missing ones and the table is whole."""
    out = tmp_path / "sw"
    args = ["paper-fig3", "--grid", "formation.radius=3,4", "--seeds", "3",
            "--set", "duration=6", "--set", "followers=2", "--workers", "1", "--no-plots",
            "--out", str(out)]
    proc = subprocess.Popen([*CMD, "sweep", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    journal = out / "rows.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if journal.is_file() and journal.read_text().count("\n") >= 1:
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stdout + stderr
    rows = _csv(out / "sweep.csv")
    done = len(journal.read_text().splitlines())
    assert 1 <= len(rows) == done < 6 and all(r["status"] == "ok" for r in rows)
    assert "stopped by SIGINT" in stdout
    p = _sweep([*args, "--resume"])
    assert p.returncode == 0, p.stdout + p.stderr
    assert f"({6 - done} run now, {done} resumed, 0 failed)" in p.stdout
    rows = _csv(out / "sweep.csv")
    assert len({(r["formation.radius"], r["seed"]) for r in rows}) == len(rows) == 6


@pytest.mark.parametrize("bad, msg", [
    (["--grid", "formation.radiuss=3,4"], "formation.radiuss: unknown key; did you mean "
     "'formation.radius'?"),
    (["--grid", "formation.radius=3,-1"], "--grid formation.radius=-1: formation.radius:"),
    (["--grid", "formation.radius"], "--grid 'formation.radius': expected KEY=V1,V2,..."),
    (["--seeds", "0"], "--seeds: must be an integer >= 1 (got 0)"),
    (["--workers", "0"], "--workers: must be an integer >= 1 (got 0)"),
    (["--engine", "nosuch"], "--engine: choose one of local, dask (got 'nosuch')"),
    (["--scheduler", "tcp://127.0.0.1:8786"], "--scheduler: needs --engine dask"),
    (["--seeds", "2", "--grid", "seed=1,2"], "--grid seed: the seed key is swept by --seeds"),
])
def test_bad_input_is_one_line(tmp_path: Path, capsys, bad: list[str], msg: str) -> None:
    """Bad sweep arguments: one line naming the option and what it accepts, exit 2, nothing
    run or written."""
    out = tmp_path / "sw"
    code = cli.main(["sweep", "paper-fig3", *bad, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and msg in err, err
    assert not out.exists()


def test_dask_engine_without_dask_is_one_line(tmp_path: Path, capsys, monkeypatch) -> None:
    """--engine dask where dask.distributed cannot be imported: one line, exit 2."""
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    code = cli.main(["sweep", "paper-fig3", "--engine", "dask", "--out", str(tmp_path / "sw")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "--engine dask: needs dask.distributed: pip install 'skyflock[sweep]'" in err
