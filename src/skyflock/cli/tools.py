"""``skyflock scenarios``, ``compile``, ``animate`` and ``pki``, and the ``--animate`` flag of
runs."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from .common import Parser, fail


def scenarios_command() -> int:
    from ..scenarios import describe_builtin

    rows = describe_builtin()
    width = max((len(n) for n, _ in rows), default=0)
    for name, desc in rows:
        print(f"{name:<{width}}  {desc}")
    return 0


COMPILE_HELP = """\
Compile a scenario's Numba kernels into skyflock's cache (NUMBA_CACHE_DIR, else
~/.cache/skyflock), or load them if they are there, and fly nothing: the run's loop (what
'skyflock run' flies) and the agents' kernels (what each process of 'skyflock launch' and
'skyflock agent' flies). The first run after an install or an upgrade then starts at once
instead of compiling: on two cores about 2 min for the run's loop, 1.3 min more for the
agents' kernels; two processes, one with --only run and one with --only agents, compile both
side by side in about 2 min."""


def add_compile_parser(sub) -> None:
    """``skyflock compile SCENARIO``: its kernels into the cache."""
    c = sub.add_parser("compile", help="compile a scenario's kernels into the cache, so that "
                       "its first run or launch starts at once", description=COMPILE_HELP)
    c.add_argument("scenario", help="a name from 'skyflock scenarios' or a path to a TOML file")
    c.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (repeatable), as for 'skyflock run'")
    c.add_argument("--only", choices=("run", "agents"), default=None,
                   help="only the run's loop or only the agents' kernels (default: both)")


def compile_command(args: argparse.Namespace) -> int:
    from ..distributed.launch import warm_kernels
    from ..jit import CACHE_DIR, HAVE_NUMBA
    from ..scenarios import ScenarioError, load
    from ..sim.engine import warm

    parts = [("run", "the run's loop", "run", warm),
             ("agents", "the agents' kernels", "distributed", warm_kernels)]
    try:  # with both parts, a key either of them uses is accepted
        todo = [(what, load(args.scenario, args.overrides, mode=mode if args.only else None), fn)
                for key, what, mode, fn in parts if args.only in (None, key)]
    except ScenarioError as exc:
        return fail(str(exc))
    if not HAVE_NUMBA:
        return fail("Numba is not installed: there is nothing to compile (pip install numba)")
    for what, scenario, fn in todo:
        t = time.perf_counter()
        fn(scenario)
        print(f"{what} of {scenario.name}: ready in {time.perf_counter() - t:.1f} s")
    print(f"cache: {CACHE_DIR}")
    return 0


ANIMATE_FLAG_HELP = "then write OUT/animation.mp4 (skyflock animate OUT with its defaults)"
ANIMATE_HELP = """\
Write a video of a finished run from its folder (timeseries.csv and metrics.json): the swarm
from above (3D with formation.plane = "3d"), the leader's path, trails, the formation ring,
each vehicle's mode as its colour and the time: span / speed * fps frames. Render time,
measured: a 30 s run at the defaults (300 frames, a 10 s video) takes 10 s of CPU time with
3 followers, 13 to 15 s in 3D or with 100 followers; paper-fig8 (50 s, 500 frames) 16 s.
Needs the animate extra: pip install 'skyflock[animate]'."""


def add_animate_parser(sub) -> None:
    """``skyflock animate OUT_DIR``: a video of a run, from its output folder."""
    from ..plots.animation import DEFAULT_SPEED, FORMATS, FPS_RANGE

    an = sub.add_parser("animate", help="write a video (mp4 or gif) of a finished run",
                        description=ANIMATE_HELP)
    an.add_argument("out_dir", type=Path, metavar="OUT_DIR", help="the run's output folder")
    an.add_argument("--format", choices=FORMATS, default=None,
                    help="mp4 (default) or gif; default: the --out suffix")
    an.add_argument("--fps", type=int, default=None,
                    help=f"frames per second, {FPS_RANGE[0]} to {FPS_RANGE[1]} "
                    "(default 30 for mp4, 15 for gif)")
    an.add_argument("--speed", type=float, default=DEFAULT_SPEED,
                    help=f"simulated seconds per video second (default {DEFAULT_SPEED:g}: a "
                    "60 s run gives a 20 s video)")
    an.add_argument("--out", type=Path, default=None, metavar="FILE",
                    help="the video file (default OUT_DIR/animation.FORMAT)")


def animate_command(args: argparse.Namespace) -> int:
    from ..plots.animation import AnimationError, AnimationOptions, animate

    opts = AnimationOptions(args.format, args.fps, args.speed, args.out)
    try:
        path, frames = animate(args.out_dir, opts)
    except AnimationError as exc:
        return fail(str(exc))
    print(f"{path} ({frames} frames)")
    return 0


def animate_ready(args: argparse.Namespace, scenario) -> None:
    """--animate: the run will leave a time series, and the extra is installed."""
    if args.animate:
        from ..plots.animation import check_extra, check_scenario

        check_scenario(scenario.to_dict())
        check_extra()


def animate_after(args: argparse.Namespace, out: Path) -> None:
    if args.animate:
        from ..plots.animation import AnimationError, AnimationOptions, animate

        try:
            path, frames = animate(out, AnimationOptions())
            print(f"animation in {path} ({frames} frames)")
        except AnimationError as exc:
            fail(str(exc))


def add_pki_parser(sub) -> None:
    """``skyflock pki init``: the DDS Security CA, identities and signed documents."""
    pk = sub.add_parser("pki", help="DDS Security: make a CA, vehicle identities, signed documents")
    pki_sub = pk.add_subparsers(dest="pki_command", parser_class=Parser, required=True,
                                metavar="init")
    i = pki_sub.add_parser("init", help="a new CA, identities vehicle-0 .. vehicle-(N-1) and the "
                           "signed governance and permissions (needs the openssl command)")
    i.add_argument("--out", type=Path, required=True, help="a new or empty folder")
    i.add_argument("--vehicles", type=int, required=True,
                   help="how many vehicles (leader + followers): identities vehicle-0 .. N-1")
    i.add_argument("--read-only", default="", metavar="ID,...",
                   help="vehicle ids allowed to subscribe only")
    i.add_argument("--days", type=int, default=365, help="validity [days] (default 365)")


def pki_command(args: argparse.Namespace) -> int:
    from ..security.pki import PkiError, PkiParams, init_pki, parse_ids

    try:
        params = PkiParams(args.vehicles, parse_ids(args.read_only), args.days)
        made = init_pki(args.out, params)
    except PkiError as exc:
        return fail(str(exc))
    ro = f", read-only {','.join(map(str, params.read_only))}" if params.read_only else ""
    print(f"PKI in {made.root}/: CA, vehicle-0 .. vehicle-{params.vehicles - 1}{ro}, "
          f"governance.p7s, permissions.p7s (valid {params.days} days)")
    return 0
