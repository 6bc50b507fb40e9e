"""Contracts of the control role.

Controllers are pure steps: ``update(state, measurement, reference, dt) ->
(new_state, command)``. Their internal state is an explicit, inspectable
object; nothing is hidden in attributes that change behind the caller.
"""

from __future__ import annotations

from typing import Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
S = TypeVar("S")


class RateController(Protocol[S]):
    """Body-rate loop: rate reference (N, 3) [rad/s] -> torque (N, 3) [N m]."""

    name: str

    def initial_state(self, rates: Array) -> S:
        """Controller state for vehicles currently turning at ``rates`` (N, 3)."""
        ...

    def update(
        self, state: S, rates: Array, rate_ref: Array, dt: float, applied: Array | None = None
    ) -> tuple[S, Array]:
        """Advance by dt [s] given measured rates, reference and the torque the
        rotors really applied since the last step; return (state, torque)."""
        ...
