"""Matplotlib figures of a run, written as PNG into the output folder.

Big swarms: a figure draws at most :data:`SAMPLE` followers' paths (ids evenly spaced) and at
most :data:`POINTS` records of each curve (evenly spaced), every follower's start and end
as one scatter, and each per-follower time series as its min/median/max envelope over all
followers plus a few sampled curves. Up to :data:`MANY` followers each has its own colour and
legend entry; beyond, a continuous colour map by follower id with a colour bar. A 3D run
(``formation.plane = "3d"``) gets a 3D map. Titles carry the run's ``--set`` overrides.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # before pyplot is imported: the backend is chosen once
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.ticker import LogFormatter
from numpy.typing import NDArray

from ..dynamics import POS
from ..formation.potentials import formation_gains, wedge_slot
from ..sim.result import Result
from . import links
from .png import save as _save

MANY = 9  # followers with a colour and a legend entry each (tab10 without the leader's red)
SAMPLE = 200  # follower paths drawn at most, ids evenly spaced
SERIES = 24  # sampled follower curves over the envelope of a time-series panel
POINTS = 2000  # records drawn per curve at most, evenly spaced
CMAP = "viridis"  # follower id -> colour beyond MANY followers
FOLLOWER_COLOURS = ("C0", "C1", "C2", "C4", "C5", "C6", "C7", "C8", "C9")
LEADER = "C3"


SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075"
                                           "\u2076\u2077\u2078\u2079")


class PowerOfTen(LogFormatter):
    """Log-axis tick labels as plain text with superscript digits (10 to the -3, 2 times it).
    matplotlib's default writes them as mathtext, whose parser costs about 0.1 s in each
    process and each new label a few ms more; which ticks get a label is matplotlib's
    (LogFormatter's) choice."""

    def _num_to_string(self, x: float, vmin: float, vmax: float) -> str:
        exponent = math.floor(math.log10(x) + 1e-9)
        coeff = x / 10.0**exponent
        power = "10" + str(exponent).translate(SUPERSCRIPT)
        return power if abs(coeff - 1.0) < 1e-6 else f"{coeff:.3g}\u00d7{power}"


def _log_y(ax) -> None:
    """A log y axis labelled by :class:`PowerOfTen`."""
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(PowerOfTen())
    ax.yaxis.set_minor_formatter(PowerOfTen(labelOnlyBase=False))


def title(name: str, what: str, overrides: Sequence[str] = (), width: int = 80) -> str:
    """``name: what``, and below it the run's ``--set`` overrides, wrapped at ``width``
    characters (80: the width of a 7 inch figure at 10 points)."""
    if not overrides:
        return f"{name}: {what}"
    shown = textwrap.fill("--set " + "  --set ".join(overrides), width)
    return f"{name}: {what}\n{shown}"


def write_all(res: Result, out: Path, overrides: Sequence[str] = ()) -> list[Path]:
    """Every figure that applies to this run; returns the files written."""
    if len(res.times) < 2:
        return []
    files = [trajectories(res, out / "trajectories.png", overrides),
             formation(res, out / "formation.png", overrides)]
    if res.analysis is not None:
        files.append(l1_analysis(res, out / "l1.png", overrides))
    if res.comparisons:
        files.append(comparison(res, out / "comparison.png", overrides))
    if links.applies(res):
        files.append(links.links(res, out / "links.png"))
    return files


def drawn(followers: int, at_most: int = SAMPLE) -> NDArray[np.intp]:
    """The follower columns (0-based) drawn one by one: all, or ``at_most`` evenly spaced."""
    return np.unique(np.linspace(0, followers - 1, min(followers, at_most)).astype(np.intp))


def _stride(samples: int) -> int:
    return max(1, math.ceil(samples / POINTS))


def _colours(cols: NDArray[np.intp], followers: int) -> list[Any]:
    """A colour per drawn follower column: tab10 up to MANY followers, else the colour map."""
    if followers <= MANY:
        return [FOLLOWER_COLOURS[c % len(FOLLOWER_COLOURS)] for c in cols]
    cmap = plt.get_cmap(CMAP)
    return list(cmap(cols / max(followers - 1, 1)))


def _id_bar(fig, ax, followers: int) -> None:
    """The colour bar of follower ids (beyond MANY followers)."""
    sm = matplotlib.cm.ScalarMappable(cmap=CMAP, norm=matplotlib.colors.Normalize(1, followers))
    fig.colorbar(sm, ax=ax, label="follower id", shrink=0.8, pad=0.02)


def _paths(ax, res: Result, label_prefix: str = "", alpha: float = 1.0) -> None:
    """Leader reference, leader and followers' paths from above, start and end markers."""
    x = res.states[:: _stride(len(res.times)), :, POS]
    f = x.shape[1] - 1
    ax.plot(res.reference[:, 0], res.reference[:, 1], "k--", lw=1,
            label=f"{label_prefix}leader reference")
    ax.plot(x[:, 0, 0], x[:, 0, 1], color=LEADER, lw=2.2, alpha=alpha,
            label=f"{label_prefix}leader")
    cols = drawn(f) if f else np.zeros(0, np.intp)
    colours = _colours(cols, f)
    if f <= MANY:
        for c, colour in zip(cols, colours, strict=True):
            ax.plot(x[:, c + 1, 0], x[:, c + 1, 1], color=colour, lw=1.2, alpha=alpha,
                    label=f"{label_prefix}follower {c + 1}")
    elif f:
        segs = np.swapaxes(x[:, cols + 1, 0:2], 0, 1)
        ax.add_collection(LineCollection(list(segs), colors=colours, lw=0.6, alpha=alpha,
                                         label=f"{label_prefix}{len(cols)} of {f} followers"))
        ax.autoscale_view()
    _ends(ax, res.states[:, :, 0:2], f, label=not label_prefix)


def _ends(ax, pos: NDArray[np.float64], followers: int, label: bool = True) -> None:
    """Every vehicle's start (circle) and end (square) of ``pos`` (R, N, 2 or 3), as marker
    lines: Agg stamps one marker per point, far faster than a scatter's paths."""
    ms = 6.5 if followers <= SAMPLE else 1.5
    ax.plot(*pos[0].T, "o", mfc="none", mec="k", ms=ms, mew=0.7, zorder=3,
            label="start" if label else None)
    ax.plot(*pos[-1].T, "s", color="k", ms=ms * 0.7, zorder=3, label="end" if label else None)


def trajectories(res: Result, path: Path, overrides: Sequence[str] = ()) -> Path:
    """Fig. 3-style map: paths, start/end markers, the formation's shape at the end (the
    ring, or the wedge's slots); in 3D for a 3D formation."""
    s = res.scenario
    if s.formation.plane == "3d":
        return _trajectories_3d(res, path, overrides)
    fig, ax = plt.subplots(figsize=(6.4, 6.0) if s.followers <= MANY else (7.2, 6.0))
    _paths(ax, res)
    f = s.formation
    lead = res.states[-1, 0]
    if f.law == "wedge":
        g = formation_gains(f)
        slots = np.array([wedge_slot(i, tuple(lead[0:3]), tuple(lead[3:6]), g)
                          for i in range(1, s.followers + 1)])
        ax.scatter(slots[:, 0], slots[:, 1], marker="x", color="0.4", s=40, zorder=4,
                   label=f"wedge slots at end ({f.wedge_angle_deg:g} deg, {f.radius:g} m)")
    elif f.law == "ring":
        th = np.linspace(0.0, 2.0 * np.pi, 200)
        ax.plot(lead[0] + f.radius * np.cos(th), lead[1] + f.radius * np.sin(th), ":",
                color="0.4", label=f"r = {f.radius:g} m at end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    head = title(s.name, f"leader and {s.followers} followers", overrides)
    ax.set_title(head, fontsize=10)
    ax.grid(alpha=0.3)
    # "best" tests every point of every artist against each place: minutes for a big swarm
    ax.legend(fontsize=7, loc="best" if s.followers <= SAMPLE else "upper right")
    if s.followers > MANY:
        _id_bar(fig, ax, s.followers)
    return _save(fig, path, head)


def _trajectories_3d(res: Result, path: Path, overrides: Sequence[str]) -> Path:
    """The 3D map: paths, start and end, the sphere of radius r around the leader at the end."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    s = res.scenario
    fig = plt.figure(figsize=(7.2, 6.4))
    ax: Any = fig.add_subplot(projection="3d")
    x = res.states[:: _stride(len(res.times)), :, POS]
    f = s.followers
    ax.plot(*res.reference.T, "k--", lw=1, label="leader reference")
    ax.plot(*x[:, 0].T, color=LEADER, lw=2.2, label="leader")
    cols = drawn(f) if f else np.zeros(0, np.intp)
    colours = _colours(cols, f)
    if f <= MANY:
        for c, colour in zip(cols, colours, strict=True):
            ax.plot(*x[:, c + 1].T, color=colour, lw=1.2, label=f"follower {c + 1}")
    elif f:
        ax.add_collection3d(Line3DCollection(list(np.swapaxes(x[:, cols + 1], 0, 1)),
                                             colors=colours, lw=0.6,
                                             label=f"{len(cols)} of {f} followers"))
    _ends(ax, res.states[:, :, 0:3], f)
    lead, r = res.states[-1, 0], s.formation.radius
    if s.formation.law == "ring":
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(0, np.pi, 13))
        ax.plot_wireframe(lead[0] + r * np.cos(u) * np.sin(v), lead[1] + r * np.sin(u) * np.sin(v),
                          lead[2] + r * np.cos(v), color="0.5", lw=0.4, alpha=0.5,
                          label=f"r = {r:g} m at end")
    _cube(ax, np.concatenate((res.states[:, :, 0:3].reshape(-1, 3), res.reference)), r)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    head = title(s.name, f"leader and {f} followers (3D)", overrides)
    ax.set_title(head, fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    if f > MANY:
        _id_bar(fig, ax, f)
    return _save(fig, path, head)


def _cube(ax, pts: NDArray[np.float64], radius: float) -> None:
    """Equal scales on x, y and z (a sphere looks round): a cube around ``pts``."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, radius, 1.0) * 1.05
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


def series(ax, t: NDArray[np.float64], y: NDArray[np.float64], first: int = 1) -> None:
    """One curve per follower column of ``y`` (R, F) with a legend entry each (F <= MANY),
    or its min/median/max envelope over all columns with a few sampled curves over it (on
    the axis's own scale: :func:`_log_y` first for a log one)."""
    f = y.shape[1]
    if f == 0:
        return
    k = _stride(len(t))
    t, y = t[::k], y[::k]
    if f <= MANY:
        for c, colour in zip(range(f), _colours(np.arange(f), f), strict=True):
            ax.plot(t, y[:, c], lw=1, color=colour, label=f"follower {c + first}")
        return
    lo, mid, hi = np.percentile(y, (0.0, 50.0, 100.0), axis=1)
    ax.fill_between(t, lo, hi, color="0.6", alpha=0.35, lw=0, label=f"min to max of {f}")
    cols = drawn(f, SERIES)
    segs = [np.column_stack((t, y[:, c])) for c in cols]
    ax.add_collection(LineCollection(segs, colors=_colours(cols, f), lw=0.5, alpha=0.7,
                                     label=f"{len(cols)} sampled followers"))
    ax.plot(t, mid, "k", lw=1.2, label="median")
    ax.autoscale_view()


def formation(res: Result, path: Path, overrides: Sequence[str] = ()) -> Path:
    """Radius error and follower separation against time."""
    s = res.scenario
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.0, 5.6), sharex=True)
    series(a1, res.times, res.radius_error)
    band = 0.05 * s.formation.radius
    a1.axhspan(-band, band, color="g", alpha=0.12, label="5 % of r")
    a1.set_ylabel("distance to slot [m]" if s.formation.law == "wedge" else "d_ci - r [m]")
    a1.legend(fontsize=7, ncol=3)
    a1.grid(alpha=0.3)
    a2.plot(res.times, res.separation, "k", lw=1.2, label="min follower separation")
    a2.axhline(s.formation.spacing, color="C0", ls="--", lw=1, label="L")
    a2.axhline(0.9 * s.formation.spacing, color="C3", ls=":", lw=1, label="0.9 L")
    a2.set_ylabel("separation [m]")
    a2.set_xlabel("t [s]")
    a2.legend(fontsize=7)
    a2.grid(alpha=0.3)
    head = title(s.name, "formation", overrides)
    fig.suptitle(head, fontsize=10)
    return _save(fig, path, head)


def l1_analysis(res: Result, path: Path, overrides: Sequence[str] = ()) -> Path:
    """L1 prediction error |xhat - x|_inf with its bound, and V(t) of eq. (14)."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.0, 5.6), sharex=True)
    floor = 1e-12
    for ax, y in ((a1, res.prediction_error), (a2, res.lyapunov)):
        y = np.maximum(y, floor)
        _log_y(ax)
        ax.plot(res.times, y[:, 0], color=LEADER, lw=1.1, label="leader", zorder=4)
        series(ax, res.times, y[:, 1:])
        ax.grid(alpha=0.3, which="both")
    if res.analysis is not None:
        a1.axhline(res.analysis.prediction_error_bound, color="k", ls="--", lw=1,
                   label="Lyapunov bound")
    a1.set_ylabel("|x~|_inf [rad/s]")
    a1.legend(fontsize=7, ncol=3)
    a2.set_ylabel("V (eq. 14)")
    a2.set_xlabel("t [s]")
    head = title(res.scenario.name, "L1 state predictor and Lyapunov function", overrides)
    fig.suptitle(head, fontsize=10)
    return _save(fig, path, head)


def _run_label(res: Result) -> str:
    s = res.scenario
    return f"{s.control.rate_controller}, uncertainty {s.uncertainty.inertia:.0%}"


STYLES = ("-", "--", ":", "-.")


def comparison(res: Result, path: Path, overrides: Sequence[str] = ()) -> Path:
    """This run beside its comparison runs (baseline controller, nominal inertia): the paths,
    the leader's tracking error and, below, each run's difference from this one, which shows
    what the overlapping curves above hide."""
    runs = {_run_label(r): r for r in (res, *res.comparisons.values())}
    n = len(runs)
    fig = plt.figure(figsize=(4.2 * (n + 1), 7.6))
    grid = fig.add_gridspec(2, n + 1, height_ratios=(1.25, 1.0))
    axes = [fig.add_subplot(grid[0, i]) for i in range(n + 1)]
    for ax, (label, r) in zip(axes[:-1], runs.items(), strict=True):
        _paths(ax, r)
        ax.set_title(label, fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[0].legend(fontsize=6, loc="best" if res.scenario.followers <= SAMPLE else "upper left")
    ax = axes[-1]
    for (label, r), ls in zip(runs.items(), STYLES * n, strict=False):
        e = np.linalg.norm(r.states[:, 0, POS] - r.reference, axis=1)
        ax.plot(r.times, e, lw=1.3, ls=ls, label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("leader tracking error [m]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    _differences(fig.add_subplot(grid[1, :]), runs)
    head = title(res.scenario.name, "L1 vs baseline", overrides, width=200)
    fig.suptitle(head, fontsize=11)
    return _save(fig, path, head)


def _differences(ax, runs: dict[str, Result]) -> None:
    """|p_run - p_first| of the leader (solid) and the largest over the followers (dashed)."""
    (first, base), *others = runs.items()
    floor = 1e-9
    _log_y(ax)
    for i, (label, r) in enumerate(others):
        k = min(len(base.times), len(r.times))
        d = np.linalg.norm(r.states[:k, :, POS] - base.states[:k, :, POS], axis=2)
        colour = f"C{i + 1}"
        ax.plot(r.times[:k], np.maximum(d[:, 0], floor), color=colour, lw=1.3,
                label=f"{label}: leader")
        if d.shape[1] > 1:
            ax.plot(r.times[:k], np.maximum(d[:, 1:].max(axis=1), floor), color=colour,
                    ls="--", lw=1.0, label=f"{label}: farthest follower")
    ax.set_ylabel("distance [m] (floor 1e-9)")
    ax.set_xlabel("t [s]")
    ax.set_title(f"difference from the first run ({first}): position at the same time",
                 fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
