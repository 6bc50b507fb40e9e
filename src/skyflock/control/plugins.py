"""Rate controllers named in a scenario: the built-in ones, or a user's ``"module:Name"``.

:func:`rate_law` finds the object ``control.rate_controller`` names, checks it against the
``control.contracts.RateLaw`` contract, builds its ``Params`` from the ``[rate_params]``
table and tries its ``gains``, ``initial`` and ``update`` once on a vehicle at rest, so that
anything wrong stops the run before it starts, in one line naming the controller.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import re
from collections.abc import Mapping
from typing import Any

from ..dynamics.params import QuadrotorParams
from ..jit import HAVE_NUMBA, njit
from .l1 import BaselineLaw, L1Law
from .pid import PidLaw

BUILTIN_RATE_LAWS: dict[str, Any] = {"l1": L1Law, "baseline": BaselineLaw, "pid": PidLaw}
SPEC = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")
KEY = "control.rate_controller"


class PluginError(ValueError):
    """A named law cannot be used; the message is one line naming it and what is wrong."""


def is_spec(name: str) -> bool:
    """``"package.module:Name"`` (a user's law) rather than a built-in name."""
    return bool(SPEC.match(name))


def load_object(spec: str, key: str = KEY) -> Any:
    """The object ``"package.module:Name"`` names."""
    if not is_spec(spec):
        raise PluginError(f"{key}: {spec!r} is not 'package.module:Name'")
    module, _, name = spec.partition(":")
    try:
        mod = importlib.import_module(module)
    except Exception as exc:  # an import can fail in any way: report it on one line
        raise PluginError(f"{key}: {spec!r}: cannot import {module!r} "
                          f"({type(exc).__name__}: {exc})") from None
    if not hasattr(mod, name):
        raise PluginError(f"{key}: {spec!r}: module {module!r} has no {name!r}")
    return getattr(mod, name)


def _check_shape(law: Any, spec: str) -> None:
    missing = [m for m in ("gains", "initial", "update") if not callable(getattr(law, m, None))]
    if missing:
        raise PluginError(f"{KEY}: {spec!r} lacks the RateLaw method(s) {', '.join(missing)} "
                          "(see control/contracts.py)")
    params = getattr(law, "Params", None)
    if not (isinstance(params, type) and dataclasses.is_dataclass(params)):
        raise PluginError(f"{KEY}: {spec!r}: Params must be a dataclass of its parameters")


def make_params(law: Any, table: Mapping[str, Any], spec: str) -> Any:
    """``law.Params`` from the ``[rate_params]`` table, every unknown key refused."""
    known = {f.name for f in dataclasses.fields(law.Params)}
    for k in table:
        if k not in known:
            raise PluginError(f"rate_params.{k}: unknown key for {spec!r} "
                              f"(known: {', '.join(sorted(known)) or 'none'})")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}
    try:
        return law.Params(**values)
    except (TypeError, ValueError) as exc:
        raise PluginError(f"rate_params: {spec!r} refused its parameters ({exc})") from None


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
                          f"({type(exc).__name__}: {str(exc).splitlines()[0][:200]})") from None
    if not (isinstance(out, tuple) and len(out) == 2 and _finite_vec(tuple(out[1]))):
        raise PluginError(f"{KEY}: {spec!r}: update must return (state, torque) with a finite "
                          f"3-tuple torque [N m] (got {out!r:.120})")
    if HAVE_NUMBA and not hasattr(law.update, "py_func"):  # plain code: compiled in the loop
        try:
            njit(cache=False)(law.update)(gains, s0, z, z, z, False)
        except Exception as exc:  # Numba refuses in many ways: report it on one line
            raise PluginError(f"{KEY}: {spec!r}: update cannot be compiled by Numba "
                              f"({type(exc).__name__}); a rate controller runs inside the "
                              "compiled loop: write it over floats and tuples") from None
    return s0


def rate_law(spec: str, table: Mapping[str, Any], vehicle: QuadrotorParams,
             dt: float) -> tuple[Any, Any]:
    """(law, gains) of the user's rate controller ``spec`` ("package.module:Name") with the
    ``[rate_params]`` ``table``. (The built-in names take their parameters from their own
    tables, ``[l1]`` and ``[pid]``; their law objects are in ``BUILTIN_RATE_LAWS``.)"""
    name = spec
    law = load_object(spec)
    _check_shape(law, spec)
    try:
        gains = law.gains(make_params(law, table, name), vehicle, dt)
    except PluginError:
        raise
    except Exception as exc:  # a plug-in can fail in any way: report it on one line
        raise PluginError(f"{KEY}: {name!r}: gains() failed ({type(exc).__name__}: "
                          f"{str(exc).splitlines()[0][:200]})") from None
    try_once(law, gains, name)
    return law, gains
