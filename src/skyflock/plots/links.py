"""The DDS figure of a run: how old the leader data each follower flew on was, against
time, and what every link delivered (``links.png``, runs with ``transport = "dds"``)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ..control.modes import Mode
from ..sim.result import Result
from .png import save

MOST_LINES = 12  # followers drawn one line each; above that, the median and the envelope


def applies(res: Result) -> bool:
    """A DDS run with recorded leader ages (not the ideal exchange)."""
    return (res.scenario.transport == "dds" and res.leader_age.shape == res.radius_error.shape
            and len(res.times) >= 2)


def links(res: Result, path: Path) -> Path:
    """Two panels: the leader-data age of every follower against time, with the failsafe
    timeout and the ticks spent in failsafe; each link's delivered share and p99 age."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.0, 6.2),
                                 gridspec_kw={"height_ratios": [3, 2]})
    _ages(a1, res)
    _deliveries(a2, res.comm.get("links", {}))
    s = res.scenario
    fig.suptitle(f"{s.name}: DDS links ({s.dds.qos})")
    return save(fig, path)


def _ages(ax, res: Result) -> None:
    t, age_ms = res.times, 1e3 * res.leader_age
    nf = age_ms.shape[1]
    if nf <= MOST_LINES:
        for i in range(nf):
            ax.plot(t, age_ms[:, i], lw=0.9, label=f"follower {i + 1}")
    else:
        with np.errstate(all="ignore"):
            lo, med, hi = (np.nanpercentile(age_ms, q, axis=1) for q in (0, 50, 100))
        ax.fill_between(t, lo, hi, color="C0", alpha=0.25, label=f"{nf} followers: min-max")
        ax.plot(t, med, color="C0", lw=1, label="median")
    timeout = 1e3 * res.scenario.failsafe.timeout
    ax.axhline(timeout, color="C3", ls="--", lw=1, label="failsafe.timeout")
    failsafe = np.isin(res.modes[:, 1:], (int(Mode.HOLD), int(Mode.LAND))).any(axis=1)
    if failsafe.any():
        ax.fill_between(t, 0, 1, where=failsafe, transform=ax.get_xaxis_transform(),
                        color="C3", alpha=0.12, label="a follower in failsafe")
    ax.set_ylabel("leader data age [ms]")
    ax.set_xlabel("t [s]")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=3)


def _deliveries(ax, table: dict) -> None:
    """Delivered share (received / (received + lost)) per link, and its p99 age."""
    if not table:
        ax.text(0.5, 0.5, "no link statistics recorded", ha="center", va="center",
                transform=ax.transAxes)
        ax.set_axis_off()
        return
    names = list(table)
    got = np.array([table[k]["received"] for k in names], dtype=float)
    lost = np.array([table[k]["lost"] for k in names], dtype=float)
    share = 100.0 * got / np.maximum(got + lost, 1.0)
    x = np.arange(len(names))
    ax.bar(x, share, color="C2", label="delivered [%]")
    ax.set_ylim(0, 105)
    ax.set_ylabel("delivered [%]")
    step = max(1, len(names) // 24)  # at most ~24 labels
    ax.set_xticks(x[::step], [names[i] for i in range(0, len(names), step)], rotation=60,
                  fontsize=6)
    p99 = ax.twinx()
    p99.plot(x, [1e3 * table[k]["sample_age_p99"] for k in names], "k.", ms=4,
             label="sample age p99 [ms]")
    p99.set_ylabel("sample age p99 [ms]")
    p99.set_ylim(bottom=0)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = p99.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="lower right")
