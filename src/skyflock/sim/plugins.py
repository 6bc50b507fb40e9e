"""The compiled loops for a scenario: the built-in ones, or copies with a user's laws.

A user rate controller's ``update`` is compiled into the loops in place of the stand-in
``inner_loop.user_rate_update``, a user formation law's ``pull`` and ``error`` in place of
``outer_loop.user_formation_pull`` and ``tick_loop.user_formation_error``: the functions on
the way from ``run_ticks`` to the stand-ins are compiled a second time with those names
rebound (``skyflock.jit.recompiled``), cached in a folder of their own named after a digest
of the laws' modules, so an edited law is recompiled and different laws never share a cache
entry. Plain-Python functions are compiled with Numba when they can be; loading the
scenario already refused the ones that cannot.
"""

from __future__ import annotations

import hashlib
import inspect
import threading
from pathlib import Path
from typing import Any, NamedTuple

from ..control.plugins import compilable
from ..jit import (
    CACHE_DIR,
    HAVE_NUMBA,
    boxed,
    njit,
    python_bridge,
    recompiled,
    set_threads,
    thread_cap,
)
from ..plugins import PluginError
from ..scenarios.model import Scenario
from . import inner_loop, outer_loop, tick_loop
from .inner_loop import user_law


class Loops(NamedTuple):
    """The compiled functions a run calls."""

    inner_steps: Any  # sim.inner_loop.inner_steps or its copy
    run_ticks: Any  # sim.tick_loop.run_ticks or its copy
    follower_commands: Any  # sim.outer_loop.follower_commands or its copy (agents)
    leader_command: Any  # sim.outer_loop.leader_command or its copy (agents)
    name: str  # "builtin", or the cache folder of the copies


BUILTIN = Loops(inner_loop.inner_steps, tick_loop.run_ticks, outer_loop.follower_commands,
                outer_loop.leader_command, "builtin")
_MADE: dict[tuple[str, ...], Loops] = {}
# [vehicles] with physics.threads = 0, a swarm this large steps on every core: below it,
# waking the threads at every outer tick costs more than it saves
THREADS_FROM = 256


def threads_for(s: Scenario) -> int:
    """How many threads step the vehicles of ``s`` between outer ticks (``physics.threads``),
    set for the calling thread's compiled loops, at most the process's cap (a sweep worker's
    share of the cores). Only the main thread of a process uses more than one: Numba's
    workqueue threading layer (its choice without OpenMP or TBB, and a forked sweep
    worker's) ends the process when two threads launch parallel loops at once (runs in a
    thread pool, a Dask worker's threads)."""
    n = s.physics.threads
    if n == 1 or (n == 0 and s.vehicles < THREADS_FROM) or thread_cap() == 1:
        return 1  # Numba's threads are not even started
    if threading.current_thread() is not threading.main_thread():
        return 1  # the same states, on this thread
    return set_threads(n)


def _digest(law: Any) -> str:
    """A digest of the source file that defines ``law`` (its class or module)."""
    if law is None:
        return "-"
    try:
        text = Path(inspect.getfile(law)).read_bytes()
    except (OSError, TypeError):
        text = repr(law).encode()
    return hashlib.sha256(text).hexdigest()[:16]


def _compiled(f: Any, what: str) -> Any:
    """A user law's function as a compiled one (it is already, or plain Numba-able code)."""
    if not HAVE_NUMBA or hasattr(f, "py_func"):
        return f
    try:
        return njit(cache=False)(f)
    except Exception as exc:  # Numba refuses in many ways: one line
        raise PluginError(f"{what} cannot be compiled ({type(exc).__name__})") from None


def _rate_update(rate: Any, gains: Any) -> Any:
    """The user rate law's update for the compiled loop: compiled, or (plain Python that
    Numba cannot compile) called through a bridge into Python at every step."""
    if compilable(rate, gains):
        return _compiled(rate.update, "update")
    z = (0.0, 0.0, 0.0)
    sample = rate.update(gains, rate.initial(gains, z), z, z, z, False)
    return python_bridge(rate.update, (sample[0], tuple(float(v) for v in sample[1])))


# long: one copy per kind of user law, each a few lines
def _make(rate: Any, rate_gains: Any, shape: Any, position: Any, cache: Path | None,
          threads: bool) -> Loops:
    """Copies of the loops calling the user rate law ``rate``, formation law ``shape`` and
    position controller ``position`` (None: the built-in), cached in ``cache`` (not cached if
    they call Python); ``threads``: with the vehicles' physics steps on Numba's threads."""
    steps, commands = inner_loop.inner_steps, outer_loop.follower_commands
    leader = outer_loop.leader_command
    ticks: dict[str, Any] = {}
    outer: dict[str, Any] = {}
    if rate is not None:
        update = _rate_update(rate, rate_gains)
        threads = threads and compilable(rate, rate_gains)  # Python's laws: one thread (GIL)
        cache = cache if compilable(rate, rate_gains) else None  # calls Python: not cached
        vehicle = {"vehicles_steps": recompiled(inner_loop.vehicles_steps,
                                                {"user_rate_update": update}, cache)}
        steps = recompiled(steps, vehicle, cache)
        physics = {"inner_steps": steps, "inner_steps_threads": steps}
        if threads:  # boxed() too: a function cached beside the built-ins must never see a
            # user law's types (its cache index would then name the law's module)
            physics["inner_steps_threads"] = recompiled(
                inner_loop.inner_steps_threads,
                {**vehicle, "boxed": recompiled(boxed, {}, cache)}, cache)
        ticks["_physics"] = recompiled(tick_loop._physics, physics, cache)
    if shape is not None:
        commands = recompiled(commands, {"user_formation_pull": _compiled(shape.pull, "pull")},
                              cache)
        outer["follower_commands"] = commands
        ticks["_record_before"] = recompiled(
            tick_loop._record_before, {"user_formation_error": _compiled(shape.error, "error")},
            cache)
    if position is not None:
        leader = recompiled(leader, {"user_position_accel": _compiled(position.accel, "accel")},
                            cache)
        outer["leader_command"] = leader
    if outer:
        ticks["_outer_tick"] = recompiled(tick_loop._outer_tick, outer, cache)
    return Loops(steps, recompiled(tick_loop.run_ticks, ticks, cache), commands, leader,
                 cache.name if cache is not None else "uncached")


def loops_for(s: Scenario, threads: bool = False) -> Loops:
    """The loops that fly ``s`` (copies compiled with its user laws, if it names any);
    ``threads``: a run whose physics steps go on Numba's threads (:func:`threads_for`)."""
    rate, rate_gains = user_law(s)
    shape, _ = outer_loop.user_formation_law(s)
    position, _ = outer_loop.user_position_law(s)
    if rate is None and shape is None and position is None:
        return BUILTIN
    threads = threads and rate is not None  # only the user rate law's copy differs
    key = (s.control.rate_controller, _digest(rate), s.formation.law, _digest(shape),
           s.control.position_controller, _digest(position), "threads" if threads else "-")
    if key not in _MADE:
        digest = hashlib.sha256("|".join(key).encode()).hexdigest()[:16]
        _MADE[key] = _make(rate, rate_gains, shape, position,
                           CACHE_DIR / f"user-laws-{digest}", threads)
    return _MADE[key]


def user_laws(s: Scenario, state: Any) -> tuple[Any, Any, Any, Any]:
    """(rate gains, rate states, formation gains, position gains) of the user laws of ``s``
    for the swarm ``state`` (NoUserLaw stand-ins for the built-ins): ``run_ticks``' ``user``."""
    rate_gains, rate_states = inner_loop.user_rate(s, state)
    return (rate_gains, rate_states, outer_loop.user_formation_law(s)[1],
            outer_loop.user_position_law(s)[1])
