"""``skyflock agent``: one vehicle, in real time, in its own process.

The agent runs its own dynamics (1 kHz RK4), controllers and DDS participant.
Comm ticks follow the wall clock at ``control.outer_rate``: at each tick it
publishes its state (stamped with the UNIX time the tick was due on the swarm's
common clock), drains its reader through the validator, decides formation or
failsafe from the leader sample's age on that clock (this tick's due time minus
its stamp; and DDS deadline events), computes its command, then integrates the
physics up to the next tick and sleeps until it. All agents of a launch share
a start time, so sim time = wall time - start. Records go to
``vehicle-K.npz`` (rewritten every ``CHECKPOINT`` s, so a killed agent leaves
what it had) and ``vehicle-K.json`` (link statistics).
"""

from __future__ import annotations

import copy
import dataclasses
import gc
import json
import math
import os
import signal
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
from cyclonedds.core import DDSException

from .. import signals
from ..comms.channel import DelayChannel
from ..comms.config import load_xml
from ..comms.contracts import SwarmView
from ..comms.cvehicle import (
    INSTANCE_STATES,
    VEHICLE_C_DTYPE,
)
from ..comms.links import LinkTable
from ..comms.messages import FormationConfig
from ..comms.qos import PROFILES
from ..comms.validate import SampleValidator, ValidationLimits
from ..control.modes import Mode
from ..dynamics import POS
from ..scenarios.model import Scenario
from ..security import vehicle_security
from ..sim.inner_loop import InnerLoop
from ..sim.outer_loop import (
    FollowerGuard,
    SafetyBuffers,
    follower_acceleration_of,
    leader_acceleration_of,
    outer_params,
    user_formation_law,
    user_position_law,
)
from ..sim.plugins import loops_for
from ..sim.ros2_link import open_bridge, shares_run_domain, steer
from ..sim.setup import build_trajectory, initial_state
from ..sim.tick_loop import crashed
from ..trajectories.paths import Rejoin
from . import flight, priority
from .endpoint import VehicleEndpoint
from .failover import LeaderLink, leader_topic
from .flight_driver import LoopDriver, stopped
from .neighbourhood import Neighbourhood
from .recorder import Recorder, TickProfile

CHECKPOINT = 5.0  # [s] wall time between record flushes
CONFIG_WAIT = 10.0  # [s] a follower waits this long for the leader's FormationConfig
LATE_NOTABLE = 0.01  # an agent says so at the end when this fraction of its ticks was late


class Agent:
    # long: the options of `skyflock agent`, and the set-up of the endpoint, the link table,
    # the validator and the failover link the tick loop uses
    def __init__(self, s: Scenario, vid: int, tag: str | None, start_at: float, out: Path,
                 interface: str = "lo", peers: tuple[str, ...] | None = None,
                 join: bool = False, wait_start: bool = False) -> None:
        if not 0 <= vid <= s.followers:
            raise ValueError(f"--id: must be an integer in [0, {s.followers}] (got {vid})")
        self.created = time.time()
        self.s, self.vid, self.out = s, vid, out
        self.is_leader = vid == 0
        self.start_at = start_at
        profile = s.qos if s.dds.qos == "custom" else PROFILES[s.dds.qos]
        # gaps are counted against the QoS deadline, or (Table 2: infinite) the failsafe timeout
        self.link_deadline = (profile.deadline if math.isfinite(profile.deadline)
                              else s.failsafe.timeout)
        tag = None if shares_run_domain(s) else tag  # a ROS 2 node knows no tag
        self.traj = build_trajectory(s.leader, s.trajectory_params)
        self.state = initial_state(s, self.traj)[vid:vid + 1].copy()
        self.cells = (Neighbourhood(s, vid, self.state[0, POS])
                      if s.dds.neighbourhood == "cells" else None)
        priority.apply(s, vid)  # before Cyclone's threads start: they inherit it
        self.ep = VehicleEndpoint(s.dds.domain_id, tag, profile, interface=interface,
                                  xml=load_xml(s.dds.config_file), xmit_loss=s.dds.xmit_loss,
                                  reader=not self.is_leader, leader=self.is_leader,
                                  peers=peers, leader_topic=leader_topic(s, vid),
                                  security=vehicle_security(s.dds, vid),
                                  max_participants=(max(120, s.vehicles + 20) if peers is None
                                                    else 2),
                                  partitions=self.cells.partitions() if self.cells else None)
        self.ros2 = (open_bridge(s, [vid], domain_open=True, interface=interface, peers=peers)
                     if s.ros2.enabled else None)
        self.ros2_every = max(1, round(s.control.outer_rate / s.ros2.rate))  # [ticks]
        # [s] after its tick a follower reads (snapshot: every vehicle has written that tick)
        self.read_delay = s.dds.snapshot_delay if s.dds.tick_phase == "snapshot" else 0.0
        self.inner = InnerLoop(s, self.state, first_id=vid)  # its gusts and motor faults
        from .launch import warm_kernels

        c0 = time.perf_counter()
        warm_kernels(s)  # compile / load every kernel of the tick now, not at the first tick
        self.compile_time = time.perf_counter() - c0
        self.guard = FollowerGuard(outer_params(self.s), 1)
        self.safety = SafetyBuffers(1)  # the separation filter's scratch and counters
        self.mode = Mode.TRACK if self.is_leader else Mode.FORMATION
        lim = ValidationLimits(s.dds.position_bound, s.dds.speed_bound, s.dds.future_tolerance)
        self.validator = SampleValidator(s.vehicles, own_id=vid, limits=lim,
                                         leaders=frozenset({0, *s.failover.backups}))
        self.channel = DelayChannel(s.faults.delay, s.faults.jitter, (s.seed, vid))
        self.leader_link = (LeaderLink(s, vid, self.ep, lim, start_at)
                            if s.failover.backups else None)
        self.leading = self.is_leader
        self.base_traj = self.traj
        self.known = np.full((s.vehicles, 9), np.nan)
        self.known_stamp = np.full(s.vehicles, -math.inf)
        self.links = LinkTable(s.vehicles, self.link_deadline)  # row vid: the link from vid
        self.sources = [i for i in range(s.vehicles) if i != vid]
        self.events: Counter = Counter()
        self.config: FormationConfig | None = None
        self.seq = 0
        self.out_row = _state_row(vid)  # what _publish writes
        self.python_only: str | None = None  # why the flight is flown tick by tick (None: not)
        self.sent = 0
        self.late_ticks = 0
        self.behind_ticks = 0  # begun more than failsafe.timeout after they were due
        self.ticks = 0  # flown
        self.ready_after_start = math.nan  # [s] ready this long after the start (< 0: before)
        self.prepare_time = math.nan  # [s] from the process's start to ready
        self.write_timeouts = 0
        self.pe_max = self.sigma_max = self.sigma_rate_max = 0.0
        self.stop = False
        self.a_des = np.zeros((1, 3))
        self.record_name = f"vehicle-{vid}"
        self.join = join
        self.wait_start = wait_start  # start when the launcher says (after every agent is ready)
        self.tick_wall = 0.0
        self.leader_age = math.nan  # [s] age of the leader data used at the last tick
        self.leader_id = 0  # the vehicle whose state is the formation's centre
        self.profile = TickProfile()
        self.main_cpu: float | None = None
        self.dds_deadline_missed = 0  # the reader's requested-deadline-missed count in flight
        self.ground = s.ground.height if s.ground.enabled else -math.inf  # [m]

    # -- the loop --------------------------------------------------------------------------
    # long: the real-time tick loop as one timeline (publish, receive, command, physics, record,
    # sleep to the next tick): each part is a method; the loop keeps their order in sight
    def run(self) -> str:
        s = self.s
        # what exists now lives for the whole flight: keep the collector from walking it (a
        # full collection of the imported libraries takes tens of ms, longer than a period;
        # done before saying ready, as sixteen of them at the start would delay it), and let
        # the checkpoint thread hand the interpreter back within 1 ms
        gc.collect()
        gc.freeze()
        sys.setswitchinterval(0.001)
        # the leader's endpoint alone has a config writer; durable (transient local): the
        # followers find the config when they match
        if self.ep.config_writer is not None:
            f = s.formation
            self.ep.config_writer.write(FormationConfig(
                0, f.radius, f.spacing, f.center_gain, f.repulsion_gain, f.damping,
                f.damping_mode, f.plane, f.altitude_offset, f.law))
        if self.wait_start:
            self.out.mkdir(parents=True, exist_ok=True)
            (self.out / f"vehicle-{self.vid}.ready").touch()
            start = self._await_start()
            if start is None:
                self.ep.close()
                return "stopped before the start"
            self.start_at = start
            if self.leader_link is not None:
                self.leader_link.stronger_heard = self.start_at
        elif math.isnan(self.start_at):  # no --start-at: one second from now, for discovery
            self.start_at = time.time() + 1.0
            if self.leader_link is not None:
                self.leader_link.stronger_heard = self.start_at
        if not self.is_leader:
            self.config = self.ep.wait_config(max(CONFIG_WAIT, self.start_at - time.time()))
            if self.config is not None:  # the leader's word on the formation wins
                c = self.config
                # what is not on the wire (the wedge's angle) stays the follower's own
                self.s = s = dataclasses.replace(s, formation=dataclasses.replace(
                    s.formation, radius=c.radius, spacing=c.spacing, center_gain=c.center_gain,
                    repulsion_gain=c.repulsion_gain, damping=c.damping,
                    damping_mode=c.damping_mode, plane=c.plane,
                    altitude_offset=c.altitude_offset, law=c.shape))
        tick = 1.0 / s.control.outer_rate
        sub = round(s.physics.rate / s.control.outer_rate)
        n_ticks = math.floor(s.duration * s.control.outer_rate + 1e-9) + 1
        rec_every = max(1, round(s.control.outer_rate / s.output.record_rate))
        # a restarted process joins at the current tick (a late first start catches up)
        # staggered: vehicle k ticks k/N of a period after the common grid, so the swarm's
        # processes do not all wake, write and read at the same instant (and each follower
        # hears the leader's tick before its own); aligned and snapshot: on the grid
        phase = self.vid / s.vehicles * tick if s.dds.tick_phase == "staggered" else 0.0
        origin = self.start_at + phase
        k0 = max(0, math.ceil((time.time() - origin) / tick)) if self.join else 0
        if k0:
            self.record_name = f"vehicle-{self.vid}-from{k0}"
        self.inner.buffers.clock[0] = k0 * sub  # motor faults start at the run's time
        self.recorder = Recorder(s, self.inner, (n_ticks - k0) // rec_every + 1, self.out,
                                 self.record_name)
        self.prm = outer_params(s)
        self.commands = loops_for(s).follower_commands
        self.user_formation = user_formation_law(s)[1]
        self.leader_cmd = loops_for(s).leader_command
        self.user_position = user_position_law(s)[1]
        plan = (origin, tick, sub, k0, n_ticks, rec_every)
        self.python_only = flight.python_only(s)
        looped = None if self.python_only else LoopDriver(self, plan)
        self._ready(origin + k0 * tick, tick, n_ticks - k0)
        self._sleep_until(origin + k0 * tick)
        # checkpoints spread over the swarm too (each rewrites the records so far)
        self.last_flush = time.monotonic() - CHECKPOINT * self.vid / s.vehicles
        cpu0, main0 = time.process_time(), time.thread_time()
        missed0 = self.ep.deadline_missed()
        status = self.python_ticks(*plan)[0] if looped is None else looped.fly()
        self.main_cpu = time.thread_time() - main0
        # Cyclone's own count, at arrival, over the flight only
        self.dds_deadline_missed = self.ep.deadline_missed() - missed0
        self.cpu = time.process_time() - cpu0
        self._flush(status)
        if self.ros2 is not None:
            self.ros2.close()
        self.ep.close()
        return status

    # long: the tick as one timeline (publish, receive, command, physics, record, sleep to the
    # next tick): each part is a method; the loop keeps their order in sight
    def python_ticks(self, origin: float, tick: float, sub: int, k0: int, n_ticks: int,
                      rec_every: int) -> tuple[str, int]:
        """The flight tick by tick in Python (the features :mod:`.flight` has not), ticks
        ``k0`` to ``n_ticks``; returns the status and the next tick."""
        s, status = self.s, "completed"
        clock = time.perf_counter
        for k in range(k0, n_ticks):
            if self.stop:
                status = stopped(k * tick)
                break
            due = origin + k * tick
            now = time.time()
            self.ticks += 1
            if now > due + tick:
                self.late_ticks += 1
                self.behind_ticks += now > due + s.failsafe.timeout
            t = k * tick
            self.tick_wall = now
            c0 = clock()
            self._publish(due)
            if self.ros2 is not None and k % self.ros2_every == 0:
                self.ros2.publish(now, [self.vid], self.state, [int(self.mode)])
            c1 = clock()
            if self.read_delay and self.ep.reader is not None:  # snapshot: not a tick's work
                self._sleep_until(due + self.read_delay)
                w = clock()
                now, c0, c1 = time.time(), c0 + w - c1, w
            view = self._receive(now, due)
            if self.leader_link is not None:
                self._take_role(t, self.leader_link.should_lead(now, self.leading))
            c2 = clock()
            self._command(t, view, tick)
            before = self.state
            c3 = clock()
            self.state, info = self.inner.run(self.state, sub)
            c4 = clock()
            self.pe_max = max(self.pe_max, info.pe_max)
            self.sigma_max = max(self.sigma_max, info.sigma_max)
            self.sigma_rate_max = max(self.sigma_rate_max, info.sigma_rate_max)
            if k % rec_every == 0:
                self.recorder.record(t, before, info, int(self.mode), self.tick_wall,
                                     self.leader_age,
                                     self.vid if self.leading else self.leader_id,
                                     self.ref[0] if self.leading else None)
            if not math.isfinite(float(self.state.sum())):  # NaN/inf anywhere (or overflow)
                status = f"diverged at t={t:.2f} s"
                break
            if self.state[0, 2] < self.ground and crashed(
                    self.state, np.array([int(self.mode)], np.int8), self.ground):
                status = self.collision(t)
                break
            c5 = clock()
            self.checkpoint()
            c6 = clock()
            self.profile.add(c0, c1, c2, c3, c4, c5, c6)
            if k + 1 < n_ticks:  # after the last tick the flight is over: no wait
                self._sleep_until(origin + (k + 1) * tick)
        return status, n_ticks

    def next_checkpoint(self) -> float:
        """[s] on the monotonic clock: when the next checkpoint is due."""
        return self.last_flush + CHECKPOINT

    def checkpoint(self) -> None:
        """The records so far written (by a thread) when CHECKPOINT has passed since the last."""
        if time.monotonic() - self.last_flush > CHECKPOINT:
            self._flush(status="running", wait=False)
            self.last_flush = time.monotonic()

    def collision(self, t: float) -> str:
        return (f"ground collision: vehicle {self.vid} at z={self.state[0, 2]:.3f} m "
                f"below the ground plane z={self.ground:g} m at t={t:.2f} s")

    def _ready(self, first: float, tick: float, ticks: int) -> None:
        """Note how long preparing took and, when the first tick is already due, say so now:
        the missed ticks (of ``ticks``) are flown at once, late, until the vehicle catches up."""
        now = time.time()
        self.ready_after_start = now - first
        self.prepare_time = _process_age(now - self.created)
        if self.ready_after_start <= 0.0:
            return
        missed = min(ticks, math.ceil(self.ready_after_start / tick))
        print(f"vehicle {self.vid}: warning: ready {self.ready_after_start:.2f} s after the "
              f"start (preparing took {self.prepare_time:.1f} s, compiling "
              f"{self.compile_time:.1f} s of it): its first {missed} ticks fly late to catch "
              f"up; start at least {math.ceil(self.prepare_time + 2.0)} s ahead",
              file=sys.stderr, flush=True)

    def late_line(self) -> str:
        """'N of M ticks late (F %)': ticks that began more than a period after they were due."""
        frac = self.late_ticks / self.ticks if self.ticks else 0.0
        return f"{self.late_ticks} of {self.ticks} ticks late ({100.0 * frac:.1f} %)"

    def _await_start(self) -> float | None:
        """The common start the launcher writes once every agent is ready."""
        from .launch import READY_WAIT, START_FILE, START_MARGIN

        f = self.out / START_FILE
        end = time.time() + READY_WAIT + START_MARGIN + 5.0
        while not self.stop and time.time() < end:
            try:
                return float(json.loads(f.read_text())["start_at"])
            except (OSError, ValueError, KeyError):
                time.sleep(0.01)
        if self.stop:
            return None
        raise TimeoutError(f"vehicle {self.vid}: no common start in {f} (launcher gone?)")

    def _sleep_until(self, wall: float) -> None:
        while not self.stop:
            dt = wall - time.time()
            if dt <= 0:
                return
            time.sleep(min(dt, 0.05))

    def _publish(self, due: float) -> None:
        """This tick's state, stamped with the tick's time on the swarm's clock (``due``, when
        it was due; later if this process runs behind): the time the state is of."""
        known = self.inner.seen(self.state)  # the estimate, with [sensors]
        if self.cells is not None:
            self.cells.follow(self.ep, known[0, POS])
        row = self.out_row  # VehicleState's fields, as the C struct dds_write takes
        row["seq"], row["stamp"] = self.seq + 1, due
        row["role"], row["mode"] = 0 if self.leading else 1, int(self.mode)
        values = row["values"][0]
        values[0:6], values[6:9], values[9:15] = known[0, 0:6], self.a_des[0], known[0, 6:12]
        if self.leader_link is not None and not self.leader_link.publish(
                due, known, self.a_des, self.leading, int(self.mode)):
            self.write_timeouts += 1
        try:
            self.ep.write(row)
        except DDSException as exc:
            # RELIABLE + KEEP_ALL blocks up to max_blocking_time when readers lag, then gives
            # up on this sample: count it and fly on (the next tick publishes a newer state)
            if exc.code != DDSException.DDS_RETCODE_TIMEOUT:
                raise
            self.write_timeouts += 1
            return
        self.seq += 1  # sequence numbers count samples DDS accepted: a gap is a loss
        self.sent += 1

    def drain_events(self) -> None:
        """Count the readers' status changes (and warn at the first incompatible QoS)."""
        for ev in self.ep.drain_events():
            if ev.kind == "incompatible_qos" and not self.events[ev.kind]:
                print(f"vehicle {self.vid}: warning: a writer offers QoS incompatible with this "
                      "reader; its samples will not arrive", file=sys.stderr, flush=True)
            self.events[ev.kind] += ev.changes

    def _receive(self, now: float, due: float) -> SwarmView | None:
        self.drain_events()
        if self.ep.reader is None:
            return None
        cells = self.cells
        batch = cells.take(self.ep) if cells else self.ep.take()
        for st in batch.notices.tolist():  # dispose/unregister notices carry no state
            self.events["instance_" + INSTANCE_STATES.get(st, "alive")] += 1
        rows = batch.rows
        if len(rows):
            writers = batch.writers
            if cells:  # a vehicle's writers (one per cell) are one owner
                writers = np.array([self.ep.owner(w) for w in writers.tolist()], np.uint64)
            if self.channel.active:
                ok = self.validator.check_batch(rows, now, writers)
                for i in np.flatnonzero(ok).tolist():
                    self.channel.push(now, (int(rows["vehicle_id"][i]), int(rows["seq"][i]),
                                            float(rows["stamp"][i]), rows["values"][i, 0:9]))
            else:  # one compiled call; a foreign leader's backlog before the start is no age
                self.validator.check_and_keep(rows, writers, now, self.links, self.start_at,
                                              self.known, self.known_stamp)
        for sample in self.channel.ready(now):
            self._use(sample, now)
        peers = self.known[1:, 0:3].copy()
        if self.vid:
            peers[self.vid - 1] = np.nan  # not itself
        if cells:  # not heard for a while: out of range (or gone), not kept away from
            peers[due - self.known_stamp[1:] > self.s.failsafe.timeout] = np.nan
        leader, stamp = self.known[0], self.known_stamp[0]
        if self.leader_link is not None:  # the centre: whoever owns the leader topic
            ll = self.leader_link
            ll.receive(now, keep_age=self.start_at)
            leader, stamp = ll.known, ll.stamp
            if ll.leader_id >= 1:
                peers[ll.leader_id - 1] = np.nan  # the centre is not a peer to keep away from
            self.leader_id = ll.leader_id
        # the age on the swarm's clock: how far the leader's state is behind this tick's (a
        # process that runs behind does not make what it receives look older than it is)
        age = due - stamp
        self.leader_age = float(age)
        return SwarmView(
            leader_position=leader[None, 0:3], leader_velocity=leader[None, 3:6],
            leader_acceleration=leader[None, 6:9], leader_age=np.array([age]),
            leader_fresh=np.array([age < 1.0 / self.s.control.outer_rate]),
            peer_position=peers[None], peer_velocity=self.known[None, 1:, 3:6],
            peer_age=(due - self.known_stamp[None, 1:]),
        )

    def _take_role(self, t: float, lead: bool) -> None:
        """A backup becomes the leader (from where it is) or hands the role back."""
        if lead and not self.leading:
            p, _, _ = self.base_traj.sample(t)
            self.traj = Rejoin(self.base_traj, self.state[0, POS] - p, t, self.s.failover.rejoin)
            self.mode = Mode.TRACK
        elif self.leading and not lead:
            self.traj = self.base_traj
            self.guard = FollowerGuard(outer_params(self.s), 1)
            self.mode = Mode.FORMATION
        self.leading = lead

    def _use(self, sample: tuple, now: float) -> None:
        """The controller gets a sample the emulated delay (``faults.delay``) held back."""
        vid, seq, stamp, values = sample
        # a foreign leader's backlog from before the common start is not an age
        self.links.keep(np.ones(1, bool), np.array([vid], np.int64), np.array([seq], np.int64),
                        np.array([stamp], float), np.array([values], float), self.start_at, now,
                        self.known, self.known_stamp)

    def _command(self, t: float, view: SwarmView | None, tick: float) -> None:
        known = self.inner.seen(self.state)  # what the controllers fly on
        if self.leading:
            if self.ros2 is not None:
                steer(self.ros2, self.traj, t)
            self.ref = self.traj.sample(t)
            self.a_des = leader_acceleration_of(self.prm, known, self.ref,
                                                self.leader_cmd, self.user_position)
        else:
            # only vehicle 0 has no reader (view None), and it always leads
            assert view is not None
            self.mode = Mode(int(self.guard.update(known[:, POS], view.leader_age)[0]))
            self.a_des = follower_acceleration_of(self.prm, known, view, self.guard,
                                                  self.vid, self.commands,
                                                  self.user_formation, self.safety)
        self.inner.set_acceleration(known, self.a_des)

    def _flush(self, status: str, wait: bool = True) -> None:
        """Write the records and statistics (a running agent's checkpoints: ``wait=False``)."""
        ll = self.leader_link
        stats = {
            "vehicle": self.vid, "status": status, "sent": self.sent,
            "late_ticks": self.late_ticks, "ticks": self.ticks,
            "late_fraction": self.late_ticks / self.ticks if self.ticks else 0.0,
            "behind_ticks": self.behind_ticks,
            "ready_after_start": _finite(self.ready_after_start),
            "prepare_time": _finite(self.prepare_time), "compile_time": self.compile_time,
            "cpu_time": getattr(self, "cpu", None),
            "main_thread_cpu_time": self.main_cpu, "tick_profile": self.profile.summary(),
            "dds_deadline_missed": self.dds_deadline_missed,
            "write_timeouts": self.write_timeouts, "prediction_error_max": self.pe_max,
            "sigma_max": self.sigma_max, "sigma_rate_max": self.sigma_rate_max,
            "rejected": dict(self.validator.rejected), "dds_events": dict(self.events),
            "failsafe_time": self.guard.failsafe_time,
            "safety_residual_max": float(self.safety.stats[0]),
            "safety_conflicts": int(self.safety.stats[1]),
            "formation_config_received": self.config is not None or self.is_leader,
            "takeovers": list(ll.takeovers) if ll else [],
            "handbacks": list(ll.handbacks) if ll else [],
            "ros2": self.ros2.statistics() if self.ros2 is not None else None,
            "agent_loop": ("compiled" if self.python_only is None
                           else f"python: {self.python_only}"),
            "cell_moves": self.cells.moves if self.cells else None,
            "cell_move_repeats": self.cells.repeats if self.cells else None,
            "thread_nice": priority.thread_nices(),
        }
        links = {f"{i}->{self.vid}": copy.deepcopy(ls) for i, ls in ll.links.items()} if ll else {}
        self.recorder.write(stats, self.links, self.sources, links, wait)


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _process_age(fallback: float) -> float:
    """Seconds since this process started (Linux: /proc), else ``fallback``."""
    try:
        stat = Path("/proc/self/stat").read_text()
        started = int(stat.rsplit(")", 1)[1].split()[19]) / os.sysconf("SC_CLK_TCK")
        return time.clock_gettime(time.CLOCK_BOOTTIME) - started
    except (OSError, ValueError, IndexError, AttributeError):
        return fallback


def _state_row(vid: int) -> np.ndarray:
    """A VehicleState row of vehicle ``vid`` for ``VehicleEndpoint.write``."""
    row = np.zeros(1, VEHICLE_C_DTYPE)
    row["vehicle_id"] = vid
    return row


# long: the options of `skyflock agent`, passed through
def run_agent(s: Scenario, vid: int, tag: str | None, start_at: float | None, out: Path,
              interface: str = "lo", peers: tuple[str, ...] | None = None,
              join: bool = False, wait_start: bool = False) -> tuple[str, Agent]:
    """Fly vehicle ``vid`` until the scenario's duration or SIGINT/SIGTERM/SIGHUP; returns the
    status and the agent (``late_line()``, ``late_ticks``, ``ticks``).

    ``peers``: unicast discovery addresses (one participant per host there).
    ``join``: a restart after the common start: start from the scenario's initial
    state at the current tick, recording into ``vehicle-K-fromT``.
    ``wait_start``: say ready in ``out``, then start when the launcher writes the start.
    Without ``start_at`` nor ``wait_start`` the vehicle starts a second after it is ready.
    """
    agent = Agent(s, vid, tag, start_at if start_at is not None else math.nan, out,
                  interface, peers, join, wait_start)

    def _stop(signum, frame) -> None:
        signals.request(signum)
        agent.stop = True

    for sig in signals.STOP_SIGNALS:
        signal.signal(sig, _stop)
    return agent.run(), agent
