"""Sample ages in bounded memory: a log-binned histogram.

A long run hears hundreds of thousands of samples per link; keeping every
age would grow without bound (and be rewritten into every checkpoint).
Ages from 1 µs to 1000 s fall into 100 logarithmic bins per decade (each
bin 2.3 % wide: percentiles are within ±1.2 % of the exact value); ages of
zero or less (lockstep, clock skew) are counted apart and report as 0;
the exact maximum is kept. Histograms of several links or processes add up.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import njit

LO, HI = 1e-6, 1e3  # [s] range of the log bins
PER_DECADE = 100
BINS = round(math.log10(HI / LO) * PER_DECADE)


class AgeHistogram:
    """Counts of sample ages [s]."""

    def __init__(self) -> None:
        self.counts = np.zeros(BINS + 2, np.int64)  # [0]: <= 0, [1..BINS]: log bins, [-1]: >= HI
        self.max = -math.inf

    def add(self, age: float) -> None:
        self.counts[_bin(age)] += 1
        if age > self.max:
            self.max = age

    @property
    def count(self) -> int:
        return int(self.counts.sum())

    def merge(self, other: AgeHistogram) -> AgeHistogram:
        self.counts += other.counts
        self.max = max(self.max, other.max)
        return self

    def percentile(self, q: float) -> float:
        """The q-th percentile (0..100) as the geometric centre of its bin (0 when empty)."""
        n = self.count
        if n == 0:
            return 0.0
        k = int(np.searchsorted(np.cumsum(self.counts), max(1, math.ceil(q / 100.0 * n))))
        if k == 0:
            return 0.0
        if k == BINS + 1:
            return float(self.max)
        return min(LO * 10 ** ((k - 0.5) / PER_DECADE), float(self.max))

    def to_json(self) -> dict:
        nz = np.flatnonzero(self.counts)
        return {"bins": nz.tolist(), "counts": self.counts[nz].tolist(),
                "max": self.max if math.isfinite(self.max) else None}

    @classmethod
    def from_json(cls, d: dict) -> AgeHistogram:
        h = cls()
        h.counts[np.asarray(d["bins"], int)] = d["counts"]
        h.max = d["max"] if d.get("max") is not None else -math.inf
        return h


@njit(cache=True)
def _bin(age):
    """The bin of an age [s] (compiled: the agents' link statistics call it in their loop)."""
    if not age > 0.0:
        return 0
    if age < LO:
        return 1
    if age >= HI:
        return BINS + 1
    return 1 + min(BINS - 1, int(math.log10(age / LO) * PER_DECADE))
