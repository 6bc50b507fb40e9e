"""The ``skyflock`` command: its parser, and each command handed to its module."""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

from ..version import __version__
from .agents import agent_command, monitor_command
from .common import EXIT_USAGE, INTERFACE_HELP, Parser, fail, positive, show_warning
from .runs import launch_command, run_command
from .tools import (
    ANIMATE_FLAG_HELP,
    add_animate_parser,
    add_compile_parser,
    add_pki_parser,
    animate_command,
    compile_command,
    pki_command,
    scenarios_command,
)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="skyflock", description="Multi-UAV formation control over DDS.")
    p.add_argument("--version", action="version", version=f"skyflock {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=Parser)
    r = sub.add_parser("run", help="simulate a scenario and write metrics, time series and figures")
    r.add_argument("scenario", help="a name from 'skyflock scenarios' or a path to a TOML file")
    r.add_argument("--out", type=Path, default=None, help="output folder (default: out/NAME)")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set formation.radius=4 (repeatable)")
    r.add_argument("--no-plots", action="store_true", help="skip the figures")
    r.add_argument("--interface", default=None,
                   help="DDS network interface (default lo: this machine only)")
    r.add_argument("--checkpoint", type=positive, default=30.0, metavar="SECONDS",
                   help="write metrics.json of the run so far this often (wall time, default "
                   "30 s), so even a killed run leaves them")
    r.add_argument("--animate", action="store_true", help=ANIMATE_FLAG_HELP)
    sub.add_parser("scenarios", help="list the built-in scenarios")
    add_compile_parser(sub)
    add_pki_parser(sub)
    a = sub.add_parser("agent", help="fly one vehicle in real time in this process (over DDS)")
    a.add_argument("scenario")
    a.add_argument("--id", type=int, required=True, help="vehicle id: 0 = leader, 1..N followers")
    a.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    a.add_argument("--tag", default=None, help="DDS discovery tag shared by the swarm")
    a.add_argument("--start-at", type=float, default=None, help="common start, UNIX time [s]")
    a.add_argument("--out", type=Path, default=Path("out/agents"))
    a.add_argument("--interface", default="lo", help=INTERFACE_HELP)
    a.add_argument("--peers", default=None, metavar="ADDR,...",
                   help="unicast discovery peers (default on lo: 127.0.0.1; elsewhere multicast)")
    a.add_argument("--start-when-ready", action="store_true",
                   help="mark OUT/vehicle-ID.ready, then start at the time OUT/start.json gives")
    a.add_argument("--join", action="store_true",
                   help="a restart: join the running swarm at the current tick")
    la = sub.add_parser("launch", help="run the leader and every follower as separate processes")
    la.add_argument("scenario")
    la.add_argument("--out", type=Path, default=None)
    la.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    la.add_argument("--no-plots", action="store_true")
    la.add_argument("--interface", default="lo", help=INTERFACE_HELP)
    la.add_argument("--animate", action="store_true", help=ANIMATE_FLAG_HELP)
    add_animate_parser(sub)
    m = sub.add_parser("monitor", help="show a live table of a running swarm")
    m.add_argument("--from", dest="launch_dir", type=Path, default=None,
                   help="a launch output folder (reads its launch.json for tag and domain)")
    m.add_argument("--tag", default=None,
                   help="the swarm's discovery tag (the agents' --tag; '' for none)")
    m.add_argument("--domain", type=int, default=0)
    m.add_argument("--interface", default="lo", help=INTERFACE_HELP)
    m.add_argument("--duration", type=float, default=float("inf"), help="stop after this many s")
    m.add_argument("--once", action="store_true", help="print one table once vehicles are seen")
    m.add_argument("--wait", type=float, default=10.0,
                   help="give up (exit status 1) when no vehicle is heard in this many s "
                        "(default 10)")
    from ..experiments.cli import add_parsers as add_experiment_parsers

    add_experiment_parsers(sub, Parser)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    from .. import signals

    signals.clear()  # a request belongs to one command
    warnings.showwarning = show_warning
    args = build_parser().parse_args(argv)
    if args.command == "scenarios":
        return scenarios_command()
    if args.command == "pki":
        return pki_command(args)
    if args.command in ("run", "launch", "experiment", "sweep"):
        # from here on a stop signal is a request the run answers (see skyflock.signals)
        with signals.stop_on_signals():
            return _stoppable(args)
    return _other(args)


def _stoppable(args: argparse.Namespace) -> int:
    if args.command == "run":
        return run_command(args)
    if args.command == "launch":
        return launch_command(args)
    from ..experiments.cli import main as experiment

    code, err = experiment(args)
    return fail(err) if err else code


def _other(args: argparse.Namespace) -> int:
    if args.command == "agent":
        return agent_command(args)
    if args.command == "monitor":
        return monitor_command(args)
    if args.command == "animate":
        return animate_command(args)
    if args.command == "compile":
        return compile_command(args)
    build_parser().print_help()
    return EXIT_USAGE


def entry() -> None:
    """Console-script entry: like main(), but a closed pipe (| head) is not an error.

    In the command's own process, Numba's OpenMP threads wait for the next parallel loop
    asleep (``OMP_WAIT_POLICY=PASSIVE``, unless it is set): GNU OpenMP's default spins for
    a while first, which holds a core through every serial part of a tick that the run's
    other threads (the imports beside it) and other processes could use (docs/performance.md)."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    try:
        code = main()
        sys.stdout.flush()
    except KeyboardInterrupt:  # a second stop signal: quit at once (see skyflock.signals)
        print("skyflock: stopped at once; metrics.json holds the last checkpoint if one was "
              "written", file=sys.stderr)
        code = 130
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        code = 0
    sys.exit(code)
