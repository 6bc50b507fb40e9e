"""Rate controllers named in a scenario: the built-in ones, or a user's ``"module:Name"``
(found and configured by ``skyflock.plugins``).

:func:`rate_law` finds the object ``control.rate_controller`` names, checks it against the
``control.contracts.RateLaw`` contract, builds its ``Params`` from the ``[rate_params]``
table and tries its ``gains``, ``initial`` and ``update`` once on a vehicle at rest, so that
anything wrong stops the run before it starts, in one line naming the controller.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..dynamics.params import QuadrotorParams
from ..jit import HAVE_NUMBA, njit
from ..plugins import PluginError, configured, one_line

__all__ = ["BUILTIN_RATE_LAWS", "compilable", "position_law", "rate_law", "try_once"]
from .l1 import BaselineLaw, L1Law
from .pid import PidLaw

BUILTIN_RATE_LAWS: dict[str, Any] = {"l1": L1Law, "baseline": BaselineLaw, "pid": PidLaw}
KEY = "control.rate_controller"
METHODS = ("gains", "initial", "update")


def _finite_vec(v: Any) -> bool:
    return (isinstance(v, tuple) and len(v) == 3
            and all(isinstance(x, (int, float)) and math.isfinite(x) for x in v))


def try_once(law: Any, gains: Any, spec: str) -> Any:
    """One ``update`` of a vehicle at rest: its state, or why the law cannot run."""
    z = (0.0, 0.0, 0.0)
    try:
        s0 = law.initial(gains, z)
        out = law.update(gains, s0, z, z, z, False)
    except Exception as exc:  # a plug-in can fail in any way: report it on one line
        raise PluginError(f"{KEY}: {spec!r} failed on a vehicle at rest "
                          f"({one_line(exc)})") from None
    if not (isinstance(out, tuple) and len(out) == 2 and _finite_vec(tuple(out[1]))):
        raise PluginError(f"{KEY}: {spec!r}: update must return (state, torque) with a finite "
                          f"3-tuple torque [N m] (got {out!r:.120})")
    return s0


def compilable(law: Any, gains: Any) -> bool:
    """Whether Numba compiles ``law.update`` (else the loop calls it in Python)."""
    if not HAVE_NUMBA:
        return False
    if hasattr(law.update, "py_func"):
        return True
    z = (0.0, 0.0, 0.0)
    try:
        njit(cache=False)(law.update)(gains, law.initial(gains, z), z, z, z, False)
    except Exception:  # Numba refuses in many ways: the Python path takes the law then
        return False
    return True


def rate_law(spec: str, table: Mapping[str, Any], vehicle: QuadrotorParams,
             dt: float) -> tuple[Any, Any]:
    """(law, gains) of the user's rate controller ``spec`` ("package.module:Name") with the
    ``[rate_params]`` ``table``. (The built-in names take their parameters from their own
    tables, ``[l1]`` and ``[pid]``; their law objects are in ``BUILTIN_RATE_LAWS``.)"""
    law, gains = configured(spec, KEY, table, "rate_params", METHODS, "RateLaw", vehicle, dt)
    try_once(law, gains, spec)
    return law, gains


def position_law(spec: str, table: Mapping[str, Any], vehicle: QuadrotorParams,
                 cascade: Any) -> tuple[Any, Any]:
    """(law, gains) of the user position controller ``spec`` with its ``[position_params]``,
    tried once on a vehicle at rest at its reference."""
    key = "control.position_controller"
    law, gains = configured(spec, key, table, "position_params", ("gains", "accel"),
                            "PositionLaw", vehicle, cascade)
    z = (0.0, 0.0, 0.0)
    try:
        out = law.accel(gains, np.zeros(12), z, z, z)
    except Exception as exc:  # a plug-in can fail in any way: report it on one line
        raise PluginError(f"{key}: {spec!r} failed on a vehicle at rest "
                          f"({one_line(exc)})") from None
    if not _finite_vec(tuple(out) if isinstance(out, tuple) else ()):
        raise PluginError(f"{key}: {spec!r}: accel must return a finite 3-tuple [m/s^2] "
                          f"(got {out!r:.80})")
    if HAVE_NUMBA and not hasattr(law.accel, "py_func"):
        try:
            njit(cache=False)(law.accel)(gains, np.zeros(12), z, z, z)
        except Exception as exc:  # Numba refuses in many ways: one line
            raise PluginError(f"{key}: {spec!r}: accel cannot be compiled by Numba "
                              f"({type(exc).__name__})") from None
    return law, gains
