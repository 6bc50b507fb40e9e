"""An emulated channel on the receive side: fixed delay plus seeded random jitter.

``tc netem`` would delay packets in the kernel, but this machine's kernel has
no ``sch_netem``; instead every accepted sample is held for ``delay +
jitter * U(0, 1)`` seconds (one draw per sample, from a generator seeded by
the scenario seed and the receiver id) before the receiver's controller may
use it. In a lockstep in-process run the clock is sim time, so the result
is the same on every run; with agents it is wall time. Jitter larger than
the publishing period reorders samples, as a real network would; receivers
keep the newest stamp, whatever the order of arrival.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class DelayChannel:
    delay: float  # [s]
    jitter: float  # [s] uniform extra delay in [0, jitter)
    seed: tuple[int, ...] = (0,)
    _heap: list = field(default_factory=list)
    _n: int = 0

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(list(self.seed))

    @property
    def active(self) -> bool:
        return self.delay > 0.0 or self.jitter > 0.0

    def push(self, now: float, item: Any) -> None:
        """Hold ``item`` (received at ``now``) until its release time."""
        extra = self.jitter * float(self._rng.random()) if self.jitter > 0.0 else 0.0
        self._n += 1  # ties release in arrival order
        heapq.heappush(self._heap, (now + self.delay + extra, self._n, item))

    def ready(self, now: float) -> list[Any]:
        """Every held item whose release time has come, in release order."""
        out = []
        while self._heap and self._heap[0][0] <= now + 1e-12:
            out.append(heapq.heappop(self._heap)[2])
        return out

    def __len__(self) -> int:
        return len(self._heap)
