"""``skyflock experiment loss | failover`` and ``skyflock sweep``: argument parsing and the
one-line errors."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .. import signals


def _numbers(text: str, field: str, lo: float, hi: float) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ValueError(f"{field}: a comma-separated list of numbers in [{lo:g}, {hi:g}] "
                         f"(got {text!r})") from None
    if not vals or any(not lo <= v <= hi for v in vals):
        raise ValueError(f"{field}: every value must be in [{lo:g}, {hi:g}] (got {text!r})")
    return vals


def add_parsers(sub, parser_class: type[argparse.ArgumentParser]) -> None:
    from .sweep_cli import add_parser as add_sweep_parser

    add_sweep_parser(sub, parser_class)
    e = sub.add_parser("experiment", help="fault experiments: loss sweep, leader failover")
    esub = e.add_subparsers(dest="experiment", parser_class=parser_class)
    lo = esub.add_parser("loss", help="every QoS x packet loss x seed, one launch each")
    lo.add_argument("scenario")
    lo.add_argument("--loss", default="0,10,20,30,40",
                    help="packet loss in %% (default 0,10,20,30,40)")
    lo.add_argument("--qos", default="qos1,qos2", help="profiles (default qos1,qos2)")
    lo.add_argument("--seeds", type=int, default=1, help="runs per combination, seeds 1..N")
    lo.add_argument("--injector", default="auto", help="auto | nftables (root) | cyclone")
    lo.add_argument("--out", type=Path, default=None, help="default out/NAME-loss")
    lo.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    fo = esub.add_parser("failover", help="SIGKILL the leader mid-run; time the backup's takeover")
    fo.add_argument("scenario")
    fo.add_argument("--kill-at", type=float, default=None, help="sim time of the SIGKILL [s]")
    fo.add_argument("--out", type=Path, default=None, help="default out/NAME-failover")
    fo.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")


def main(args: argparse.Namespace) -> tuple[int, str | None]:
    """(exit code, error message or None); a stop signal ends the experiment after what it
    recorded is written, with 128 + the signal's number."""
    from ..scenarios import ScenarioError, load

    if args.command == "sweep":
        from .sweep_cli import main as sweep

        return sweep(args)
    try:
        s = load(args.scenario, args.overrides, mode="distributed")
    except ScenarioError as exc:
        return 2, str(exc)
    if args.experiment not in ("loss", "failover"):
        return 2, "experiment: choose one of loss, failover"
    with signals.stop_on_signals():
        code, err = _loss(args, s) if args.experiment == "loss" else _failover(args, s)
    stop = signals.requested()
    return (stop.exit_code if stop is not None and err is None else code), err


def _loss(args: argparse.Namespace, s) -> tuple[int, str | None]:
    from .loss import Sweep, run_sweep

    try:
        losses = _numbers(args.loss, "--loss", 0.0, 100.0)
        qos = tuple(q.strip() for q in args.qos.split(",") if q.strip())
        if not qos or any(q not in ("qos1", "qos2", "custom") for q in qos):
            raise ValueError("--qos: a comma-separated list of qos1, qos2, custom "
                             f"(got {args.qos!r})")
        if not 1 <= args.seeds <= 100:
            raise ValueError(f"--seeds: must be an integer in [1, 100] (got {args.seeds})")
        sw = Sweep(args.scenario, tuple(args.overrides), losses, qos, args.seeds, args.injector)
        out = args.out or Path("out") / f"{s.name}-loss"
        rows = run_sweep(sw, out)
    except ValueError as exc:
        return 2, str(exc)
    print((out / "loss.md").read_text(), end="")
    print(f"outputs in {out}/ (loss.csv, loss.md, loss-summary.md, loss.png, runs/)")
    return (0 if rows else 1), None


def _failover(args: argparse.Namespace, s) -> tuple[int, str | None]:
    from .failover import run_failover

    try:
        out = args.out or Path("out") / f"{s.name}-failover"
        report = run_failover(s, args.scenario, tuple(args.overrides), out, args.kill_at)
    except ValueError as exc:
        return 2, str(exc)
    keys = ("detect_time", "reform_time", "min_follower_separation", "new_leader", "reformed",
            "exit_status")
    print(json.dumps({k: report[k] for k in keys if k in report}, indent=2))
    print(f"outputs in {out}/ (failover.json, failover.png, agents/)")
    if (rt := report.get("realtime")) is not None and not rt["pass"]:
        print(f"skyflock: warning: realtime: {100.0 * rt['value']:.1f} % of the agents' ticks "
              f"began more than failsafe.timeout = {s.failsafe.timeout:g} s after they were due "
              "(> 1 %): the processes fell behind each other, so this run measures the "
              "machine's load, not the laws", file=sys.stderr)
    return (0 if report["reformed"] else 1), None
