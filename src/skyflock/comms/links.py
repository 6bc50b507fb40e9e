"""The statistics of every link into one receiver, as arrays: :class:`LinkTable`.

An agent hears every other vehicle at every tick; keeping one
:class:`~skyflock.comms.dds.LinkStats` object per link costs a few Python calls
per sample. ``LinkTable`` keeps the same counts (received, lost from sequence
gaps, deadline misses from arrival gaps, the age histogram and maximum) in one
row per sending vehicle and updates a whole take in one compiled loop
(``batch_kernels.record_links``); its summaries are the ``LinkStats`` ones
(tested equal, sample by sample).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..jit import entry
from .ages import BINS, AgeHistogram
from .batch_kernels import record_links, use_rows
from .codec import Columns, columns

_NONE = -1  # no sequence number heard yet


class LinkTable:
    """Link statistics from ``vehicles`` senders (row = sender id) into one receiver."""

    def __init__(self, vehicles: int, deadline: float = math.inf) -> None:
        self.deadline = deadline
        self.received = np.zeros(vehicles, np.int64)
        self.lost = np.zeros(vehicles, np.int64)
        self.deadline_misses = np.zeros(vehicles, np.int64)
        self.last_seq = np.full(vehicles, _NONE, np.int64)
        self.last_arrival = np.full(vehicles, np.nan)
        self.ages = np.zeros((vehicles, BINS + 2), np.int64)
        self.age_max = np.full(vehicles, -math.inf)
        self._kernels: dict[tuple, Any] = {}  # use_rows for the types of the caller's arrays

    def record(self, vid: np.ndarray, seq: np.ndarray, stamp: np.ndarray, now: float,
               keep_age: np.ndarray) -> None:
        """Account for accepted samples (arrival order) that all arrived at ``now``."""
        record_links(self.received, self.lost, self.deadline_misses, self.last_seq,
                     self.last_arrival, self.ages, self.age_max,
                     np.ascontiguousarray(vid, np.int64), np.ascontiguousarray(seq, np.int64),
                     np.ascontiguousarray(stamp, float), np.ascontiguousarray(keep_age, np.bool_),
                     float(now), float(self.deadline))

    # long: the take, where ages count from, and the two arrays of what is known
    def record_and_keep(self, ok: np.ndarray, rows: np.ndarray, keep_from: float, now: float,
                        known: np.ndarray, known_stamp: np.ndarray,
                        cols: Columns | None = None) -> None:
        """:meth:`record` of the accepted rows (``ok``) of a ``codec.VEHICLE_DTYPE`` take,
        ages from samples stamped at ``keep_from`` or later, and each vehicle's newest state
        (stamp and the first ``known.shape[1]`` values) into ``known``, in one compiled loop
        (``cols``: the rows' ``codec.columns``, when the caller has them already)."""
        c = cols if cols is not None else columns(rows)
        self.keep(ok, c.vehicle_id, c.seq, c.stamp, c.values, keep_from, now, known,
                  known_stamp)

    # long: the columns of a decoded take, one by one, as the compiled loop it calls takes them
    def keep(self, ok: np.ndarray, vid: np.ndarray, seq: np.ndarray, stamp: np.ndarray,
             values: np.ndarray, keep_from: float, now: float, known: np.ndarray,
             known_stamp: np.ndarray) -> None:
        """:meth:`record_and_keep` of samples given as columns (contiguous arrays)."""
        c = np.ascontiguousarray
        vals = c(values, np.float64)
        args = (c(ok, np.bool_), c(vid, np.int64), c(seq, np.int64), c(stamp, np.float64),
                vals, float(keep_from), float(now), *self.kernel_state(), known, known_stamp)
        # the types the caller's arrays can vary in: one compiled entry for each
        key = (vals.ndim, known.dtype.str, known.ndim, known.flags.c_contiguous,
               known_stamp.dtype.str, known_stamp.ndim, known_stamp.flags.c_contiguous)
        kernel = self._kernels.get(key)
        if kernel is None:
            kernel = self._kernels[key] = entry(use_rows, *args)
        kernel(*args)

    def kernel_state(self) -> tuple:
        """use_rows' arguments from ``deadline`` to ``age_max``: the table's arrays."""
        return (float(self.deadline), self.received, self.lost, self.deadline_misses,
                self.last_seq, self.last_arrival, self.ages, self.age_max)

    def copy(self) -> LinkTable:
        other = LinkTable.__new__(LinkTable)
        other.__dict__ = {k: v.copy() if isinstance(v, np.ndarray) else v
                          for k, v in self.__dict__.items()}
        return other

    def histogram(self, vid: int) -> AgeHistogram:
        h = AgeHistogram()
        h.counts[:] = self.ages[vid]
        h.max = float(self.age_max[vid])
        return h

    def summary(self, vid: int) -> dict:
        """``LinkStats.summary()`` of the link from ``vid``."""
        a = self.histogram(vid)
        return {
            "received": int(self.received[vid]), "lost": int(self.lost[vid]),
            "deadline_misses": int(self.deadline_misses[vid]),
            "sample_age_p50": a.percentile(50), "sample_age_p99": a.percentile(99),
            "sample_age_max": a.max if a.count else 0.0,
        }
