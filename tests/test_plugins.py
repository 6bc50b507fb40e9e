"""User rate controllers named in a scenario ("package.module:Name", the RateLaw contract)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from skyflock.control.contracts import RateLaw
from skyflock.control.plugins import BUILTIN_RATE_LAWS
from skyflock.scenarios import ScenarioError, load
from skyflock.sim.engine import simulate

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing (but the tests marked serial)

ROOT = Path(__file__).resolve().parents[1]
FAST = ["duration=3", "transport='ideal'", "compare=[]"]


def _cli(*args: str, cwd: Path = ROOT, path: str = "") -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (path, str(ROOT)) if p))
    return subprocess.run([sys.executable, "-m", "skyflock", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def test_builtin_laws_are_rate_laws() -> None:
    """L1, the baseline and PID are written against the RateLaw contract."""
    for law in BUILTIN_RATE_LAWS.values():
        assert isinstance(law(), RateLaw)
        assert callable(law.update) and hasattr(law, "Params")


@pytest.mark.slow
@pytest.mark.parametrize("name,spec", [("l1", "skyflock.control.l1:L1Law"),
                                       ("pid", "skyflock.control.pid:PidLaw")])
def test_a_builtin_named_as_a_user_law_flies_the_same_run(name: str, spec: str) -> None:
    """A built-in law through the user-law path (its update compiled into copies of the
    loops) gives the built-in path's states exactly."""
    a = simulate(load("paper-fig8", [*FAST, f"control.rate_controller='{name}'"]))
    b = simulate(load("paper-fig8", [*FAST, f"control.rate_controller='{spec}'"]))
    assert a.exit_status == b.exit_status == "completed"
    assert np.array_equal(a.states, b.states)


@pytest.mark.slow
def test_example_rate_controller_through_the_cli(tmp_path: Path) -> None:
    """examples/rates.py:NdiRate flies paper-fig3 from `skyflock run`, its [rate_params]
    set with --set, and the formation converges."""
    out = tmp_path / "o"
    p = _cli("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=10",
             "--set", "control.rate_controller=examples.rates:NdiRate",
             "--set", "rate_params.bandwidth=60")
    assert p.returncode == 0, p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["converged"] and m["exit_status"] == "completed"
    assert m["scenario"]["control"]["rate_controller"] == "examples.rates:NdiRate"
    assert m["scenario"]["rate_params"] == {"bandwidth": 60}


@pytest.mark.serial
@pytest.mark.slow
def test_example_rate_controller_in_agents(tmp_path: Path) -> None:
    """The same user law flies one process per vehicle (`skyflock launch`)."""
    out = tmp_path / "l"
    p = _cli("launch", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=5",
             "--set", "control.rate_controller=examples.rates:NdiRate",
             "--set", f"dds.domain_id={90 + os.getpid() % 50}")
    assert p.returncode == 0, p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "completed"
    assert m["formation_radius_error_final"] < 0.5


BAD_LAWS = {
    "nomethods": "class Law:\n    Params = None\n",
    "noparams": textwrap.dedent("""
        class Law:
            Params = dict
            gains = initial = update = staticmethod(lambda *a: None)
        """),
}


@pytest.mark.parametrize("spec,overrides,message", [
    ("nosuchpkg.rates:X", [], "cannot import 'nosuchpkg.rates'"),
    ("examples.rates:Nothing", [], "module 'examples.rates' has no 'Nothing'"),
    ("examples.rates:NdiRate", ["rate_params.gain=3"], "rate_params.gain: unknown key"),
    ("badlaws_nomethods:Law", [], "lacks the RateLaw method(s) gains, initial, update"),
    ("badlaws_noparams:Law", [], "Params must be a dataclass"),
    ("not a spec", [], "control.rate_controller: must be one of"),
])
def test_a_bad_user_law_is_one_line_exit_2(tmp_path: Path, spec, overrides, message) -> None:
    """A law that cannot be imported or lacks the contract stops before the run: one line,
    exit 2, naming the law."""
    for name, text in BAD_LAWS.items():
        (tmp_path / f"badlaws_{name}.py").write_text(text)
    args = ["run", "paper-fig3", "--out", str(tmp_path / "o"), "--set",
            f"control.rate_controller={spec!r}"]
    for o in overrides:
        args += ["--set", o]
    p = _cli(*args, path=str(tmp_path))
    assert p.returncode == 2, p.stdout + p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], p.stderr


NAN_LAW = textwrap.dedent("""
    from dataclasses import dataclass
    from typing import NamedTuple
    from skyflock.jit import njit

    @dataclass(frozen=True)
    class P:
        after: float = 100  # steps before it fails

    class G(NamedTuple):
        after: float

    class S(NamedTuple):
        steps: float

    @njit(cache=True)
    def update(g, s, rates, rate_ref, applied, has_applied):
        bad = s.steps >= g.after
        t = float("nan") if bad else 0.0
        return S(s.steps + 1.0), (t, 0.0, 0.0)

    class Law:
        Params = P
        gains = staticmethod(lambda p, vehicle, dt: G(float(p.after)))
        initial = staticmethod(lambda g, rates: S(0.0))
        update = staticmethod(update)
    """)


@pytest.mark.slow
def test_a_law_that_returns_nan_stops_the_run_and_keeps_its_records(tmp_path: Path) -> None:
    """A NaN torque mid-flight stops the run: one line naming the law, the vehicle and the
    time, exit 2, and metrics.json and the time series up to then are written."""
    (tmp_path / "nanlaw.py").write_text(NAN_LAW)
    out = tmp_path / "o"
    p = _cli("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=5",
             "--set", "control.rate_controller='nanlaw:Law'", path=str(tmp_path))
    assert p.returncode == 2, p.stdout + p.stderr
    assert "control.rate_controller 'nanlaw:Law' gave a non-finite torque" in p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"].startswith("stopped: control.rate_controller 'nanlaw:Law'")
    assert (out / "timeseries.csv").stat().st_size > 0


def test_rate_params_need_a_user_law() -> None:
    """[rate_params] with a built-in controller is refused in one line."""
    with pytest.raises(ScenarioError, match="rate_params: only a user law named in"):
        load("paper-fig3", ["rate_params.bandwidth=3"])


def test_example_path_derivatives_are_consistent() -> None:
    """FigureEight's velocity and acceleration are the derivatives of its position."""
    from examples.paths import FigureEight, FigureEightParams

    path, h = FigureEight(FigureEightParams()), 1e-5
    for t in (0.5, 2.0, 3.9, 7.3, 15.0):
        (p0, _, _), (p1, v1, a1), (p2, _, _) = (path.sample(t + d) for d in (-h, 0.0, h))
        np.testing.assert_allclose((p2 - p0) / (2 * h), v1, atol=1e-6)
        np.testing.assert_allclose((p2 - 2 * p1 + p0) / h**2, a1, atol=1e-3)


@pytest.mark.slow
def test_example_path_through_the_cli(tmp_path: Path) -> None:
    """examples/paths.py:FigureEight is flown from `skyflock run`: the leader tracks it."""
    out = tmp_path / "o"
    p = _cli("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=20",
             "--set", "leader.trajectory=examples.paths:FigureEight",
             "--set", "trajectory_params.width=6", "--set", "formation.damping_mode=relative")
    assert p.returncode == 0, p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "completed"
    assert m["leader_tracking_error_rms"] < 0.05
    assert m["scenario"]["trajectory_params"] == {"width": 6}


@pytest.mark.parametrize("spec,overrides,message", [
    ("examples.paths:Nope", [], "leader.trajectory: 'examples.paths:Nope': module"),
    ("examples.paths:FigureEight", ["trajectory_params.size=3"],
     "trajectory_params.size: unknown key"),
    ("examples.paths:FigureEight", ["trajectory_params.period=-1"],
     "FigureEight(params) failed (ValueError: period and ramp must be > 0 s)"),
])
def test_a_bad_user_path_is_one_line_exit_2(tmp_path: Path, spec, overrides, message) -> None:
    """A path that cannot be built stops before the run: one line, exit 2."""
    args = ["run", "paper-fig3", "--out", str(tmp_path / "o"), "--set",
            f"leader.trajectory={spec!r}"]
    for o in overrides:
        args += ["--set", o]
    p = _cli(*args)
    assert p.returncode == 2, p.stdout + p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], p.stderr


@pytest.mark.slow
def test_the_ring_named_as_a_user_law_flies_the_same_run() -> None:
    """The built-in ring through the user-law path (its pull and error compiled into copies
    of the control-rate loop) gives the built-in path's states exactly."""
    a = simulate(load("paper-fig3", FAST))
    b = simulate(load("paper-fig3", [*FAST, "formation.law='skyflock.formation.laws:RingLaw'"]))
    assert a.exit_status == b.exit_status == "completed"
    assert np.array_equal(a.states, b.states)
    assert np.array_equal(a.radius_error, b.radius_error)


@pytest.mark.slow
def test_example_formation_law_through_the_cli(tmp_path: Path) -> None:
    """examples/laws.py:Column from `skyflock run`: every follower ends in file behind the
    moving leader (the formation error is the law's own), no two ever collide."""
    out = tmp_path / "o"
    args = ["run", "wedge-line", "--out", str(out), "--no-plots", "--set", "duration=25",
            "--set", "formation.law=examples.laws:Column", "--set", "formation_params.gap=3",
            "--set", "followers=4"]
    p = _cli(*args)
    assert p.returncode == 0, p.stderr
    again = _cli(*args)  # a second process loads the copies the first one cached
    assert again.returncode == 0, again.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "completed"
    assert m["formation_radius_error_final"] < 0.05
    # the slots go by id, not by who is nearest: paths cross while the file forms, and the
    # repulsion keeps them apart (1.43 m measured, L = 2 m)
    assert m["min_follower_separation"] > 1.0


@pytest.mark.parametrize("overrides,message", [
    (["formation.law='examples.laws:Nope'"], "formation.law: 'examples.laws:Nope': module"),
    (["formation.law='examples.laws:Column'", "formation_params.gap=1"],
     "gains() failed (ValueError: gap 1 m is below the spacing 2 m)"),
    (["formation_params.gap=3"], "formation_params: only a user law named in formation.law"),
])
def test_a_bad_user_formation_law_is_one_line_exit_2(tmp_path: Path, overrides, message) -> None:
    """A formation law that cannot be used stops before the run: one line, exit 2."""
    args = ["run", "paper-fig3", "--out", str(tmp_path / "o")]
    for o in overrides:
        args += ["--set", o]
    p = _cli(*args)
    assert p.returncode == 2, p.stdout + p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], p.stderr


@pytest.mark.slow
def test_builtin_caches_never_name_a_user_module(tmp_path: Path) -> None:
    """After runs with user laws, no cache index of the built-in loops names the user's
    module (a process where it is not importable could not read that index)."""
    mod = tmp_path / "mods"
    mod.mkdir()
    (mod / "nanlaw.py").write_text(NAN_LAW.replace("after: float = 100", "after: float = 1e9"))
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join((str(mod), str(ROOT))))
    # one run with both kinds of user law: the first process to compile the built-in loops
    # into this cache is one where a user's rate law and formation law are loaded
    over = ["control.rate_controller='nanlaw:Law'", "formation.law='examples.laws:Column'",
            "followers=2"]
    args = [sys.executable, "-m", "skyflock", "run", "paper-fig3", "--no-plots", "--out",
            str(tmp_path / "o"), "--set", "duration=1"]
    for o in over:
        args += ["--set", o]
    p = subprocess.run(args, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    ours = {"sim", "control", "formation", "dynamics", "comms", "skyflock", "vec3"}
    indexes = [f for f in (tmp_path / "cache").rglob("*.nbi")  # skyflock's own, built-in
               if "user-laws-" not in str(f) and f.parent.name.split("_")[0] in ours]
    assert indexes
    for f in indexes:
        data = f.read_bytes()
        assert b"nanlaw" not in data and b"examples.laws" not in data, f


@pytest.mark.slow
def test_a_plain_python_rate_controller_flies_through_the_cli(tmp_path: Path) -> None:
    """examples/python_rates.py:PythonPi, which Numba cannot compile, is called in Python from
    the compiled loop at every step: the formation converges, as with the compiled PID."""
    from examples.python_rates import PythonPi
    from skyflock.control.plugins import compilable

    s = load("paper-fig3", ["control.rate_controller='examples.python_rates:PythonPi'"])
    assert not compilable(PythonPi, PythonPi.gains(PythonPi.Params(), s.vehicle, 1e-3))
    out = tmp_path / "o"
    p = _cli("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=8",
             "--set", "control.rate_controller=examples.python_rates:PythonPi")
    assert p.returncode == 0, p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["converged"] and m["exit_status"] == "completed"


@pytest.mark.slow
def test_the_pd_named_as_a_user_position_controller_flies_the_same_run() -> None:
    """The built-in PD through the user-law path gives the built-in path's states exactly."""
    a = simulate(load("paper-fig8", FAST))
    b = simulate(load("paper-fig8", [*FAST,
                                     "control.position_controller='skyflock.control.cascade:PdLaw'"]))
    assert a.exit_status == b.exit_status == "completed"
    assert np.array_equal(a.states, b.states)


@pytest.mark.slow
def test_example_position_controller_limits_the_leaders_speed(tmp_path: Path) -> None:
    """examples/positions.py:SpeedLimited from `skyflock run`: a waypoint 20 m away is flown
    at no more than its max_speed (the PD would go faster), and the run completes."""
    out = tmp_path / "o"
    args = ["run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=14",
            "--set", "leader.trajectory=waypoints",
            "--set", "leader.waypoints=[[0, 0, 0, 5], [1, 20, 0, 5]]",
            "--set", "formation.damping_mode=relative"]
    p = _cli(*args, "--set", "control.position_controller=examples.positions:SpeedLimited",
             "--set", "position_params.max_speed=2")
    assert p.returncode == 0, p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "completed"
    import csv
    with open(out / "timeseries.csv") as fh:
        speeds = [math.hypot(float(r["vx"]), float(r["vy"])) for r in csv.DictReader(fh)
                  if r["vehicle"] == "0"]
    assert 1.9 < max(speeds) <= 2.0 * 1.05
