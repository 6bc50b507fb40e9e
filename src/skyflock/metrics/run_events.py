"""What happened during a run, as ``rcl_interfaces/msg/Log`` entries for run.mcap's /rosout.

Read from the records: a vehicle's mode changes (failsafe entered and left, a backup taking
the leader's role and handing it back), a launch's agents' changes of leader and the ticks
they have no record of (a process down, then restarted), the launch's kill and start
actions, and at the end the samples the receivers rejected (by reason) and the exit status.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..comms.ros2_views import vehicle_name
from ..control.modes import Mode
from ..sim.result import Result
from .cdr_layout import CDR_LE, pack_format

INFO, WARN, ERROR = 20, 30, 40  # rcl_interfaces/msg/Log levels
FAILSAFE = (Mode.HOLD, Mode.LAND)
NO_RECORD = -1  # the mode of a launch's vehicle with no record at a tick (its process down)


class Stamps(Protocol):
    """The stamps [ns] of a run's samples (``run_mcap.Clock``)."""

    @property
    def row(self) -> NDArray[np.uint64]: ...  # (R,)

    @property
    def vehicle(self) -> NDArray[np.uint64]: ...  # (R, N)


@dataclass(frozen=True)
class Event:
    """One /rosout entry, at record ``sample``."""

    sample: int
    time: int  # [ns]
    level: int
    name: str  # the logger: "skyflock" or "skyflock.uav_K"
    text: str

    def message(self) -> dict[str, Any]:
        """The rcl_interfaces/msg/Log fields (file, function and line left empty)."""
        return {"stamp": {"sec": self.time // 10**9, "nanosec": self.time % 10**9},
                "level": self.level, "name": self.name, "msg": self.text}

    def cdr(self) -> bytes:
        """The message's CDR bytes."""
        name, text = self.name.encode() + b"\0", self.text.encode() + b"\0"
        fmt, _ = pack_format(("i", "I", "B", "I", f"{len(name)}s", "I", f"{len(text)}s",
                              "I", "1s", "I", "1s", "I"), 0)
        return CDR_LE + struct.pack(fmt, self.time // 10**9, self.time % 10**9, self.level,
                                    len(name), name, len(text), text, 1, b"", 1, b"", 0)


def events(res: Result, clock: Stamps) -> list[Event]:
    """Every event of ``res``, in time order."""
    s = res.scenario
    out = [Event(0, int(clock.row[0]), INFO, "skyflock",
                 f"scenario {s.name}: {s.vehicles} vehicles (leader uav_0), "
                 f"record rate {s.output.record_rate:g} Hz")] if len(clock.row) else []
    modes = res.modes if res.agents is None else res.agents.modes  # a launch's: uncut
    changed = (modes[1:] != modes[:-1]).any(axis=0)  # the vehicles with a mode change
    for k in range(res.states.shape[1]):
        if changed[k]:
            out += _mode_events(modes[:, k], k, clock)
        if res.agents is not None and k:
            out += _leader_events(res.agents.leader_id[:, k], k, clock)
    out += _action_events(res)
    out += _end_events(res, clock)
    return sorted(out, key=lambda e: (e.time, e.sample))


def _mode_text(k: int, before: int, after: int) -> tuple[int, str]:
    if after == NO_RECORD:
        return WARN, "no record from here on (its process is not running)"
    if before == NO_RECORD:
        return INFO, f"recording again, in mode {Mode(after).name} (its process restarted)"
    was, now = Mode(before).name, Mode(after).name
    if after in FAILSAFE and before not in FAILSAFE:
        return WARN, f"failsafe entered: {was} -> {now}"
    if before in FAILSAFE and after not in FAILSAFE:
        return INFO, f"failsafe left: {was} -> {now}"
    if k and after == Mode.TRACK:
        return WARN, f"failover: takes the leader's role ({was} -> {now})"
    if k and before == Mode.TRACK:
        return INFO, f"gives the leader's role back ({was} -> {now})"
    return INFO, f"mode {was} -> {now}"


def _mode_events(modes: NDArray[np.int8], k: int, clock: Stamps) -> list[Event]:
    out = []
    for i in np.flatnonzero(modes[1:] != modes[:-1]) + 1:
        level, text = _mode_text(k, int(modes[i - 1]), int(modes[i]))
        t = clock.row[i] if modes[i] == NO_RECORD else clock.vehicle[i, k]
        out.append(Event(int(i), int(t), level, f"skyflock.{vehicle_name(k)}",
                         f"{vehicle_name(k)}: {text}"))
    return out


def _leader_events(leader: NDArray[np.int32], k: int, clock: Stamps) -> list[Event]:
    """A follower's changes of the vehicle it takes as the formation's centre."""
    known = np.flatnonzero(leader >= 0)
    out = []
    for j in np.flatnonzero(leader[known][1:] != leader[known][:-1]) + 1:
        i, was, now = int(known[j]), int(leader[known[j - 1]]), int(leader[known[j]])
        out.append(Event(i, int(clock.vehicle[i, k]), WARN, f"skyflock.{vehicle_name(k)}",
                         f"{vehicle_name(k)}: leader changed: {vehicle_name(was)} -> "
                         f"{vehicle_name(now)}"))
    return out


def _action_events(res: Result) -> list[Event]:
    """A launch's kill and (re)start actions, at their wall times."""
    out = []
    for a in res.comm.get("actions", ()):
        i = int(np.clip(np.searchsorted(res.times, a["at"]), 0, max(res.samples - 1, 0)))
        verb = "killed" if a["kind"] == "kill" else "started (joins the running swarm)"
        out.append(Event(i, round(a["wall"] * 1e9), WARN, "skyflock.launch",
                         f"{vehicle_name(a['vid'])}: process {verb} at t={a['at']:g} s"))
    return out


def _end_events(res: Result, clock: Stamps) -> list[Event]:
    if not len(clock.row):
        return []
    last, t = len(clock.row) - 1, int(clock.row[-1])
    out = []
    rejected = res.comm.get("rejected") or {}
    if any(rejected.values()):
        counts = ", ".join(f"{why}: {n}" for why, n in sorted(rejected.items()) if n)
        out.append(Event(last, t, WARN, "skyflock", f"samples rejected by the receivers: "
                                                    f"{counts}"))
    level = INFO if res.exit_status == "completed" else ERROR
    out.append(Event(last, t, level, "skyflock", f"run ended: {res.exit_status}"))
    return out
