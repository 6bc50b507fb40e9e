"""The compiled loops for a scenario: the built-in ones, or copies with a user's rate law.

A user rate controller's ``update`` is compiled into the loops in place of the stand-in
``inner_loop.user_rate_update``: ``inner_steps`` and ``run_ticks`` (which calls it) are
compiled a second time with that one name rebound (``skyflock.jit.recompiled``), cached in
a folder of their own named after a digest of the law's module, so an edited law is
recompiled and different laws never share a cache entry. A plain-Python ``update`` is
compiled with Numba when it can be; one that cannot stops with one line before the run.
"""

from __future__ import annotations

import hashlib
import inspect
from pathlib import Path
from typing import Any, NamedTuple

from ..jit import CACHE_DIR, HAVE_NUMBA, njit, recompiled
from ..plugins import PluginError, load_object
from ..scenarios.model import Scenario
from . import inner_loop, tick_loop
from .inner_loop import user_law


class Loops(NamedTuple):
    """The compiled functions a run calls."""

    inner_steps: Any  # sim.inner_loop.inner_steps or its copy
    run_ticks: Any  # sim.tick_loop.run_ticks or its copy


BUILTIN = Loops(inner_loop.inner_steps, tick_loop.run_ticks)
_MADE: dict[tuple[str, str], Loops] = {}


def _digest(law: Any) -> str:
    """A digest of the source file that defines ``law`` (its class or module)."""
    try:
        text = Path(inspect.getfile(law)).read_bytes()
    except (OSError, TypeError):
        text = repr(law).encode()
    return hashlib.sha256(text).hexdigest()[:16]


def _compiled_update(law: Any, spec: str) -> Any:
    update = law.update
    if not HAVE_NUMBA or hasattr(update, "py_func"):
        return update
    try:
        return njit(cache=False)(update)
    except Exception as exc:  # Numba refuses in many ways: one line
        raise PluginError(f"control.rate_controller: {spec!r}: update cannot be compiled "
                          f"({type(exc).__name__})") from None


def loops_for(s: Scenario) -> Loops:
    """The loops that fly ``s`` (copies compiled with its user rate law, if it names one)."""
    law, _ = user_law(s)
    if law is None:
        return BUILTIN
    spec = s.control.rate_controller
    key = (spec, _digest(law))
    if key not in _MADE:
        obj = load_object(spec, "control.rate_controller")
        cache = CACHE_DIR / f"rate-law-{key[1]}"
        steps = recompiled(inner_loop.inner_steps,
                           {"user_rate_update": _compiled_update(obj, spec)}, cache)
        _MADE[key] = Loops(steps, recompiled(tick_loop.run_ticks, {"inner_steps": steps},
                                             cache))
    return _MADE[key]
