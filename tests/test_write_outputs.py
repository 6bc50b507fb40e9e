"""write_outputs: the files written in threads beside the figures, and a writer's failure
raised to the caller once every other output is done."""

from __future__ import annotations

import re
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


def _drawn_by(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, draw, over=()):
    """write_outputs of a 1 s run with the figures' writer replaced by ``draw``; returns the
    pid ``draw`` ran in (the replacement is in place before any fork, so a child has it)."""
    import os

    import skyflock.plots.figures as figures

    def write_all(res, out, overrides=()):
        (out / "drawn-by").write_text(str(os.getpid()))
        return draw(res, out, overrides)

    monkeypatch.setattr(figures, "write_all", write_all)
    write_outputs(run(load("paper-fig3", ["duration=1", *over])), tmp_path)
    return int((tmp_path / "drawn-by").read_text())


def test_figures_are_drawn_in_a_forked_process_beside_the_files(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """With files to write, the figures are drawn by another process (a fork); with none,
    by this one. The child's return value comes back: the real figures are written."""
    import os

    import skyflock.plots.figures as figures

    real = figures.write_all
    assert _drawn_by(tmp_path / "a", monkeypatch, real) != os.getpid()
    assert (tmp_path / "a" / "l1.png").stat().st_size > 0
    assert (tmp_path / "a" / "timeseries.csv").stat().st_size > 0
    alone = ["output.timeseries='none'", "output.mcap=false"]
    assert _drawn_by(tmp_path / "b", monkeypatch, real, alone) == os.getpid()


def test_a_figures_process_killed_is_an_error_after_the_files(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The process drawing the figures dies (SIGKILL): the caller gets an error naming the
    signal, once timeseries.csv and run.mcap are complete."""
    import os
    import signal

    def killed(res, out, overrides):
        os.kill(os.getpid(), signal.SIGKILL)

    with pytest.raises(RuntimeError, match=r"ended without a result \(signal SIGKILL\)"):
        _drawn_by(tmp_path, monkeypatch, killed)
    assert (tmp_path / "timeseries.csv").stat().st_size > 0
    assert (tmp_path / "run.mcap").stat().st_size > 0


def test_an_error_that_cannot_be_pickled_still_reaches_the_caller(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An exception the child cannot send as it is (it holds a lock) comes back as a
    RuntimeError with its repr."""
    import threading

    class Holding(Exception):
        def __init__(self) -> None:
            super().__init__("drawing failed")
            self.lock = threading.Lock()

    def failing(res, out, overrides):
        raise Holding()

    with pytest.raises(RuntimeError, match=re.escape("figures: Holding('drawing failed')")):
        _drawn_by(tmp_path, monkeypatch, failing)
