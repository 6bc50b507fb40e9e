"""The command line: outputs, one-line errors with exit code 2, Ctrl-C keeps what was recorded."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from skyflock import __version__
from skyflock.scenarios import from_dict, load

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing

CMD = [sys.executable, "-m", "skyflock"]


def cli(*args: str, cwd: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*CMD, *args], capture_output=True, text=True, cwd=cwd, timeout=timeout)


def test_version() -> None:
    """--version prints the package version."""
    p = cli("--version")
    assert p.returncode == 0 and p.stdout.strip() == f"skyflock {__version__}"


@pytest.mark.parametrize(("given", "seen"), [(None, "PASSIVE"), ("ACTIVE", "ACTIVE")])
def test_the_command_lets_openmp_threads_sleep(given: str | None, seen: str) -> None:
    """The skyflock command's process sets OMP_WAIT_POLICY=PASSIVE for Numba's threads,
    unless the environment already sets it."""
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if given:
        env["OMP_WAIT_POLICY"] = given
    code = ("import os, sys; sys.argv = ['skyflock', '--version']\n"
            "from skyflock.cli import entry\n"
            "try:\n    entry()\nexcept SystemExit:\n    print(os.environ['OMP_WAIT_POLICY'])")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=120, check=False)
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines() == [f"skyflock {__version__}", seen]


def test_scenarios_lists_paper_figures() -> None:
    """'skyflock scenarios' names every paper scenario with a description."""
    p = cli("scenarios")
    assert p.returncode == 0
    names = {line.split()[0]: line for line in p.stdout.splitlines()}
    for name in ("paper-fig3", "paper-fig7", "paper-fig8"):
        assert name in names and "Fig." in names[name]


def test_run_writes_metrics_timeseries_and_figures(tmp_path: Path) -> None:
    """A run leaves metrics.json (every documented key), timeseries.csv and the figures."""
    out = tmp_path / "o"
    p = cli("run", "paper-fig3", "--out", str(out), "--set", "duration=3")
    assert p.returncode == 0, p.stderr
    m = json.loads((out / "metrics.json").read_text())
    for key in (
        "formation_radius_error_final", "formation_radius_error_rms", "min_follower_separation",
        "leader_tracking_error_rms", "settling_time", "lyapunov_V_initial", "lyapunov_V_final",
        "l1_prediction_error_max", "l1_prediction_error_bound", "l1_norm_condition",
        "converged", "exit_status", "scenario",
    ):
        assert key in m, key
    assert m["exit_status"] == "completed"
    assert m["scenario"]["duration"] == 3.0
    for fig in ("trajectories.png", "formation.png", "l1.png"):
        assert (out / fig).stat().st_size > 10_000
    lines = (out / "timeseries.csv").read_text().splitlines()
    assert lines[0].startswith("t,vehicle,role,mode,x,y,z")
    assert len(lines) == 1 + 4 * 301  # 4 vehicles, 3 s at 100 Hz plus t = 0


def test_resolved_scenario_repeats_the_run(tmp_path: Path) -> None:
    """The scenario stored in metrics.json rebuilds exactly the scenario that ran."""
    out = tmp_path / "o"
    p = cli("run", "paper-fig7", "--out", str(out), "--no-plots",
            "--set", "duration=0.5", "--set", "compare=[]", "--set", "formation.radius=3.5")
    assert p.returncode == 0, p.stderr
    stored = json.loads((out / "metrics.json").read_text())["scenario"]
    expected = load("paper-fig7", ["duration=0.5", "compare=[]", "formation.radius=3.5"])
    assert from_dict(stored) == expected


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--set", "followers=0"], "followers: must be an integer in [1, 100000] (got 0)"),
        (["--set", "followers=five"], "followers: must be an integer"),
        (["--set", "vehicle.mass=-1"], "vehicle.mass: must be a number in (0, 1000]"),
        (["--set", "duration=nan"], "duration: must be a number"),
        (["--set", "formation.radius=true"], "formation.radius: must be a number"),
        (["--set", "formation.radus=3"],
         "formation.radus: unknown key; did you mean 'formation.radius'? (known in [formation]:"),
        (["--set", "colour=red"], "colour: unknown key"),
        (["--set", "followers=8", "--set", "formation.radius=2"],
         "formation.radius: 8 followers at spacing 2 m need radius >= 2.613 m (got 2)"),
        (["--set", "uncertainty.inertia=-2"],
         "uncertainty.inertia: must be a number in [-0.9, 10]"),
        (["--set", "control.rate_controller=mpc"],
         "control.rate_controller: must be one of 'l1', 'baseline', 'pid'"),
        (["--set", "vehicle.motor_force_max=0.5"], "vehicle.motor_force_max: must be >="),
        (["--set", "noequals"], "expected KEY=VALUE"),
    ],
)
def test_bad_override_is_one_line_exit_2(tmp_path: Path, args: list[str], fragment: str) -> None:
    """An invalid override exits 2 with one line naming the field and the allowed range."""
    p = cli("run", "paper-fig3", "--out", str(tmp_path / "o"), *args)
    assert p.returncode == 2
    assert p.stdout == ""
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("skyflock: error: ")
    assert fragment in lines[0]
    assert "Traceback" not in p.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("followers = 3\nduration = [", "not valid TOML"),
        ("followers = 3.5\n", "followers: must be an integer"),
        ("[formation]\nradius = -3\n", "formation.radius: must be a number in (0, 100000]"),
        ("formation = 3\n", "formation: must be a table"),
        ("[leader]\nstart = [0, 0]\n", "leader.start: must be a list of 3 finite numbers"),
        ("[leader]\ntrajectory = 'waypoints'\nwaypoints = [[0, 0, 0, 5]]\n",
         "leader.waypoints: needs at least 2"),
        ("[leader]\nwaypoints = [[1, 0, 0, 5], [0, 1, 0, 5]]\n", "times not increasing"),
        ("followers = 3\n[initial]\nradius = 1.0\n", "initial.radius:"),
    ],
)
def test_bad_file_is_one_line_exit_2(tmp_path: Path, text: str, fragment: str) -> None:
    """An invalid scenario file exits 2 with one line, no traceback."""
    f = tmp_path / "bad.toml"
    f.write_text(text)
    p = cli("run", str(f), "--out", str(tmp_path / "o"))
    assert p.returncode == 2
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert fragment in p.stderr and "Traceback" not in p.stderr


def test_unknown_scenario_name_lists_builtins() -> None:
    """A scenario name that does not exist says which ones do."""
    p = cli("run", "paper-fig99")
    assert p.returncode == 2 and "built-in: " in p.stderr and "paper-fig3" in p.stderr


@pytest.mark.parametrize(("only", "scenario", "what", "marker"), [
    ("run", "paper-fig3", "the run's loop", "warm-builtin"),
    ("agents", "paper-fig6", "the agents' kernels", "warm-agents"),
])
def test_compile_leaves_the_kernels_in_the_runs_cache(only: str, scenario: str, what: str,
                                                      marker: str) -> None:
    """'skyflock compile SCENARIO --only PART' says what it made ready, in the cache folder
    every run of this version loads from, and leaves that folder's mark of a finished pass
    (the mark that lets processes started together load side by side)."""
    from skyflock.jit import CACHE_DIR

    p = cli("compile", scenario, "--only", only, "--set", "followers=2")
    assert p.returncode == 0, p.stderr
    ready, cache = p.stdout.splitlines()
    assert ready.startswith(f"{what} of {scenario}: ready in ") and ready.endswith(" s")
    assert cache == f"cache: {CACHE_DIR}"
    assert (CACHE_DIR / marker).exists()


@pytest.mark.parametrize(("args", "fragment"), [
    (["paper-fig99"], "scenario: unknown name 'paper-fig99'"),
    (["paper-fig3", "--set", "followers=-1"], "followers"),
    (["paper-fig3", "--only", "figures"], "--only: invalid choice: 'figures'"),
])
def test_compile_refuses_bad_input_in_one_line(args: list[str], fragment: str) -> None:
    """A bad scenario, override or part is one line on stderr, exit 2, before compiling."""
    p = cli("compile", *args)
    assert p.returncode == 2 and p.stdout == ""
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert fragment in p.stderr and "Traceback" not in p.stderr


def test_progress_bar_absent_without_terminal(tmp_path: Path) -> None:
    """When stderr is not a terminal no progress bar is drawn."""
    p = cli("run", "paper-fig3", "--out", str(tmp_path / "o"), "--no-plots", "--set", "duration=60")
    assert p.returncode == 0
    assert "sim s" not in p.stderr and "\r" not in p.stderr
    assert os.path.exists(tmp_path / "o" / "metrics.json")


def test_progress_bar_on_a_terminal(tmp_path: Path) -> None:
    """On a terminal, a run longer than a few seconds draws a progress bar on stderr."""
    import pty

    master, slave = pty.openpty()
    proc = subprocess.Popen(
        # long enough in wall time for the bar's 2 s delay at a few hundred times real time
        [*CMD, "run", "paper-fig3", "--out", str(tmp_path / "o"), "--no-plots",
         "--set", "duration=5000", "--set", "output.record_rate=1"],
        stdout=subprocess.DEVNULL, stderr=slave, stdin=subprocess.DEVNULL,
    )
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=120)
    os.close(master)
    text = b"".join(chunks).decode(errors="replace")
    assert proc.returncode == 0
    assert "sim s" in text and "%" in text


def test_l1_norm_condition_violation_warns(tmp_path: Path) -> None:
    """A filter too slow for the Lipschitz bound triggers a clear warning and is reported."""
    out = tmp_path / "o"
    p = cli("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=0.2",
            "--set", "l1.filter_gain=0.05", "--set", "l1.reference_pole=20")
    assert p.returncode == 0, p.stderr
    assert "warning: L1-norm condition (eq. 24) violated" in p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["l1_norm_condition"] >= 1.0 and m["l1_norm_condition_holds"] is False
