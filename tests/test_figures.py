"""The figures of real short runs: every file written, 3D maps for 3D runs, the overrides in
the titles, comparison rows, and 100,000 followers drawn in seconds."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from skyflock.plots.figures import drawn, title, write_all
from skyflock.plots.png import DPI
from skyflock.scenarios import load
from skyflock.sim.runner import run

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing


def png(path: Path) -> tuple[tuple[int, int], str]:
    """A PNG's size in pixels and its Title text."""
    with Image.open(path) as im:
        return im.size, im.text.get("Title", "")  # type: ignore[attr-defined]


def figures(tmp_path: Path, name: str, overrides: list[str]) -> dict[str, Path]:
    res = run(load(name, overrides, mode="run"))
    return {p.name: p for p in write_all(res, tmp_path, overrides)}


def test_2d_run_writes_its_figures_with_the_overrides(tmp_path: Path) -> None:
    """paper-fig3 for 1 s: trajectories, formation and l1 figures, each titled with --set."""
    ov = ["duration=1", "seed=2"]
    files = figures(tmp_path, "paper-fig3", ov)
    assert set(files) == {"trajectories.png", "formation.png", "l1.png"}
    for p in files.values():
        head = png(p)[1]
        assert p.stat().st_size > 10_000
        assert head.startswith("paper-fig3: ") and head.endswith("--set duration=1  --set seed=2")
    assert png(files["trajectories.png"])[0] == (round(6.4 * DPI), round(6.0 * DPI))


def test_3d_run_gets_a_3d_map(tmp_path: Path) -> None:
    """formation.plane = "3d": the map is the 3D one (its own size and title)."""
    files = figures(tmp_path, "paper-fig3", ["duration=1", "formation.plane='3d'",
                                             "followers=4"])
    size, head = png(files["trajectories.png"])
    assert size == (round(7.2 * DPI), round(6.4 * DPI))
    assert "leader and 4 followers (3D)" in head


def test_many_followers_get_a_colour_bar(tmp_path: Path) -> None:
    """Beyond nine followers the map makes room for the follower-id colour bar."""
    files = figures(tmp_path, "paper-fig3", ["duration=0.5", "followers=14",
                                             "formation.radius=6", "initial.radius=9"])
    assert png(files["trajectories.png"])[0] == (round(7.2 * DPI), round(6.0 * DPI))


def test_comparison_has_a_row_of_differences(tmp_path: Path) -> None:
    """paper-fig8 (ideal transport, 6 s): comparison.png with its second row, and the runs
    really differ (what that row shows)."""
    ov = ["duration=6", "transport='ideal'"]
    res = run(load("paper-fig8", ov, mode="run"))
    files = {p.name: p for p in write_all(res, tmp_path, ov)}
    size, head = png(files["comparison.png"])
    assert size == (round(4.2 * 5 * DPI), round(7.6 * DPI))  # 4 runs + the error panel
    assert head.startswith("paper-fig8: L1 vs baseline")
    for other in res.comparisons.values():
        d = np.abs(other.states[:, 1:, 0:3] - res.states[:, 1:, 0:3]).max()
        assert d > 1e-6


def test_title_wraps_overrides() -> None:
    """No overrides: one line; many: wrapped below the name."""
    assert title("a", "b") == "a: b"
    lines = title("a", "b", [f"formation.radius={i}" for i in range(12)]).splitlines()
    assert lines[0] == "a: b" and len(lines) > 2 and max(map(len, lines)) <= 80


def test_sample_of_followers() -> None:
    """At most 200 followers drawn, the first and the last among them."""
    ids = drawn(100_000)
    assert len(ids) == 200 and ids[0] == 0 and ids[-1] == 99_999
    assert list(drawn(5)) == [0, 1, 2, 3, 4]


@pytest.mark.slow
def test_100000_followers_in_seconds(tmp_path: Path) -> None:
    """A Result of 100,000 followers (0.1 s at 100 Hz, the arrays of a real run's size): all
    three figures in well under a minute (drawing every follower took minutes)."""
    small = run(load("paper-fig3", ["duration=0.1"], mode="run"))
    big = load("paper-fig3", ["duration=0.1", "followers=100000", "formation.radius=32000",
                              "initial.radius=55000"],
               mode="run")
    r, n = len(small.times), big.vehicles
    rng = np.random.default_rng(0)
    states = np.zeros((r, n, 12))
    angle = rng.uniform(0.0, 2.0 * np.pi, n)
    dist = np.linspace(54_000.0, 50_000.0, r)[:, None] * (np.arange(n) > 0)
    states[:, :, 0], states[:, :, 1] = dist * np.cos(angle), dist * np.sin(angle)
    states[:, :, 2] = 5.0
    res = dataclasses.replace(
        small, scenario=big, states=states, modes=np.ones((r, n), np.int8),
        radius_error=dist[:, 1:] - 32_000.0 + rng.normal(0.0, 10.0, (r, n - 1)),
        prediction_error=rng.uniform(0.0, 1e-3, (r, n)), lyapunov=rng.uniform(0, 1e-4, (r, n)),
        attitude_error=np.zeros((r, n)))
    t0 = time.perf_counter()
    files = write_all(res, tmp_path)
    took = time.perf_counter() - t0
    assert [p.name for p in files] == ["trajectories.png", "formation.png", "l1.png"]
    assert all(p.stat().st_size > 10_000 for p in files)
    assert took < 60.0, f"{took:.1f} s"


def _tick_labels(lo: float, hi: float) -> list[str]:
    """The y tick labels a :func:`_log_y` axis draws for data from ``lo`` to ``hi``."""
    import matplotlib.pyplot as plt

    from skyflock.plots.figures import _log_y

    fig, ax = plt.subplots()
    _log_y(ax)
    ax.plot([0.0, 1.0], [lo, hi])
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_yticklabels(minor=False)
              + ax.get_yticklabels(minor=True) if t.get_text()]
    plt.close(fig)
    return labels


def test_log_axes_are_labelled_in_plain_text_superscripts() -> None:
    """Decades as 10 with superscript digits, and within one decade the minor ticks as
    coefficient x power: no mathtext ($...$) in any label."""
    wide = _tick_labels(1e-12, 1.0)
    assert "10\u207b\u00b9\u00b2" in wide and "10\u207b\u2076" in wide and "10\u2070" in wide
    narrow = _tick_labels(2.1e-3, 4.9e-3)
    assert "3\u00d710\u207b\u00b3" in narrow and "4\u00d710\u207b\u00b3" in narrow
    assert not any("$" in s for s in wide + narrow)


def test_each_text_is_measured_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A figure is laid out at its PNG's resolution, so the layout's text sizes are the ones
    the PNG is drawn with: drawing the PNG measures no text its layout measured (a layout at
    another resolution had every text measured again)."""
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.figure import Figure

    measure, layout, savefig = (RendererAgg.get_text_width_height_descent,
                                Figure.tight_layout, Figure.savefig)
    texts: list[dict[str, set[tuple[str, int]]]] = []  # per figure: phase -> texts measured

    def counted(self, s, prop, ismath):
        texts[-1]["phase"].add((s, hash(prop)))
        return measure(self, s, prop, ismath)

    def phase(name, fn):
        def run(self, *a, **k):
            if name == "layout":
                texts.append({"layout": set(), "png": set()})
            texts[-1]["phase"] = texts[-1][name]
            return fn(self, *a, **k)
        return run

    monkeypatch.setattr(RendererAgg, "get_text_width_height_descent", counted)
    monkeypatch.setattr(Figure, "tight_layout", phase("layout", layout))
    monkeypatch.setattr(Figure, "savefig", phase("png", savefig))
    figures(tmp_path, "paper-fig3", ["duration=1", "followers=12", "formation.radius=5",
                                     "initial.radius=9"])
    assert len(texts) == 3 and all(len(f["layout"]) > 10 for f in texts)
    assert all(not f["layout"] & f["png"] for f in texts), [len(f["layout"] & f["png"])
                                                            for f in texts]
