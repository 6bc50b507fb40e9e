"""Compiled loops over one take of vehicle states (the agents' receive path).

A follower hears every other vehicle at every tick: a dozen NumPy calls on
fifteen rows cost more than the rows themselves (and several times more right
after the process wakes for its tick). These loops do the
checks of :class:`~skyflock.comms.validate.SampleValidator`, the bookkeeping
of :class:`~skyflock.comms.links.LinkTable` and the agent's latest-state table
row by row in arrival order, compiled with Numba (plain Python without it); the tests check them
against the sample-by-sample code they replace.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import njit
from .ages import _bin

# validate_rows codes: 0 accepted, else 1 + index in this order (SampleValidator's precedence:
# the per-sample tests of _reason, its sequence test, then the writer's ownership)
CHECKS = ("non_finite", "unknown_vehicle", "impostor", "bad_role_or_mode", "false_leader",
          "position_out_of_bounds", "speed_out_of_bounds", "stamp_in_future",
          "sequence_backwards", "impostor")
NO_WRITER = 0  # publication handles are never 0


# long: a compiled kernel takes its arrays one by one (an array read out of a tuple in a loop
# is reference-counted at every use: ten times slower, measured)
@njit(cache=True)
def _stateless(i, stamp, values, vid, role, mode, now, vehicles, own_id, leader, pos_bound,
               speed_bound, future_tolerance, modes):
    finite = math.isfinite(stamp[i])
    for k in range(values.shape[1]):
        finite = finite and math.isfinite(values[i, k])
    v = vid[i]
    if not finite:
        return 1
    if v < 0 or v >= vehicles:
        return 2
    if v == own_id:
        return 3
    if (role[i] != 0 and role[i] != 1) or mode[i] < 0 or mode[i] >= modes:
        return 4
    if role[i] == 0 and not leader[v]:
        return 5
    if (abs(values[i, 0]) > pos_bound or abs(values[i, 1]) > pos_bound
            or abs(values[i, 2]) > pos_bound):
        return 6
    if math.sqrt(values[i, 3] * values[i, 3] + values[i, 4] * values[i, 4]
                 + values[i, 5] * values[i, 5]) > speed_bound:
        return 7
    if stamp[i] > now + future_tolerance:
        return 8
    return 0


# long: a compiled kernel takes its arrays one by one (an array read out of a tuple in a loop
# is reference-counted at every use: ten times slower, measured)
@njit(cache=True)
def validate_rows(stamp, values, vid, seq, role, mode, writer, now, vehicles, own_id, leader,
                  pos_bound, speed_bound, future_tolerance, modes, rebind_after, last_seq,
                  owner, heard, pinned, out):
    """``SampleValidator.check`` of each row in arrival order, on the validator's arrays:
    ``last_seq`` (-1: none), ``owner``/``heard`` (writer, when; ``NO_WRITER``: none),
    ``pinned`` (``NO_WRITER``: not pinned). ``writer[i] == NO_WRITER``: not known."""
    for i in range(stamp.shape[0]):
        code = _stateless(i, stamp, values, vid, role, mode, now, vehicles, own_id, leader,
                          pos_bound, speed_bound, future_tolerance, modes)
        if code == 0:
            v = vid[i]
            held = owner[v] != NO_WRITER
            if (last_seq[v] >= 0 and seq[i] <= last_seq[v]
                    and (not held or now - heard[v] <= rebind_after)):
                code = 9
            elif writer[i] != NO_WRITER:
                if pinned[v] != NO_WRITER:
                    if pinned[v] != writer[i]:
                        code = 10
                elif held and owner[v] != writer[i]:
                    if now - heard[v] <= rebind_after:
                        code = 10
                    else:
                        last_seq[v] = -1  # a new writer starts its own sequence
            if code == 0:
                last_seq[v] = seq[i]
                if writer[i] != NO_WRITER:
                    owner[v] = writer[i]
                    heard[v] = now
        out[i] = code


# long: a compiled kernel takes its arrays one by one (an array read out of a tuple in a loop
# is reference-counted at every use: ten times slower, measured)
@njit(cache=True)
def _record_one(v, seq, stamp, keep_age, now, deadline, received, lost, misses, last_seq,
                last_arrival, ages, age_max):
    last = last_seq[v]
    if last >= 0 and seq > last + 1:
        lost[v] += seq - last - 1
    if (math.isfinite(deadline) and not math.isnan(last_arrival[v])
            and now - last_arrival[v] > deadline):
        misses[v] += 1
    last_seq[v] = seq
    last_arrival[v] = now
    received[v] += 1
    if keep_age:
        age = now - stamp
        ages[v, _bin(age)] += 1
        if age > age_max[v]:
            age_max[v] = age


# long: a compiled kernel takes its arrays one by one (an array read out of a tuple in a loop
# is reference-counted at every use: ten times slower, measured)
@njit(cache=True)
def record_links(received, lost, misses, last_seq, last_arrival, ages, age_max, vid, seq, stamp,
                 keep_age, now, deadline):
    """``LinkStats.record`` of each row, in order, on the table's arrays (row = sender)."""
    for i in range(vid.shape[0]):
        _record_one(vid[i], seq[i], stamp[i], keep_age[i], now, deadline, received, lost, misses,
                    last_seq, last_arrival, ages, age_max)


# long: a compiled kernel takes its arrays one by one (an array read out of a tuple in a loop
# is reference-counted at every use: ten times slower, measured)
@njit(cache=True)
def use_rows(ok, vid, seq, stamp, values, keep_from, now, deadline, received, lost, misses,
             last_seq, last_arrival, ages, age_max, known, known_stamp):
    """The accepted rows (``ok``) of a take, in order: link statistics as ``record_links``
    keeps them (ages of samples stamped from ``keep_from`` on), and each vehicle's newest
    state (a row replaces the known one unless that is newer; first ``known.shape[1]``
    values)."""
    for i in range(vid.shape[0]):
        if not ok[i]:
            continue
        v = vid[i]
        _record_one(v, seq[i], stamp[i], stamp[i] >= keep_from, now, deadline, received, lost,
                    misses, last_seq, last_arrival, ages, age_max)
        if stamp[i] >= known_stamp[v]:
            for k in range(known.shape[1]):
                known[v, k] = values[i, k]
            known_stamp[v] = stamp[i]


# long: the validator's arrays and limits, then the link table's and the known states, one by
# one (an array read out of a tuple in a loop is reference-counted at every use)
@njit(cache=True)
def receive_rows(rows, writer, now, vehicles, own_id, leader, pos_bound, speed_bound,
                 future_tolerance, modes, rebind_after, last_seq, owner, heard, pinned,
                 keep_from, deadline, received, lost, misses, link_seq, last_arrival, ages,
                 age_max, known, known_stamp):
    """A take of C rows (``cvehicle.VEHICLE_C_DTYPE``) from the writers ``writer``, in one
    call: ``validate_rows`` on the validator's arrays, then ``use_rows`` of the accepted rows
    on the link table's and the known states. Returns validate_rows' codes (0: accepted)."""
    n = rows.shape[0]
    stamp, vid, seq = np.empty(n), np.empty(n, np.int64), np.empty(n, np.int64)
    role, mode = np.empty(n, np.int64), np.empty(n, np.int64)
    values = np.empty((n, rows[0].values.size if n else 0))
    for i in range(n):
        r = rows[i]
        stamp[i], vid[i], seq[i], role[i], mode[i] = r.stamp, r.vehicle_id, r.seq, r.role, r.mode
        for k in range(values.shape[1]):
            values[i, k] = r.values[k]
    codes = np.zeros(n, np.int64)
    validate_rows(stamp, values, vid, seq, role, mode, writer, now, vehicles, own_id, leader,
                  pos_bound, speed_bound, future_tolerance, modes, rebind_after, last_seq,
                  owner, heard, pinned, codes)
    use_rows(codes == 0, vid, seq, stamp, values, keep_from, now, deadline, received, lost,
             misses, link_seq, last_arrival, ages, age_max, known, known_stamp)
    return codes
