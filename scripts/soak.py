"""Soak: a long distributed run (leader + 8 followers, qos2) with every process sampled.

    python scripts/soak.py                      # 10 minutes, writes out/soak/
    python scripts/soak.py --duration 120       # a shorter check

Every ``--period`` seconds the RSS and CPU time of each agent process are
read from /proc. After the warm-up (imports, JIT, discovery) the RSS of
each process may grow by at most ``--rss-bound`` MB over the run: the
agents' record buffers (written at ``output.record_rate``) are the one
thing that grows by design, and they are sized up front. The run also must
lose no reliable sample and miss no deadline (gaps longer than
``failsafe.timeout``) on this clean loopback. Writes ``soak.json`` (every
sample, fitted slopes, verdicts) and ``soak.png``; exits 1 if a check fails.
DDS stays on loopback (the project's default configuration).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from skyflock.distributed.launch import launch
from skyflock.outputs import json_ready, write_outputs
from skyflock.scenarios import load

TICK = os.sysconf("SC_CLK_TCK")
PAGE = os.sysconf("SC_PAGE_SIZE")


def sample(pid: int) -> tuple[float, float] | None:
    """(RSS [MB], CPU time [s]) of a live process, None when it is gone."""
    try:
        with open(f"/proc/{pid}/statm") as fh:
            rss = int(fh.read().split()[1]) * PAGE / 2**20
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return rss, (int(fields[11]) + int(fields[12])) / TICK
    except (OSError, IndexError, ValueError):
        return None


class Sampler:
    def __init__(self, period: float) -> None:
        self.period = period
        self.next = 0.0
        self.t0 = time.time()
        self.rows: dict[int, list[tuple[float, float, float]]] = {}

    def __call__(self, procs) -> None:
        now = time.time()
        if now < self.next:
            return
        self.next = now + self.period
        for vid, p in procs.items():
            got = sample(p.pid)
            if got is not None:
                self.rows.setdefault(vid, []).append((now - self.t0, *got))


def analyse(rows: dict, warmup: float, bound: float) -> dict:
    out = {}
    for vid, r in sorted(rows.items()):
        a = np.asarray(r)
        late = a[a[:, 0] >= a[0, 0] + warmup]
        if len(late) < 3:
            out[vid] = {"samples": len(a), "note": "too few samples after the warm-up"}
            continue
        slope = np.polyfit(late[:, 0], late[:, 1], 1)[0] * 60.0  # MB per minute
        growth = float(late[-1, 1] - late[0, 1])
        cpu = np.diff(late[:, 2]) / np.diff(late[:, 0])
        out[vid] = {
            "samples": len(a), "rss_start_mb": float(late[0, 1]), "rss_end_mb": float(late[-1, 1]),
            "rss_growth_mb": growth, "rss_slope_mb_per_min": float(slope),
            "cpu_percent_mean": float(100 * cpu.mean()), "cpu_percent_max": float(100 * cpu.max()),
            "rss_within_bound": growth <= bound,
        }
    return out


def figure(rows: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for vid, r in sorted(rows.items()):
        a = np.asarray(r)
        ax.plot(a[:, 0], a[:, 1], lw=1, label=f"vehicle {vid}")
        ax2.plot(a[1:, 0], 100 * np.diff(a[:, 2]) / np.diff(a[:, 0]), lw=1)
    ax.set_ylabel("RSS [MB]")
    ax2.set_ylabel("CPU [% of one core]")
    ax2.set_xlabel("wall time since launch [s]")
    ax.legend(fontsize=7, ncol=5)
    for a in (ax, ax2):
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=600.0, help="flight time [s] (default 600)")
    ap.add_argument("--followers", type=int, default=8)
    ap.add_argument("--qos", default="qos2")
    ap.add_argument("--period", type=float, default=5.0, help="sampling period [s]")
    ap.add_argument("--warmup", type=float, default=60.0, help="ignored for the trend [s]")
    ap.add_argument("--rss-bound", type=float, default=4.0, help="allowed RSS growth [MB]")
    ap.add_argument("--record-rate", type=float, default=10.0, help="output.record_rate [Hz]")
    ap.add_argument("--out", type=Path, default=Path("out/soak"))
    a = ap.parse_args(argv)
    ov = [f"duration={a.duration}", f"followers={a.followers}", f"dds.qos={a.qos!r}",
          f"output.record_rate={a.record_rate}"]
    s = load("paper-fig6", ov)
    sampler = Sampler(a.period)
    res = launch(s, "paper-fig6", ov, a.out, watch=sampler)
    m = write_outputs(res, a.out)
    c = m["comms"]
    procs = analyse(sampler.rows, a.warmup, a.rss_bound)
    checks = {
        "completed": m["exit_status"] == "completed",
        "no_reliable_sample_lost": c["lost"] == 0 and c.get("write_timeouts", 0) == 0,
        "no_deadline_misses": c.get("deadline_misses", 0) == 0,
        "rss_within_bound": all(p.get("rss_within_bound", False) for p in procs.values()),
    }
    report = {
        "duration": a.duration, "followers": a.followers, "qos": a.qos,
        "record_rate": a.record_rate, "rss_bound_mb": a.rss_bound, "warmup": a.warmup,
        "checks": checks, "processes": procs, "sent": c["sent"], "received": c["received"],
        "lost": c["lost"], "deadline_misses": c.get("deadline_misses", 0),
        "late_ticks": c["late_ticks"], "write_timeouts": c.get("write_timeouts", 0),
        "sample_age_p50": c["sample_age_p50"], "sample_age_p99": c["sample_age_p99"],
        "converged": m["converged"], "samples": {str(k): v for k, v in sampler.rows.items()},
    }
    (a.out / "soak.json").write_text(json.dumps(json_ready(report), indent=1) + "\n")
    figure(sampler.rows, a.out / "soak.png")
    for k, v in checks.items():
        print(f"{k:26s} {'ok' if v else 'FAILED'}")
    growth = [p["rss_growth_mb"] for p in procs.values() if "rss_growth_mb" in p]
    cpu = [p["cpu_percent_mean"] for p in procs.values() if "cpu_percent_mean" in p]
    if growth:
        print(f"RSS growth after warm-up: max {max(growth):.2f} MB; CPU mean per agent "
              f"{np.mean(cpu):.1f} % (max {max(cpu):.1f} %)")
    print(f"samples sent {c['sent']}, received {c['received']}, lost {c['lost']}, "
          f"deadline misses {c.get('deadline_misses', 0)}; outputs in {a.out}/")
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
