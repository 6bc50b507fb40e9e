"""``skyflock agent`` and ``skyflock monitor``: one vehicle of a swarm, and watching one."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .common import fail


def _launched_at() -> float:
    """UNIX time at which this process was started (Linux: /proc), else now: a start time given
    in the future is judged against the moment the command was issued, not against the end of
    an interpreter start-up that a busy machine can stretch to seconds."""
    import time

    now = time.time()
    try:  # the process's start in clock ticks since boot, against the uptime (both 10 ms)
        ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return min(now, now - (uptime - ticks / os.sysconf("SC_CLK_TCK")))
    except (OSError, ValueError, IndexError):
        return now


def agent_command(args: argparse.Namespace) -> int:
    import time

    if args.start_at is not None and args.start_at <= _launched_at() and not args.join:
        ago = time.time() - args.start_at  # said before the imports below, which take seconds
        return fail(f"--start-at: must be a UNIX time in the future, a few seconds ahead for the "
                     f"agents to prepare, or past with --join (a restart into the running swarm) "
                     f"(got {args.start_at:.3f}, {ago:.1f} s ago)")
    from cyclonedds.core import DDSException

    from .. import signals
    from ..comms.config import check_interface
    from ..comms.dds_errors import TransportError
    from ..distributed.agent import LATE_NOTABLE, run_agent
    from ..scenarios import ScenarioError, load
    from ..sim.reach import check_reach

    try:
        scenario = load(args.scenario, args.overrides, mode="distributed")
        check_reach(scenario)
        if not scenario.dds.config_file:
            check_interface(args.interface)
        peers = None if args.peers is None else tuple(p for p in args.peers.split(",") if p)
        status, agent = run_agent(scenario, args.id, args.tag, args.start_at, args.out,
                                  args.interface, peers, args.join, args.start_when_ready)
    except (ScenarioError, TransportError, ValueError, TimeoutError) as exc:
        return fail(str(exc))
    except DDSException as exc:  # e.g. DDS Security refusing a certificate or a permission
        return fail(f"vehicle {args.id}: dds: {exc}")
    print(f"vehicle {args.id}: {status}, {agent.late_line()}")
    if agent.ticks and agent.late_ticks >= LATE_NOTABLE * agent.ticks:
        print(f"vehicle {args.id}: warning: {agent.late_line()}: they began more than a period "
              "after they were due", file=sys.stderr)
    stop = signals.requested()
    if stop is not None:
        return int(stop.exit_code)
    return 0 if status == "completed" else 1


def monitor_command(args: argparse.Namespace) -> int:
    import json

    from ..comms.config import check_interface
    from ..comms.dds_errors import TransportError
    from ..distributed.monitor import NoVehicles, monitor, swarm_name
    from ..scenarios import ScenarioError
    from ..scenarios.rules import RULES

    try:
        RULES["dds.domain_id"].check("--domain", args.domain)
    except ScenarioError as exc:
        return fail(str(exc))
    tag, domain = args.tag, args.domain
    if args.launch_dir is not None:
        try:
            info = json.loads((args.launch_dir / "launch.json").read_text())
        except (OSError, ValueError) as exc:
            return fail(f"--from: cannot read {args.launch_dir / 'launch.json'} ({exc})")
        tag, domain = info["tag"], info["domain_id"]
    elif tag is None:  # every launch has a tag of its own: without one nothing would be heard
        return fail("monitor: needs --from OUT_DIR (a launch's output folder) or --tag T (the "
                     "agents' --tag; '' for agents started without one)" + _launches_here())
    try:
        check_interface(args.interface)
        print(f"monitor: waiting for {swarm_name(domain, tag)} (at most {args.wait:g} s, "
              "--wait)", file=sys.stderr, flush=True)
        monitor(domain, tag, args.interface, args.duration, once=args.once, wait=args.wait)
    except TransportError as exc:
        return fail(str(exc))
    except NoVehicles as exc:
        print(f"skyflock: error: {exc}", file=sys.stderr)
        return 1
    return 0


def _launches_here() -> str:
    """"; launches here: out/a, ..." (the newest three launch folders under ./out), or ""."""
    try:
        found = sorted(Path("out").glob("*/launch.json"), key=lambda p: -p.stat().st_mtime)
    except OSError:
        return ""
    return f"; launches here: {', '.join(str(p.parent) for p in found[:3])}" if found else ""
