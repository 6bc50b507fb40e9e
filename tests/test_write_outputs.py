"""write_outputs: the files written in threads beside the figures, and a writer's failure
raised to the caller once every other output is done."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from skyflock.outputs import write_outputs
from skyflock.scenarios import load
from skyflock.sim.runner import run

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing


def test_every_output_is_written(tmp_path: Path) -> None:
    """metrics.json, timeseries.csv, run.mcap and the figures, none of them empty."""
    write_outputs(run(load("paper-fig3", ["duration=1"])), tmp_path)
    for name in ("metrics.json", "timeseries.csv", "run.mcap", "trajectories.png",
                 "formation.png", "l1.png"):
        assert (tmp_path / name).stat().st_size > 0, name


def test_a_writer_failing_in_its_thread_is_raised(tmp_path: Path) -> None:
    """timeseries.csv cannot be written (a folder is in its place): the error reaches the
    caller, after run.mcap and the figures were written."""
    (tmp_path / "timeseries.csv").mkdir()
    with pytest.raises(IsADirectoryError):
        write_outputs(run(load("paper-fig3", ["duration=1"])), tmp_path)
    assert (tmp_path / "run.mcap").stat().st_size > 0
    assert (tmp_path / "l1.png").stat().st_size > 0


def test_figures_failing_are_raised_after_the_files(tmp_path: Path) -> None:
    """trajectories.png cannot be written (a folder is in its place): the figures' error
    reaches the caller once the files written beside them are complete."""
    (tmp_path / "trajectories.png").mkdir()
    with pytest.raises(IsADirectoryError):
        write_outputs(run(load("paper-fig3", ["duration=1"])), tmp_path)
    assert (tmp_path / "timeseries.csv").stat().st_size > 0
    assert (tmp_path / "run.mcap").stat().st_size > 0


def _imports(code: str) -> str:
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300, check=False)
    assert p.returncode == 0, p.stderr
    return p.stdout.strip()


def test_preload_imports_matplotlib_in_a_thread_only_for_figures() -> None:
    """preload() imports the figures' module (and matplotlib) in a thread; without figures
    it starts nothing and matplotlib stays unimported."""
    code = ("import sys; from skyflock.outputs import preload; t = preload({}); "
            "t is None or t.join(); print(t is None, 'matplotlib' in sys.modules)")
    assert _imports(code.format("plots=True")) == "False True"
    assert _imports(code.format("plots=False")) == "True False"
