"""An agent's ticks in one compiled loop (``dds.agent_loop = "compiled"``).

After each sleep the first code to run is slow on a virtual machine: a call into compiled
code that takes 0.6 us back to back takes 25-40 us right after a 10 ms sleep, and a tick of
Python glue between the compiled laws costs several hundred microseconds that way
(docs/performance.md). :func:`fly` runs the whole tick in compiled code, the sleep to the
next tick included: the state written with ``dds_write``, everything unread taken with
``dds_take``, checked and kept (``batch_kernels.receive_rows``), the guard, the leader's or
the follower's law (the role folders' compiled laws, the agent's own calls), thrust and
attitude, the physics steps and the record. It hands back to Python between two ticks
when Python has work: a reader status changed (the agent reads and counts it), a
checkpoint is due, a signal interrupted the sleep, the flight ended or failed.

Cyclone's and the C library's functions are called by name (``numba.types.ExternalFunction``);
:func:`bind` makes their symbols known to the JIT's linker first.
"""

from __future__ import annotations

import ctypes
import ctypes.util
from typing import Any, NamedTuple

import numpy as np

from ..comms.batch_kernels import receive_rows
from ..comms.cells import at_home
from ..comms.cvehicle import owner_digest
from ..control.failsafe import guard_update
from ..jit import HAVE_NUMBA, entry, njit
from ..sim.inner_loop import attitude_errors, inner_steps, l1_terms, set_acceleration
from ..sim.neighbours import repulsion_per_receiver
from ..sim.outer_loop import follower_commands, leader_command
from ..sim.tick_loop import crashed
from .neighbourhood import fresh

# what fly returns, with the next tick's index: Python's part, then the loop goes on
(ENDED, SIGNAL, EVENTS, HANDBACK, DIVERGED, CRASHED, WRITE_FAILED, TAKE_FAILED, MOVE, MOVED,
 RETIRE, FRESH) = range(12)
MOVING, MOVE_DONE = 1, 2  # Io.moving: a thread moves the writer and the reader; it is done
OWNERS = 256  # writers whose owner the loop keeps (more: computed again at each sample)
ENDPOINT_PARTICIPANT_KEY = 16  # offset of participant_key in dds_builtintopic_endpoint_t
DDS_RETCODE_TIMEOUT = 10  # dds_write returns its negation when readers lag too long
CLOCK_REALTIME, CLOCK_MONOTONIC, TIMER_ABSTIME = 0, 1, 1
NOTICE_STATES = 65  # instance states (cvehicle.INSTANCE_STATES: 16, 32, 64) index their count
# the tally's integer slots
TICKS, LATE, BEHIND, SENT, TIMEOUTS, SEQ, ROW, MODE, REPEATS, RET = range(10)
# its float slots
PE_MAX, SIGMA_MAX, SIGMA_RATE_MAX, LEADER_AGE, TICK_WALL = range(5)


def bind() -> None:
    """Make libddsc's and the C library's symbols known to Numba's linker (once per process,
    before :func:`fly` is compiled or loaded from the cache)."""
    import llvmlite.binding as llvm
    from cyclonedds.internal import load_cyclonedds

    llvm.load_library_permanently(load_cyclonedds()._name)
    llvm.load_library_permanently(ctypes.util.find_library("c") or "libc.so.6")


if HAVE_NUMBA:
    from numba import types

    bind()
    _i32, _i64, _u32 = types.int32, types.int64, types.uint32
    dds_write: Any = types.ExternalFunction("dds_write", _i32(_i32, _i64))
    dds_take: Any = types.ExternalFunction("dds_take", _i32(_i32, _i64, _i64, _i64, _u32))
    dds_read_status: Any = types.ExternalFunction("dds_read_status", _i32(_i32, _i64, _u32))
    clock_gettime: Any = types.ExternalFunction("clock_gettime", _i32(_i32, _i64))
    clock_nanosleep: Any = types.ExternalFunction("clock_nanosleep", _i32(_i32, _i32, _i64, _i64))
    dds_get_matched_publication_data: Any = types.ExternalFunction(
        "dds_get_matched_publication_data", _i64(_i32, types.uint64))
    dds_builtintopic_free_endpoint: Any = types.ExternalFunction(
        "dds_builtintopic_free_endpoint", types.void(_i64))
    memcpy: Any = types.ExternalFunction("memcpy", _i64(_i64, _i64, _i64))


class Plan(NamedTuple):
    """What :func:`fly` keeps fixed over a flight (times on the swarm's UNIX clock)."""

    origin: float  # [s] when tick 0 was due
    tick: float  # [s] the period
    n_ticks: int  # the flight's ticks (the last one's index + 1)
    first_ref: int  # the tick of ``refs`` row 0
    sub: int  # physics steps per tick
    rec_every: int  # ticks per record row
    timeout: float  # [s] failsafe.timeout: a tick this late counts as behind
    ground: float  # [m] the ground plane (-inf: none)
    vid: int  # this vehicle
    writer: int  # the state writer's handle
    reader: int  # the state reader's handle (-1: none, the leader)
    status_mask: int  # the reader statuses the agent counts
    keep_from: float  # [s] a leader's sample stamped before this is no age (the start)
    sensors: bool  # the controllers fly on the estimate
    battery: bool  # the record has the battery's sample
    cells: bool  # a follower in neighbourhoods by cell (comms.cells)
    cell_size: float  # [m] their side
    old_reader: int  # after a move, the last home's reader, read for GRACE (-1: none)
    old_writer: int  # after a move, the last home's writer, written to for GRACE (-1: none)
    old_until: float  # [s] on the monotonic clock: when it goes
    repeats_until: float  # [s] on the monotonic clock: until when repeats are dropped
    read_delay: float  # [s] after its tick a follower reads (0: right after its write)


class Io(NamedTuple):
    """The C buffers: the row written, the take's rows, infos and their pointer array."""

    row: Any  # (1,) VEHICLE_C_DTYPE
    rows: Any  # (capacity,) VEHICLE_C_DTYPE, the reader's
    infos: Any  # (capacity,) SAMPLE_INFO_DTYPE, the reader's
    bufs: int  # address of the reader's array of row pointers
    kept: Any  # (capacity,) VEHICLE_C_DTYPE: the valid rows of a take
    writers: Any  # (capacity,) uint64: their publication handles
    scratch: Any  # (4,) int64: a timespec, the status mask read
    home: Any  # (axes,) int64: the home cell (cells)
    owners: Any  # (OWNERS, 2) uint64: publication handle, its owner (cells)
    owner_count: Any  # (1,) int64: the rows of ``owners`` in use
    key: Any  # (16,) uint8: a participant's GUID
    newest: Any  # (vehicles,) int64: the newest seq given of each since a move (cells)
    twin_seq: Any  # (vehicles,) int64: the seq of each one's last sample given (cells)
    twin_writer: Any  # (vehicles,) uint64: the publication handle it came with
    moving: Any  # (1,) int64: 0, MOVING or MOVE_DONE (a thread of the agent writes it)


# long: every group of arrays the loop takes, from the agent's objects
def arguments(pl: Plan, io: Io, validator: Any, links: Any, known: Any, known_stamp: Any,
              cmd: tuple, inner: Any, rec: dict, counters: tuple, seen: tuple) -> tuple:
    """:func:`fly`'s arguments after ``k`` and before ``handback_at`` (the agent's and the
    launcher's warm-up's, so both have the same types): ``validator`` a SampleValidator,
    ``links`` a LinkTable, ``cmd`` = (OuterParams, the user law's gains, the guard's arrays,
    the leader's references (n, 9), the command (1, 3), the yaw (1,)), ``inner`` the
    InnerLoop, ``rec`` the Recorder's arrays, ``counters`` = (tally, floats, profile) and
    ``seen`` = (the validator's codes counted, the notices' instance states counted)."""
    recv = (validator._kernel_state(0.0)[1:], links.kernel_state(), known, known_stamp,
            *seen)
    battery = rec.get("battery", np.zeros((1, 5)))
    records = (rec["times"], rec["states"], rec["modes"], rec["reference"],
               rec["prediction_error"], rec["attitude_error"], rec["lyapunov"],
               rec["leader_age"], rec["wall"], rec["leader_id"], battery)
    return (pl, io, recv, cmd, inner.params, inner.buffers, inner.rate_user, records, counters)


def python_only(s: Any) -> str | None:
    """Why an agent of scenario ``s`` flies tick by tick in Python, or None: :func:`fly`
    flies it (the features below have Python in their tick)."""
    from ..sim.plugins import BUILTIN, loops_for

    reasons = {'dds.agent_loop = "python"': s.dds.agent_loop == "python",
               "Numba is not installed": not HAVE_NUMBA,
               "backup leaders (failover.backups)": bool(s.failover.backups),
               "faults.delay": s.faults.delay > 0.0 or s.faults.jitter > 0.0,
               "the ROS 2 bridge": s.ros2.enabled, "a user law": loops_for(s) is not BUILTIN,
               "the separation filter (formation.safety)": s.formation.safety != "none"}
    return next((why for why, yes in reasons.items() if yes), None)


def twin_table(vehicles: int) -> tuple[Any, Any]:
    """``Io``'s twin_seq and twin_writer: no sample given yet."""
    return np.full(vehicles, -1, np.int64), np.zeros(vehicles, np.uint64)


def warm(s: Any) -> None:
    """Compile (or load) :func:`fly` for the agents of ``s``: the argument types are those of
    an agent's own (made here from the same objects)."""
    from pathlib import Path

    from ..comms.batch_kernels import CHECKS
    from ..comms.cvehicle import SAMPLE_INFO_DTYPE, VEHICLE_C_DTYPE
    from ..comms.links import LinkTable
    from ..comms.validate import SampleValidator
    from ..sim.inner_loop import InnerLoop
    from ..sim.outer_loop import FollowerGuard, outer_params, user_formation_law
    from .recorder import Recorder

    if python_only(s) is not None:
        return
    inner = InnerLoop(s, np.zeros((1, 12)), first_id=1)
    prm = outer_params(s)
    g = FollowerGuard(prm, 1)
    cmd = (prm, user_formation_law(s)[1], (g.lost, g.hold_pos, g._modes, g._spent),
           np.zeros((1, 9)), np.zeros((1, 3)), inner.yaw)
    pl = Plan(0.0, 0.01, 1, 0, 1, 1, 0.5, 0.0, 1, 0, -1, 0, 0.0, False, False, False, 1.0, -1,
              -1, 0.0, 0.0, 0.0)
    rows = np.zeros(1, VEHICLE_C_DTYPE)
    io = Io(rows, rows.copy(), np.zeros(1, SAMPLE_INFO_DTYPE), 0, rows.copy(),
            np.zeros(1, np.uint64), np.zeros(4, np.int64), np.zeros(2, np.int64),
            *owner_table(), np.zeros(s.vehicles, np.int64), *twin_table(s.vehicles),
            np.zeros(1, np.int64))
    counters, seen = new_counters(len(CHECKS))
    args = arguments(pl, io, SampleValidator(s.vehicles, own_id=1), LinkTable(s.vehicles, 0.02),
                     np.zeros((s.vehicles, 9)), np.zeros(s.vehicles), cmd, inner,
                     Recorder(s, inner, 1, Path("."), "warm").rec, counters, seen)
    entry(fly, 0, *args, 0.0)


def owner_table() -> tuple[Any, Any, Any]:
    """``Io``'s owners, owner_count and key: the writers' owners the loop has computed."""
    return np.zeros((OWNERS, 2), np.uint64), np.zeros(1, np.int64), np.zeros(16, np.uint8)


def new_counters(checks: int) -> tuple[tuple, tuple]:
    """((tally, floats, profile), (codes, notices)): the loop's counters, its maxima and its
    parts' wall times; how often each of ``checks`` codes and each instance state came."""
    counters = np.zeros(RET + 1, np.int64), np.zeros(TICK_WALL + 1), np.zeros(5)
    return counters, (np.zeros(checks + 1, np.int64), np.zeros(NOTICE_STATES, np.int64))


@njit(cache=True)
def clock_now(scratch, clock):
    clock_gettime(clock, scratch.ctypes.data)
    return scratch[0] + scratch[1] * 1e-9


@njit(cache=True)
def _sleep_until(scratch, wall):
    """Sleep until the UNIX time ``wall``; False when a signal interrupted it."""
    whole = np.floor(wall)
    scratch[0], scratch[1] = int(whole), int((wall - whole) * 1e9)
    return clock_nanosleep(CLOCK_REALTIME, TIMER_ABSTIME, scratch.ctypes.data, 0) == 0


@njit(cache=True)
def _publish(pl, io, known, a_des, due, leading, tally):
    """The state row of this tick written; False when dds_write failed (not a timeout)."""
    r = io.row[0]
    r.seq, r.stamp = tally[SEQ] + 1, due
    r.role, r.mode = 0 if leading else 1, tally[MODE]
    for a in range(6):
        r.values[a], r.values[9 + a] = known[0, a], known[0, 6 + a]
    for a in range(3):
        r.values[6 + a] = a_des[0, a]
    ret = dds_write(pl.writer, io.row.ctypes.data)
    if ret >= 0 and pl.old_writer >= 0:  # after a move: also where readers still look
        ret = dds_write(pl.old_writer, io.row.ctypes.data)
    if ret == -DDS_RETCODE_TIMEOUT:  # readers lag past max_blocking_time: fly on
        tally[TIMEOUTS] += 1
        return True
    if ret < 0:
        tally[RET] = ret
        return False
    tally[SEQ] += 1  # sequence numbers count samples DDS accepted: a gap is a loss
    tally[SENT] += 1
    return True


@njit(cache=True)
def _valid(io, n, notices):
    """The valid rows of a take moved to ``io.kept``, ``io.writers``; notices counted."""
    m = 0
    for i in range(n):
        info = io.infos[i]
        if info.valid_data:
            io.kept[m] = io.rows[i]
            io.writers[m] = info.publication_handle
            m += 1
        else:  # dispose/unregister notices carry no state
            notices[min(info.instance_state, notices.size - 1)] += 1
    return m


@njit(cache=True)
def _owner(pl, io, handle):
    """The owner of the writer ``handle`` for the validator: the digest of its participant's
    GUID (``VehicleEndpoint.owner``'s, from ``dds_get_matched_publication_data``)."""
    n = io.owner_count[0]
    for i in range(n):
        if io.owners[i, 0] == handle:
            return io.owners[i, 1]
    ep = dds_get_matched_publication_data(pl.reader, handle)
    if ep != 0:
        memcpy(io.key.ctypes.data, ep + ENDPOINT_PARTICIPANT_KEY, 16)
        dds_builtintopic_free_endpoint(ep)
        owner = owner_digest(io.key)
    else:  # no longer matched: the handle's own bytes, big-endian
        for b in range(8):
            io.key[b] = (handle >> np.uint64(8 * (7 - b))) & np.uint64(0xFF)
        owner = owner_digest(io.key[:8])
    if n < OWNERS:
        io.owners[n, 0], io.owners[n, 1] = handle, owner
        io.owner_count[0] = n + 1
    return owner


@njit(cache=True)
def _receive(pl, io, clock, recv, tally):
    """Everything unread (after a move, the last home's reader's first), checked and kept
    into ``recv`` (:func:`fly`'s); False when dds_take failed. ``clock``: (now, the
    monotonic clock)."""
    if pl.old_reader >= 0 and not _take(pl, io, pl.old_reader, clock, recv, tally):
        return False
    return _take(pl, io, pl.reader, clock, recv, tally)


@njit(cache=True)
def _twins(io, m, tally):
    """The kept rows of a take without a sample already given through another writer: a
    vehicle that moved writes each sample through its last home's writer too, for GRACE
    (readers that have not yet discovered its new writer go on hearing it). A repeat
    through the same writer stays (the validator counts it as a sequence going back)."""
    j = 0
    for i in range(m):
        vid, seq, w = io.kept[i].vehicle_id, np.int64(io.kept[i].seq), io.writers[i]
        if 0 <= vid < io.twin_seq.shape[0]:
            if seq == io.twin_seq[vid] and w != io.twin_writer[vid]:
                continue
            io.twin_seq[vid], io.twin_writer[vid] = seq, w
        io.kept[j], io.writers[j] = io.kept[i], io.writers[i]
        j += 1
    tally[REPEATS] += m - j
    return j


@njit(cache=True)
def _fresh(io, m, tally):
    """The kept rows of a take without the repeats of a move (``neighbourhood.fresh``)."""
    keep = fresh(io.kept.vehicle_id[:m].astype(np.int64), io.kept.seq[:m].astype(np.int64),
                 io.newest)
    j = 0
    for i in range(m):
        if keep[i]:
            io.kept[j], io.writers[j] = io.kept[i], io.writers[i]
            j += 1
    tally[REPEATS] += m - j
    return j


# long: the validator's and the link table's arrays, as receive_rows takes them one by one
@njit(cache=True)
def _take(pl, io, reader, clock, recv, tally):
    """Everything ``reader`` holds, checked and kept; False when dds_take failed."""
    cap = io.rows.shape[0]
    now, mono = clock
    v, links, known, known_stamp, rejected, notices = recv
    while True:
        n = dds_take(reader, io.bufs, io.infos.ctypes.data, cap, cap)
        if n < 0:
            tally[RET] = n
            return False
        m = _valid(io, n, notices)
        if pl.cells:  # a vehicle's writers (one per cell) are one owner
            m = _twins(io, m, tally)
            for i in range(m):
                io.writers[i] = _owner(pl, io, io.writers[i])
        if mono <= pl.repeats_until:
            m = _fresh(io, m, tally)
        codes = receive_rows(io.kept[:m], io.writers[:m], now, v[0], v[1], v[2], v[3], v[4],
                             v[5], v[6], v[7], v[8], v[9], v[10], v[11], pl.keep_from,
                             links[0], links[1], links[2], links[3], links[4], links[5],
                             links[6], links[7], known, known_stamp)
        for c in codes:
            rejected[c] += 1
        if n < cap:
            return True


@njit(cache=True)
def _follower_command(pl, p, user, known, view, guard, a_des):
    """The guard's mode and the formation law's (or the failsafe's) acceleration, from what
    ``view`` says of the peers and the leader (``_view``)."""
    peers, leader, age = view
    lost, hold, modes, spent = guard
    pos = known[:, 0:3].copy()
    guard_update(p.failsafe, pos, age, lost, hold, modes, spent)
    rep = np.empty((1, 3))
    fg = p.formation
    repulsion_per_receiver(pos, peers, fg.spacing, fg.repulsion_gain, fg.kdim, rep)
    state = np.empty((2, 12))  # the laws index followers from row 1
    state[1] = known[0]
    out = np.empty((2, 3))
    follower_commands(p, user, state, pl.vid, leader, rep, (lost, hold), out)
    a_des[0] = out[1]
    return modes[1]


@njit(cache=True)
def _view(pl, known, known_stamp, due):
    """What the follower knows of the leader, (1, 3) each, its age (1,), and of its peers
    (1, P, 3), itself NaN."""
    peers = np.empty((1, known.shape[0] - 1, 3))
    peers[0] = known[1:, 0:3]
    if pl.vid:
        peers[0, pl.vid - 1] = np.nan
    if pl.cells:  # not heard for a while: out of range (or gone), not kept away from
        for j in range(peers.shape[1]):
            if due - known_stamp[j + 1] > pl.timeout:
                peers[0, j] = np.nan
    leader = (known[0:1, 0:3].copy(), known[0:1, 3:6].copy(), known[0:1, 6:9].copy())
    age = np.array([due - known_stamp[0]])
    return peers, leader, age


# long: the record's columns, one by one
@njit(cache=True)
def _record(pl, ip, ib, k, before, rec, tally, floats, refs):
    """Row ``tally[ROW]`` of the records: the state before the tick's steps and its terms."""
    times, states, modes, reference, pe, att, lyap, age, wall, leader_id, battery = rec
    i = tally[ROW]
    if i >= times.shape[0]:
        return
    times[i] = k * pl.tick
    states[i] = before[0]
    modes[i] = tally[MODE]
    wall[i] = floats[TICK_WALL]
    age[i] = floats[LEADER_AGE]
    leader_id[i] = pl.vid if pl.reader < 0 else 0
    if pl.reader < 0:
        reference[i] = refs[k - pl.first_ref, 0:3]
    a, e, v = np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1))
    attitude_errors(before, ib.euler_des, 0, a)
    l1_terms(ip, ib.first_x_tilde, ib.first_theta, ib.first_sigma_hat, ib.first_sigma, 0, e, v)
    att[i], pe[i], lyap[i] = a[0, 0], e[0, 0], v[0, 0]
    if pl.battery:
        battery[i] = ib.battery[0, 2:7]  # dynamics.battery.SAMPLE
    tally[ROW] += 1


@njit(cache=True)
def _command(pl, cmd, known, view, k, a_des, tally):
    """This tick's desired acceleration into ``a_des``: the leader's tracking of its
    reference, or the follower's law."""
    p, user, guard, refs = cmd[0], cmd[1], cmd[2], cmd[3]
    if pl.reader < 0:
        leader_command(p, user, known[0].copy(), refs[k - pl.first_ref].copy(), a_des[0])
    else:
        tally[MODE] = _follower_command(pl, p, user, known, view, guard, a_des)


@njit(cache=True)
def _cells(pl, io, ib, mono):
    """What a follower's move to another cell needs of Python after a tick (HANDBACK:
    nothing): to start it, to take the new endpoints, to delete the last home's reader, to
    forget the move's newest samples."""
    if io.moving[0] == MOVE_DONE:
        return MOVED
    if io.moving[0] == MOVING:
        return HANDBACK
    if not at_home((ib.est if pl.sensors else ib.state)[0, 0:3], io.home, pl.cell_size):
        return MOVE
    if pl.old_reader >= 0 and mono > pl.old_until:
        return RETIRE
    if 0.0 < pl.repeats_until < mono:
        return FRESH
    return HANDBACK


# long: the tick's parts in order, each a call, as Agent.run's loop has them
@njit(cache=True, nogil=True)
def fly(k, pl, io, recv, cmd, ip, ib, rate_user, rec, counters, handback_at):
    """Fly ticks ``k``.. of the plan ``pl`` until Python has work or the monotonic clock
    passes ``handback_at``; returns (what, the tick Python goes on from or that failed)."""
    scratch, a_des = io.scratch, cmd[4]
    known, known_stamp = recv[2], recv[3]
    tally, floats, prof = counters
    events = False
    while k < pl.n_ticks:
        due = pl.origin + k * pl.tick
        if clock_now(scratch, CLOCK_REALTIME) < due and not _sleep_until(scratch, due):
            return SIGNAL, k
        now = clock_now(scratch, CLOCK_REALTIME)
        c0 = clock_now(scratch, CLOCK_MONOTONIC)
        tally[TICKS] += 1
        if now > due + pl.tick:
            tally[LATE] += 1
            tally[BEHIND] += now > due + pl.timeout
        floats[TICK_WALL] = now
        if not _publish(pl, io, ib.est if pl.sensors else ib.state, a_des, due,
                        pl.reader < 0, tally):
            return WRITE_FAILED, k
        c1 = clock_now(scratch, CLOCK_MONOTONIC)
        if pl.reader >= 0 and pl.read_delay > 0.0:  # snapshot: the wait is not a tick's work
            _sleep_until(scratch, due + pl.read_delay)  # a signal: read now, stop next tick
            now, w = clock_now(scratch, CLOCK_REALTIME), clock_now(scratch, CLOCK_MONOTONIC)
            c0, c1 = c0 + w - c1, w
        if pl.reader >= 0:
            scratch[2] = 0
            if dds_read_status(pl.reader, scratch[2:].ctypes.data, pl.status_mask) == 0:
                events = events or scratch[2] != 0
            if not _receive(pl, io, (now, c1), recv, tally):
                return TAKE_FAILED, k
        view = _view(pl, known, known_stamp, due)
        if pl.reader >= 0:
            floats[LEADER_AGE] = view[2][0]
        c2 = clock_now(scratch, CLOCK_MONOTONIC)
        seen = (ib.est if pl.sensors else ib.state).copy()
        _command(pl, cmd, seen, view, k, a_des, tally)
        set_acceleration(ip, seen, a_des, cmd[5], ib.thrust, ib.euler_des)
        c3 = clock_now(scratch, CLOCK_MONOTONIC)
        before = ib.state.copy()
        pe, smax, srate = inner_steps(ip, ib, rate_user, pl.sub, True)
        c4 = clock_now(scratch, CLOCK_MONOTONIC)
        floats[PE_MAX] = max(floats[PE_MAX], pe)
        floats[SIGMA_MAX] = max(floats[SIGMA_MAX], smax)
        floats[SIGMA_RATE_MAX] = max(floats[SIGMA_RATE_MAX], srate)
        if k % pl.rec_every == 0:
            _record(pl, ip, ib, k, before, rec, tally, floats, cmd[3])
        if not np.isfinite(ib.state.sum()):
            return DIVERGED, k
        modes = np.full(1, tally[MODE], np.int8)
        if ib.state[0, 2] < pl.ground and crashed(ib.state, modes, pl.ground):
            return CRASHED, k
        c5 = clock_now(scratch, CLOCK_MONOTONIC)
        for i, c in enumerate((c1 - c0, c2 - c1, c3 - c2, c4 - c3, c5 - c4)):
            prof[i] += c
        k += 1
        what = _cells(pl, io, ib, c5) if pl.cells else HANDBACK
        if what != HANDBACK:
            return what, k
        if io.moving[0]:  # a move's thread holds the interpreter at times: no hand-back
            continue
        if events:
            return EVENTS, k
        if c5 > handback_at:
            return HANDBACK, k
    return ENDED, k
