"""``skyflock run`` and ``skyflock launch``: a scenario flown, its outputs written."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from .common import fail
from .tools import animate_after, animate_ready


def run_command(args: argparse.Namespace) -> int:
    from .. import signals
    from ..outputs import OutputError, preload, series_kind, write_checkpoint, write_outputs
    from ..plots.animation import AnimationError
    from ..scenarios import ScenarioError, load
    from ..sim.runner import run
    from ..sim.setup import SetupError

    overrides = list(args.overrides)
    if args.interface:
        overrides.append(f"dds.interface={args.interface!r}")
    from ..comms.config import check_interface
    from ..comms.dds_errors import TransportError

    try:
        scenario = load(args.scenario, overrides, mode="run")
        if (scenario.transport == "dds" or args.interface) and not scenario.dds.config_file:
            check_interface(scenario.dds.interface, "--interface / dds.interface")
        out = args.out or Path("out") / scenario.name
        animate_ready(args, scenario)
        _ready(scenario, out)
    except (ScenarioError, OutputError, SetupError, TransportError, AnimationError) as exc:
        return fail(str(exc))
    _l1_warning(scenario)
    total = scenario.duration * (1 + len(scenario.compare))
    bar, progress = _progress(total)
    # matplotlib's and pyarrow's imports, beside the run
    preload(plots=not args.no_plots, arrow=series_kind(scenario) == "parquet")
    try:
        res = run(scenario, progress=progress,
                  checkpoint=lambda partial: write_checkpoint(partial, out),
                  checkpoint_every=args.checkpoint)
        if bar is not None:
            bar.close()
            bar = None
        metrics = write_outputs(res, out, plots=not args.no_plots, overrides=args.overrides)
    except (SetupError, TransportError) as exc:
        return fail(str(exc))
    finally:
        if bar is not None:
            bar.close()
    _print_summary(metrics, out)
    animate_after(args, out)
    return _exit_code(metrics, signals.requested())


def _ready(scenario, out: Path) -> None:
    """The checks before a run or launch: the leader's path can be flown, the output folder
    takes the outputs (stale ones removed), and a big run is announced."""
    from ..outputs import check_size, prepare_out, remove_stale
    from ..sim.reach import check_reach

    check_reach(scenario)
    prepare_out(out)
    note = check_size(scenario, out)
    removed = remove_stale(out)  # only once the run will go ahead
    if removed:
        print(f"skyflock: note: replacing an earlier run's {', '.join(removed)} in {out}/",
              file=sys.stderr)
    if note:
        print(f"skyflock: note: {note}", file=sys.stderr)


def _exit_code(metrics: dict, stop) -> int:
    """128 + signal after a stop signal, 2 for a user law's bad output, 1 for a crash, a
    divergence or a run that did not converge, else 0."""
    status = metrics["exit_status"]
    if stop is not None:
        return int(stop.exit_code)
    if status.startswith("stopped: control.rate_controller"):
        print(f"skyflock: error: {status}", file=sys.stderr)
        return 2
    return 0 if not status.startswith(("diverged", "ground")) else 1


def _l1_warning(scenario) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from ..control.analysis import analyse
        a = analyse(scenario.l1, scenario.vehicle, scenario.vehicle.inertia,
                    scenario.vehicle.inertia * (1.0 + scenario.uncertainty.inertia))
    if scenario.control.rate_controller == "l1" and not a.condition_holds:
        print(
            f"skyflock: warning: L1-norm condition (eq. 24) violated: |G|_L1 L = "
            f"{a.l1_norm_condition:.3g} >= 1 (|G|_L1 = {a.g_l1_norm:.3g}, L = "
            f"{a.lipschitz_bound:.3g}); raise l1.filter_gain or lower l1.rate_bound",
            file=sys.stderr,
        )


def launch_command(args: argparse.Namespace) -> int:
    from .. import signals
    from ..comms.config import check_interface
    from ..comms.dds_errors import TransportError
    from ..distributed import priority
    from ..distributed.agent import LATE_NOTABLE
    from ..distributed.launch import launch
    from ..outputs import OutputError, write_outputs
    from ..plots.animation import AnimationError
    from ..scenarios import ScenarioError, load
    from ..security import SecurityError, check_swarm
    from ..sim.setup import SetupError

    try:
        scenario = load(args.scenario, args.overrides, mode="distributed")
        if not scenario.dds.config_file:
            check_interface(args.interface)
        # every agent can fly secured, and the leader with its nice value, before any starts
        check_swarm(scenario.dds, scenario.vehicles)
        priority.check(scenario)
        out = args.out or Path("out") / f"{scenario.name}-launch"
        animate_ready(args, scenario)
        _ready(scenario, out)
    except (ScenarioError, SecurityError, OutputError, SetupError, TransportError,
            AnimationError) as exc:
        return fail(str(exc))
    res = launch(scenario, args.scenario, args.overrides, out, args.interface)
    metrics = write_outputs(res, out, plots=not args.no_plots, overrides=args.overrides)
    _print_summary(metrics, out)
    animate_after(args, out)
    late, ticks = res.comm.get("late_ticks", 0), res.comm.get("ticks", 0)
    if ticks and late >= LATE_NOTABLE * ticks:
        print(f"skyflock: warning: {late} of {ticks} agent ticks late ({100.0 * late / ticks:.1f}"
              " %): they began more than a period after they were due", file=sys.stderr)
    stop = signals.requested()
    if stop is not None:
        return int(stop.exit_code)
    return 0 if metrics["exit_status"] == "completed" else 1


def _progress(total: float):
    if not sys.stderr.isatty():
        return None, None
    import shutil

    from tqdm import tqdm

    # a pseudo-terminal may report a size of 0 x 0, with which tqdm draws nothing
    size = shutil.get_terminal_size(fallback=(80, 24))
    bar = tqdm(total=round(total, 3), unit="sim s", delay=2.0, leave=False,
               ncols=size.columns or 80, nrows=size.lines or 24,
               bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]")
    last = [0.0]

    def tick(t: float) -> None:
        step = t - last[0] if t >= last[0] else t
        last[0] = t
        bar.update(step)

    return bar, tick


def _print_summary(m: dict, out: Path) -> None:
    keys = ("converged", "exit_status", "formation_radius_error_final",
            "formation_radius_error_rms", "min_follower_separation", "leader_tracking_error_rms",
            "settling_time", "l1_prediction_error_max", "l1_prediction_error_bound",
            "l1_norm_condition", "real_time_factor")
    for k in keys:
        if k in m:
            v = m[k]
            print(f"{k:30s} {v:.4g}" if isinstance(v, float) else f"{k:30s} {v}")
    for name, c in m.get("comparison", {}).items():
        rms = c["leader_tracking_error_rms"]
        print(f"comparison {name:19s} leader_tracking_error_rms {rms:.4g}")
    from ..metrics.summary import failing

    for line in failing(m):
        print(f"not met: {line}")
    print(f"outputs in {out}/")
