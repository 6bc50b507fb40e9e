"""The command line's one-line messages: what a mistyped key, value, scenario, interface or
monitor call gets told, and the start layout chosen when the user chose none. Each case runs
``skyflock`` as a child process (DDS participants real, on loopback) and checks the exact line
and the exit status."""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from skyflock.comms.config import new_tag
from skyflock.scenarios import builtin_scenarios, from_dict, load

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing (but the tests marked serial)

CMD = [sys.executable, "-m", "skyflock"]
BUILTIN = ", ".join(builtin_scenarios())
HERE = ", ".join(sorted(name for _, name in socket.if_nameindex()))
FORMATION_KEYS = ("altitude_offset, center_gain, damping, damping_mode, law, plane, radius, "
                  "repulsion_gain, safety, safety_accel, safety_alpha1, safety_alpha2, "
                  "safety_barrier, safety_braking, safety_fraction, safety_gamma, "
                  "safety_range, spacing, wedge_angle_deg")
SECTIONS = ("[battery], [control], [dds], [energy], [failover], [failsafe], [faults], [formation], "
            "[ground], [initial], [l1], [leader], [motors], [output], [physics], [pid], [qos], "
            "[ros2], [sensors], [uncertainty], [vehicle], [wind]")


def cli(*args: str, cwd: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*CMD, *args], capture_output=True, text=True, cwd=cwd, timeout=timeout)


def one_error(p: subprocess.CompletedProcess, code: int = 2) -> str:
    """The single stderr line of a refused command (nothing else printed, no traceback)."""
    assert p.returncode == code, (p.returncode, p.stdout, p.stderr)
    assert p.stdout == "" and "Traceback" not in p.stderr
    lines = p.stderr.splitlines()
    assert len(lines) == 1, p.stderr
    return lines[0]


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (["--set", "formation=3"],
         f"formation: is a section; set one of its keys as formation.KEY=VALUE (keys in "
         f"[formation]: {FORMATION_KEYS}) (got 3)"),
        (["--set", "transport=dsd"],
         "transport: must be one of 'ideal', 'dds' (got 'dsd'; did you mean 'dds'?)"),
        (["--set", "formation.radus=3"],
         f"formation.radus: unknown key; did you mean 'formation.radius'? (known in "
         f"[formation]: {FORMATION_KEYS})"),
        (["--set", "formaton.radius=3"],
         f"formaton.radius: unknown section [formaton]; did you mean 'formation.radius'? "
         f"(sections: {SECTIONS})"),
        (["--set", "formation.plane=3D"],
         "formation.plane: must be one of 'horizontal', '3d' (got '3D'; did you mean '3d'?)"),
        (["--set", "control.rate_controller=l2"],
         "control.rate_controller: must be one of 'l1', 'baseline', 'pid' or "
         "'package.module:Name' (got 'l2'; did you mean 'l1'?)"),
        (["--set", 'compare=["pdi"]'],
         "compare: must be a list drawn from 'baseline', 'pid', 'nominal' (got ['pdi']; did you "
         "mean 'pid'?)"),
        (["--set", "seed=-1"], "seed: must be an integer in [0, 9223372036854775807] (got -1)"),
    ],
)
def test_override_messages(tmp_path: Path, args: list[str], line: str) -> None:
    """A section used as a key, a typo in a key, a section or a choice: one exact line, exit 2."""
    p = cli("run", "paper-fig3", "--out", str(tmp_path / "o"), *args)
    assert one_error(p) == f"skyflock: error: {line}"
    assert not (tmp_path / "o").exists()


def test_misspelt_section_in_a_file(tmp_path: Path) -> None:
    """A table of the file that is no section is named as one, with the closest section."""
    f = tmp_path / "s.toml"
    f.write_text("followers = 3\n[formaton]\nradius = 3.0\n")
    assert one_error(cli("run", str(f))) == (
        f"skyflock: error: [formaton]: unknown section; did you mean [formation]? (sections: "
        f"{SECTIONS})")


def test_directory_as_scenario(tmp_path: Path) -> None:
    """A directory given as the scenario is called a directory, not a missing file."""
    assert one_error(cli("run", str(tmp_path))) == (
        f"skyflock: error: scenario: {str(tmp_path)!r} is a directory; expected a TOML file or a "
        f"built-in name (built-in: {BUILTIN})")


def test_misspelt_scenario_name() -> None:
    """An unknown scenario name gets the closest built-in name."""
    assert one_error(cli("run", "paper-fig33")) == (
        f"skyflock: error: scenario: unknown name 'paper-fig33'; did you mean 'paper-fig3'? "
        f"(built-in: {BUILTIN})")


@pytest.mark.serial
@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["run", "paper-fig5", "--interface", "nosuch0"], "--interface / dds.interface"),
        (["run", "paper-fig3", "--set", "transport=dds", "--set", "dds.interface=nosuch0"],
         "--interface / dds.interface"),
        (["agent", "paper-fig6", "--id", "1", "--interface", "nosuch0"], "--interface"),
        (["launch", "paper-fig6", "--interface", "nosuch0"], "--interface"),
        (["monitor", "--tag", "x", "--interface", "nosuch0"], "--interface"),
    ],
)
def test_missing_interface(tmp_path: Path, args: list[str], option: str) -> None:
    """An interface that does not exist is refused in one line naming the option and the
    interfaces that do, before Cyclone can print its own log line."""
    p = cli(*args, "--out", str(tmp_path / "o")) if args[0] != "monitor" else cli(*args)
    assert one_error(p) == (f"skyflock: error: {option}: must be a network interface of this "
                            f"machine: {HERE} (got 'nosuch0')")
    assert not (tmp_path / "o").exists()


@pytest.mark.serial
def test_cyclone_refusal_is_one_line(tmp_path: Path) -> None:
    """What Cyclone itself refuses (a configuration file's interface) becomes the one line, with
    Cyclone's reason and without its raw log line."""
    xml = tmp_path / "c.xml"
    xml.write_text('<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface '
                   'name="nosuch0"/></Interfaces><AllowMulticast>false</AllowMulticast></General>'
                   '</Domain></CycloneDDS>')
    p = cli("run", "paper-fig3", "--no-plots", "--out", str(tmp_path / "o"), "--set",
            "transport=dds", "--set", f"dds.config_file={str(xml)!r}", "--set", "duration=0.1")
    assert one_error(p) == ("skyflock: error: dds: cannot create domain 0: nosuch0: does not "
                            "match an available interface.")


@pytest.mark.serial
def test_monitor_without_a_swarm_says_what_it_needs(tmp_path: Path) -> None:
    """'skyflock monitor' alone refuses in one line naming --from and --tag (and the launch
    folders under ./out, when there are some), instead of an empty table forever."""
    need = ("skyflock: error: monitor: needs --from OUT_DIR (a launch's output folder) or --tag T "
            "(the agents' --tag; '' for agents started without one)")
    assert one_error(cli("monitor", cwd=tmp_path, timeout=60)) == need
    (tmp_path / "out" / "paper-fig6-launch").mkdir(parents=True)
    (tmp_path / "out" / "paper-fig6-launch" / "launch.json").write_text("{}")
    assert one_error(cli("monitor", cwd=tmp_path, timeout=60)) == (
        need + "; launches here: out/paper-fig6-launch")


@pytest.mark.serial
def test_monitor_gives_up_on_a_swarm_it_does_not_hear() -> None:
    """--once on a tag nobody uses says on stderr what it waits for, then gives up after
    --wait with one line and exit status 1."""
    tag, domain = new_tag(), str(150 + os.getpid() % 40)
    t0 = time.monotonic()
    p = cli("monitor", "--tag", tag, "--domain", domain, "--once", "--wait", "2", timeout=60)
    took = time.monotonic() - t0
    assert p.returncode == 1 and p.stdout == "" and "Traceback" not in p.stderr
    assert p.stderr.splitlines() == [
        f"monitor: waiting for vehicles of tag {tag!r} on domain {domain} (at most 2 s, --wait)",
        f"skyflock: error: monitor: heard no vehicles of tag {tag!r} on domain {domain} in 2 s "
        "(--wait)",
    ]
    assert 2.0 <= took < 30.0


@pytest.mark.serial
def test_monitor_domain_out_of_range() -> None:
    """A domain id Cyclone cannot use is refused like a scenario's dds.domain_id."""
    assert one_error(cli("monitor", "--tag", "x", "--domain", "999", timeout=60)) == (
        "skyflock: error: --domain: must be an integer in [0, 232] (got 999)")


def _ring_need(followers: int, spacing: float = 2.0, jitter: float = 0.3) -> float:
    """initial.radius that starts ``followers`` on a ring 1.2 L apart, rounded up to 0.1 m."""
    need = (1.2 * spacing + 2.0 * jitter) / (2.0 * math.sin(math.pi / followers))
    return math.ceil(need * 10.0) / 10.0


def _file_without_start(tmp_path: Path) -> Path:
    f = tmp_path / "s.toml"
    f.write_text("followers = 3\nduration = 1.0\n[leader]\nstart = [0.0, 0.0, 5.0]\n"
                 "[formation]\nradius = 3.0\nspacing = 2.0\n")
    return f


@pytest.mark.parametrize(
    ("sets", "radius"),
    [
        (["followers=40", "formation.radius=20"], _ring_need(40)),
        (["followers=40", "formation.radius=20", "formation.plane='3d'", "leader.start=[0, 0, 30]"],
         _ring_need(40)),
        (["followers=6", "formation.law='wedge'", "formation.radius=12",
          "formation.wedge_angle_deg=10"],
         math.ceil(3.0 / (2.0 * math.sin(math.radians(10.0))) * 10.0) / 10.0),
        (["followers=200", "formation.radius=70", "initial.layout='random'"],
         math.ceil(2.4 * (1.0 + 0.5 * math.sqrt(200 / 0.4)) * 10.0) / 10.0),
        (["followers=3"], 6.0),  # the default fits: kept
    ],
)
def test_start_radius_fits_when_unset(tmp_path: Path, sets: list[str], radius: float) -> None:
    """Without initial.radius (in the file or --set) the start fits the swarm (ring, 3-D,
    wedge, random disc), and metrics.json's scenario records the radius used, so the run
    repeats."""
    f, out = _file_without_start(tmp_path), tmp_path / "o"
    args = [a for s in [*sets, "duration=0.05"] for a in ("--set", s)]
    p = cli("run", str(f), "--out", str(out), "--no-plots", *args)
    assert p.returncode == 0, p.stderr
    stored = json.loads((out / "metrics.json").read_text())["scenario"]
    assert stored["initial"]["radius"] == pytest.approx(radius, abs=1e-9)
    assert from_dict(stored) == load(f, [*sets, "duration=0.05"])


def test_explicit_start_radius_that_does_not_fit(tmp_path: Path) -> None:
    """An initial.radius the user chose is kept, and refused in one line when too small."""
    p = cli("run", str(_file_without_start(tmp_path)), "--set", "followers=40", "--set",
            "formation.radius=20", "--set", "initial.radius=7")
    assert one_error(p) == (
        "skyflock: error: initial.radius: 40 followers starting on a ring with jitter 0.3 m need "
        "radius >= 19.12 m to start 1.2 L apart (got 7)")


def test_builtin_scenarios_keep_their_start(tmp_path: Path) -> None:
    """The built-in scenarios name their initial.radius: loading them still gives it."""
    for name, path in builtin_scenarios().items():
        text = path.read_text()
        assert "[initial]" in text and "\nradius" in text.split("[initial]", 1)[1], name
    out = tmp_path / "o"
    p = cli("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=0.05")
    assert p.returncode == 0, p.stderr
    assert json.loads((out / "metrics.json").read_text())["scenario"]["initial"]["radius"] == 7.0


def test_a_file_start_too_small_after_overrides_is_fitted_and_said(tmp_path: Path) -> None:
    """paper-fig3 names a 7 m start for its 3 followers; with 1000 followers on a 400 m ring
    the user chose no start, so it grows to fit, with a warning, and is recorded."""
    out = tmp_path / "o"
    p = cli("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "followers=1000",
            "--set", "formation.radius=400", "--set", "duration=0.05")
    assert p.returncode == 0, p.stderr
    need = math.ceil((2.4 + 2 * 0.5) / (2 * math.sin(math.pi / 1000)) * 10) / 10
    assert p.stderr.splitlines()[0] == (
        "skyflock: warning: initial.radius (from the scenario file) 7 m is too small a start for "
        f"1000 followers; starting at {need:g} m")
    assert json.loads((out / "metrics.json").read_text())["scenario"]["initial"]["radius"] == need
