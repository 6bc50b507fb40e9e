"""The Python side of an agent's compiled loop (:mod:`.flight`).

:class:`LoopDriver` makes :func:`.flight.fly`'s arguments from the agent's own objects (the
same arrays the Python tick uses: the validator's, the link table's, the guard's, the
inner loop's buffers, the records), calls the loop, and does what each hand-back asks:
the counts into the agent, the readers' statuses, a checkpoint, a stop, a move to another
cell (made by a thread while the loop flies on).
"""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING, Any

import numpy as np
from cyclonedds.core import DDSException

from .. import signals
from ..comms.batch_kernels import CHECKS
from ..comms.cvehicle import (
    INSTANCE_STATES,
    READER_MASK,
    SAMPLE_INFO_DTYPE,
    VEHICLE_C_DTYPE,
    CVehicleReader,
)
from ..control.modes import Mode
from ..dynamics import POS
from ..jit import compiling_once, entry
from . import flight

if TYPE_CHECKING:
    from .agent import Agent

HANDBACK = 0.25  # [s] the loop hands back this often (a signal mid-tick is seen then)


def stopped(t: float) -> str:
    """The status of a flight a signal (or the launcher) stopped at ``t``."""
    stop = signals.requested()
    return f"interrupted by {stop.name} at t={t:.2f} s" if stop else f"stopped at t={t:.2f} s"


class LoopDriver:
    """Agent ``agent``'s flight in :func:`.flight.fly`, for ``plan`` = (origin, tick, physics
    steps per tick, first tick, ticks, ticks per record row)."""

    def __init__(self, agent: Agent, plan: tuple) -> None:
        self.agent, self.plan = agent, plan
        _, tick, _, k0, n_ticks, _ = plan
        a = agent
        refs = (np.array([np.concatenate(a.traj.sample(k * tick)) for k in range(k0, n_ticks)])
                if a.is_leader else np.zeros((1, 9)))
        self.owners = flight.owner_table()
        self.kept: tuple[np.ndarray, np.ndarray] | None = None  # a take's valid rows
        self.mover: threading.Thread | None = None  # a move to another cell under way
        self.retiring: CVehicleReader | None = None  # a reader a move replaced within GRACE
        self.left: Any = None  # the writer of the cell a move left
        self.leaving: Any = None  # that writer, still written to until GRACE is over
        self.twins = flight.twin_table(a.s.vehicles)
        self.counters, self.seen = flight.new_counters(len(CHECKS))
        self.a_flown = a.a_des.copy()  # the loop's command, in place
        self._load()
        g = a.guard
        user = a.user_position if a.is_leader else a.user_formation
        cmd = (a.prm, user, (g.lost, g.hold_pos, g._modes, g._spent), refs, self.a_flown,
               a.inner.yaw)
        self.args = flight.arguments(self._plan(), self._io(), a.validator, a.links, a.known,
                                     a.known_stamp, cmd, a.inner, a.recorder.rec,
                                     self.counters, self.seen)
        with compiling_once():  # one agent compiles, the others load it from the cache
            self._fly = entry(flight.fly, k0, *self.args, 0.0)

    # long: what each hand-back asks of Python, in one place
    def fly(self) -> str:
        """The flight; its status (as the agent's Python tick says it)."""
        a, (origin, tick, sub, k, _, rec_every) = self.agent, self.plan
        status = "completed"
        while True:
            handback = min(a.next_checkpoint(), time.monotonic() + HANDBACK)
            what, k = self._fly(k, *self.args, handback)
            back = time.perf_counter()
            self._tallied()
            if what == flight.EVENTS:
                a.drain_events()
            if a.stop:
                status = stopped(k * tick)
            elif what == flight.DIVERGED:
                status = f"diverged at t={k * tick:.2f} s"
            elif what == flight.CRASHED:
                status = a.collision(k * tick)
            elif what in (flight.WRITE_FAILED, flight.TAKE_FAILED):
                raise DDSException(int(self.counters[0][flight.RET]), "dds_write or dds_take")
            elif what == flight.MOVE and not self._start_move():  # nowhere to go: one tick
                status, k = a.python_ticks(origin, tick, sub, k, k + 1, rec_every)
                self._refresh()
            elif what in (flight.MOVED, flight.RETIRE, flight.FRESH):
                self._after_move(what)
            if what in (flight.ENDED, flight.DIVERGED, flight.CRASHED) or status != "completed":
                break
            c = time.perf_counter()
            a.profile.total[6] += c - back
            a.checkpoint()
            a.profile.total[5] += time.perf_counter() - c
        if self.mover is not None:  # a move under way ends before the endpoint closes
            self.mover.join()
        return status

    def _start_move(self) -> bool:
        """The writer and the reader go to the cells the vehicle is in now, made by a thread
        while the loop flies on (creating DDS entities takes milliseconds, tens of them when
        the swarm's processes are busy); False if it cannot tell where that is (its
        position is not finite)."""
        a, io = self.agent, self.args[1]
        cells = a.cells
        assert cells is not None
        position = a.inner.seen(a.state)[0, POS].copy()
        new = cells.home_at(position)
        if new == cells.home:
            return False
        io.home[:] = new
        io.moving[0] = flight.MOVING

        def move() -> None:
            assert cells is not None
            # the loop writes with the writer it leaves and may take from the oldest reader
            # until it has the new ones: those go once it has
            self.left = cells.follow(a.ep, position, unregister=False)
            self.retiring = cells.move_reader(a.ep)
            io.moving[0] = flight.MOVE_DONE

        self.mover = threading.Thread(target=move, name="cell move", daemon=True)
        self.mover.start()
        return True

    def _after_move(self, what: int) -> None:
        """A move's thread is done, the last home's reader and writer go, or its repeats are
        over."""
        a = self.agent
        cells = a.cells
        assert cells is not None
        if what == flight.RETIRE:
            cells.retire(a.ep)
            self._leave()
        elif what == flight.FRESH:
            cells.newest[:] = -1
        elif what == flight.MOVED:
            assert self.mover is not None
            self.mover.join()
            self.mover = None
            self._leave()  # moved again within GRACE: the oldest writer goes
            self.leaving = self.left if self.left is not a.ep.writer else None  # back: kept
            self.left = None
        self._refresh()
        if what == flight.MOVED and self.retiring is not None:
            a.ep.retire(self.retiring)  # moved again within GRACE: the oldest reader goes
            self.retiring = None

    def _leave(self) -> None:
        """The last home's writer is written to no more: the vehicle's instance is
        unregistered from it (its readers stop waiting for this vehicle there), unless the
        vehicle is back in that cell."""
        a = self.agent
        if self.leaving is not None and self.leaving is not a.ep.writer:
            self.leaving.unregister(a.vid)
        self.leaving = None

    def _plan(self) -> flight.Plan:
        a = self.agent
        ep, s, cells = a.ep, a.s, a.cells
        origin, tick, sub, k0, n_ticks, rec_every = self.plan
        reader = ep.reader
        old, old_until, until = cells.windows() if cells is not None else (-1, 0.0, 0.0)
        return flight.Plan(
            float(origin), float(tick), int(n_ticks), int(k0), int(sub), int(rec_every),
            float(s.failsafe.timeout), float(a.ground), int(a.vid), int(ep.writer.handle),
            int(reader.handle) if reader is not None else -1, READER_MASK,
            float(a.start_at), bool(a.inner.params.sensors.on),
            "battery" in a.recorder.rec, cells is not None and cells.home is not None,
            float(cells.size) if cells is not None else 1.0, old,
            int(self.leaving.handle) if self.leaving is not None else -1, float(old_until),
            float(until) if until > time.monotonic() else 0.0, float(a.read_delay))

    def _io(self) -> flight.Io:
        a = self.agent
        reader, cells = a.ep.reader, a.cells
        rows = reader.rows if reader is not None else np.zeros(1, VEHICLE_C_DTYPE)
        infos = reader.infos if reader is not None else np.zeros(1, SAMPLE_INFO_DTYPE)
        home = np.array(cells.home if cells is not None and cells.home is not None else (0,),
                        np.int64)
        newest = cells.newest if cells is not None else np.zeros(a.s.vehicles, np.int64)
        if self.kept is None or len(self.kept[0]) != len(rows):  # made once: readers' size
            self.kept = np.zeros_like(rows), np.zeros(len(rows), np.uint64)
        return flight.Io(a.out_row, rows, infos, reader.buffers if reader is not None else 0,
                         *self.kept, np.zeros(4, np.int64), home, *self.owners, newest,
                         *self.twins, np.zeros(1, np.int64))

    def _refresh(self) -> None:
        """The loop's arguments after Python's work: the writer, the readers and the home
        now, and the agent's counts."""
        self._load()
        self.args = (self._plan(), self._io(), *self.args[2:])

    def _load(self) -> None:
        """The agent's counts into the loop's (before it flies on from Python's ticks)."""
        a = self.agent
        tally, floats, _ = self.counters
        tally[:flight.RET] = (a.ticks, a.late_ticks, a.behind_ticks, a.sent, a.write_timeouts,
                              a.seq, a.recorder.r, int(a.mode), 0)
        floats[:] = (a.pe_max, a.sigma_max, a.sigma_rate_max, a.leader_age, a.tick_wall)
        self.a_flown[:] = a.a_des
        a.inner.buffers.state[:] = a.state

    def _tallied(self) -> None:
        """The loop's counts into the agent's (the codes, notices and wall times since the
        last call)."""
        a = self.agent
        (tally, floats, prof), (codes, notices) = self.counters, self.seen
        a.profile.ticks += int(tally[flight.TICKS]) - a.ticks
        (a.ticks, a.late_ticks, a.behind_ticks, a.sent, a.write_timeouts, a.seq, a.recorder.r,
         mode, repeats) = tally[:flight.RET].tolist()
        tally[flight.REPEATS] = 0
        if a.cells is not None:
            a.cells.repeats += repeats
        a.mode = Mode(mode)
        a.pe_max, a.sigma_max, a.sigma_rate_max, a.leader_age, a.tick_wall = floats.tolist()
        a.state = a.inner.buffers.state.copy()
        a.a_des = self.a_flown.copy()
        for i, c in enumerate(prof.tolist()):
            a.profile.total[i] += c
        for c in np.flatnonzero(codes[1:]).tolist():
            a.validator.rejected[CHECKS[c]] += int(codes[c + 1])
        for st in np.flatnonzero(notices).tolist():
            a.events["instance_" + INSTANCE_STATES.get(st, "alive")] += int(notices[st])
        prof[:], codes[:], notices[:] = 0.0, 0, 0
