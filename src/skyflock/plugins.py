"""Laws and paths named in a scenario as ``"package.module:Name"``: finding and configuring
them, with one-line errors that name the scenario key and the object.

The role-specific contracts live with their roles (``control/contracts.py`` for rate
controllers, ``trajectories/paths.py`` for leader paths); this module only imports the
named object and builds its ``Params`` dataclass from the scenario's table for it.
"""

from __future__ import annotations

import dataclasses
import importlib
import re
from collections.abc import Mapping
from typing import Any

SPEC = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")


class PluginError(ValueError):
    """A named law cannot be used; the message is one line naming it and what is wrong."""


def is_spec(name: str) -> bool:
    """``"package.module:Name"`` (a user's object) rather than a built-in name."""
    return bool(SPEC.match(name))


def load_object(spec: str, key: str) -> Any:
    """The object ``"package.module:Name"`` names; ``key`` is the scenario key naming it."""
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


def check_members(obj: Any, spec: str, key: str, methods: tuple[str, ...],
                  contract: str) -> None:
    """``obj`` has a dataclass ``Params`` and callable ``methods``."""
    missing = [m for m in methods if not callable(getattr(obj, m, None))]
    if missing:
        raise PluginError(f"{key}: {spec!r} lacks the {contract} method(s) "
                          f"{', '.join(missing)}")
    params = getattr(obj, "Params", None)
    if not (isinstance(params, type) and dataclasses.is_dataclass(params)):
        raise PluginError(f"{key}: {spec!r}: Params must be a dataclass of its parameters")


def make_params(obj: Any, table: Mapping[str, Any], spec: str, table_name: str) -> Any:
    """``obj.Params`` from the scenario's ``[table_name]`` table, unknown keys refused."""
    known = {f.name for f in dataclasses.fields(obj.Params)}
    for k in table:
        if k not in known:
            raise PluginError(f"{table_name}.{k}: unknown key for {spec!r} "
                              f"(known: {', '.join(sorted(known)) or 'none'})")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}
    try:
        return obj.Params(**values)
    except (TypeError, ValueError) as exc:
        raise PluginError(f"{table_name}: {spec!r} refused its parameters ({exc})") from None


def configured(spec: str, key: str, table: Mapping[str, Any], table_name: str,
               methods: tuple[str, ...], contract: str, *context: Any) -> tuple[Any, Any]:
    """(object, gains): the object ``spec`` names, checked to have ``Params`` and ``methods``,
    and what its ``gains(params, *context)`` makes of the ``[table_name]`` table."""
    obj = load_object(spec, key)
    check_members(obj, spec, key, methods, contract)
    params = make_params(obj, table, spec, table_name)
    try:
        return obj, obj.gains(params, *context)
    except Exception as exc:  # a plug-in can fail in any way: report it on one line
        raise PluginError(f"{key}: {spec!r}: gains() failed ({one_line(exc)})") from None


def one_line(exc: BaseException) -> str:
    """``Type: first line of the message`` (at most 200 characters)."""
    text = str(exc).splitlines()[0][:200] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
