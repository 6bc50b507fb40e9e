"""The leader agent's share of the CPU (``dds.leader_nice``).

The leader's state reaches every follower, so when the leader's tick starts a period
late every follower misses its deadline at once; a follower's late tick costs only its
own readers. ``dds.leader_nice`` gives the leader's process (every thread of it, Cyclone
DDS's included: they start after it is set, and inherit it) that nice value. Below 0 the
kernel's scheduler gives it a larger share when the cores are contended (-10: about nine
times a default process's weight); lowering a nice value needs root (CAP_SYS_NICE) or a
large enough ``RLIMIT_NICE``.
"""

from __future__ import annotations

import os
import resource

from ..scenarios.model import Scenario
from ..scenarios.rules import ScenarioError

CAP_SYS_NICE = 23  # the capability's bit in /proc/self/status CapEff


def check(s: Scenario) -> None:
    """Raise ScenarioError (one line naming ``dds.leader_nice``) unless this process may give
    a process the nice value the scenario asks of its leader."""
    want = s.dds.leader_nice
    if want >= os.getpriority(os.PRIO_PROCESS, 0) or _may_lower(want):
        return
    soft = resource.getrlimit(resource.RLIMIT_NICE)[0]
    raise ScenarioError(f"dds.leader_nice: a nice value of {want} needs root (CAP_SYS_NICE) or "
                     f"RLIMIT_NICE >= {20 - want} (here {soft}, no CAP_SYS_NICE); 0 leaves "
                     f"it as it is")


def apply(s: Scenario, vid: int) -> None:
    """Give vehicle ``vid``'s process the leader's nice value if it is the leader (every
    thread it has now; the ones it starts later inherit it)."""
    if vid != 0 or s.dds.leader_nice == 0:
        return
    check(s)
    for tid in _threads() or [0]:  # no /proc: this thread only
        os.setpriority(os.PRIO_PROCESS, tid, s.dds.leader_nice)


def thread_nices() -> list[int]:
    """The distinct nice values of this process's threads now (from /proc; [] without)."""
    values = set()
    for tid in _threads():
        try:
            with open(f"/proc/self/task/{tid}/stat") as f:
                stat = f.read()
        except OSError:  # the thread ended
            continue
        values.add(int(stat[stat.rfind(")") + 2:].split()[16]))
    return sorted(values)


def _threads() -> list[int]:
    """The ids of this process's threads ([] without /proc)."""
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return []


def _may_lower(want: int) -> bool:
    """Whether this process may lower nice values to ``want``: CAP_SYS_NICE, or an
    RLIMIT_NICE that allows it."""
    try:
        with open("/proc/self/status") as f:
            caps = next((ln.split()[1] for ln in f if ln.startswith("CapEff:")), "0")
        if int(caps, 16) >> CAP_SYS_NICE & 1:
            return True
    except OSError:
        pass
    soft = resource.getrlimit(resource.RLIMIT_NICE)[0]
    return soft == resource.RLIM_INFINITY or soft >= 20 - want
