"""Formation laws named in a scenario: the built-in ring and wedge, or a user's
``formation.law = "package.module:Name"`` with its ``[formation_params]`` table.

A formation law says where each follower belongs: it is an object with

``Params``
    a frozen dataclass of its parameters, each with a default (the ``[formation_params]``
    table sets them by name);
``gains(params, formation, followers) -> G``
    the record the law reads (a ``NamedTuple`` of floats, ints, bools and tuples of them),
    from its parameters, the scenario's ``[formation]`` (``FormationParams``: spacing L,
    K_c, the plane ...) and the number of followers;
``pull(gains, i, x, leader_pos, leader_vel) -> Vec3``
    the shape's attraction [m/s^2] on follower ``i`` (1..F) in state ``x`` (12 numbers, see
    ``dynamics.quadrotor``), given what it knows of the leader (position [m], velocity
    [m/s], world frame, z up); skyflock adds the repulsion between followers (eq. 50), the
    damping of ``formation.damping_mode`` and, on the horizontal plane, the altitude hold;
``error(gains, i, x, leader) -> float``
    follower i's formation error [m], recorded and reported (``leader``: its 12 numbers).

``pull`` and ``error`` run inside the compiled control loop: they must be Numba-compilable.
The built-in ``RingLaw`` (eq. 26-50) and ``WedgeLaw`` are written against the same contract.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..jit import HAVE_NUMBA, njit
from ..plugins import PluginError, configured, one_line
from .potentials import FormationGains, FormationParams, formation_gains, shape_error, shape_pull

KEY = "formation.law"


@runtime_checkable
class FormationLaw(Protocol):
    """Where each follower belongs (see the module)."""

    Params: type

    def gains(self, params: Any, formation: FormationParams, followers: int) -> tuple: ...

    def pull(self, gains: Any, i: int, x: Any, leader_pos: Any, leader_vel: Any) -> tuple: ...

    def error(self, gains: Any, i: int, x: Any, leader: Any) -> float: ...


class RingLaw:
    """The paper's ring, eq. (26)-(50), as a ``FormationLaw`` (its Params: [formation]'s)."""

    Params = FormationParams

    @staticmethod
    def gains(params: FormationParams, formation: FormationParams,
              followers: int) -> FormationGains:
        return formation_gains(dataclasses.replace(params, law="ring"))

    pull = staticmethod(shape_pull)
    error = staticmethod(shape_error)


class WedgeLaw(RingLaw):
    """The wedge (``formation.law = "wedge"``) as a ``FormationLaw``."""

    @staticmethod
    def gains(params: FormationParams, formation: FormationParams,
              followers: int) -> FormationGains:
        return formation_gains(dataclasses.replace(params, law="wedge"))


def _try(law: Any, gains: Any, spec: str) -> None:
    """One pull and one error of follower 1 at rest 3 m from a leader at rest."""
    x = np.zeros(12)
    x[0], lead = 3.0, np.zeros(12)
    try:
        pull = law.pull(gains, 1, x, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        err = law.error(gains, 1, x, lead)
    except Exception as exc:  # a plug-in can fail in any way: report it on one line
        raise PluginError(f"{KEY}: {spec!r} failed on a follower at rest "
                          f"({one_line(exc)})") from None
    ok = (isinstance(pull, tuple) and len(pull) == 3
          and all(isinstance(v, (int, float)) and math.isfinite(v) for v in pull))
    if not ok or not (isinstance(err, (int, float)) and math.isfinite(err)):
        raise PluginError(f"{KEY}: {spec!r}: pull must give a finite 3-tuple [m/s^2] and "
                          f"error a finite number [m] (got {pull!r:.60}, {err!r:.30})")
    z = (0.0, 0.0, 0.0)
    for name, args in (("pull", (gains, 1, x, z, z)), ("error", (gains, 1, x, lead))):
        f = getattr(law, name)
        if HAVE_NUMBA and not hasattr(f, "py_func"):  # plain code: compiled into the loop
            try:
                njit(cache=False)(f)(*args)
            except Exception as exc:  # Numba refuses in many ways: one line
                raise PluginError(f"{KEY}: {spec!r}: {name} cannot be compiled by Numba "
                                  f"({type(exc).__name__})") from None


def formation_law(spec: str, table: Mapping[str, Any], formation: FormationParams,
                  followers: int) -> tuple[Any, Any]:
    """(law, gains) of the user formation law ``spec`` with its ``[formation_params]``."""
    law, gains = configured(spec, KEY, table, "formation_params", ("gains", "pull", "error"),
                            "FormationLaw", formation, followers)
    _try(law, gains, spec)
    return law, gains
