"""Shared helpers for tests that talk to real Cyclone DDS participants.

Every test gets its own domain id and discovery tag, on loopback only, so
tests never see each other (or anything off this machine).
"""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
import time

from cyclonedds.domain import Domain, DomainParticipant

from skyflock.comms.config import cyclone_xml, new_tag

_ids = itertools.count(1 + os.getpid() % 150)


def fresh_domain_id() -> int:
    """A domain id in [1, 230] no other test of this process uses."""
    return next(_ids) % 230 + 1


def isolated_domain() -> tuple[int, Domain]:
    """A fresh (domain id, Domain) bound to lo with a unique discovery tag."""
    domain_id = fresh_domain_id()
    return domain_id, Domain(domain_id, cyclone_xml(new_tag()))


def wait_until(cond, timeout: float = 5.0, step: float = 0.005) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(step)
    return bool(cond())


def participant(domain_id: int) -> DomainParticipant:
    return DomainParticipant(domain_id)


# a shell prologue: bring up lo in the fresh network namespace, then run the command given
_NETNS = ["unshare", "-n", "sh", "-c", 'ip link set lo up && exec "$0" "$@"']


def netns_ok() -> bool:
    """Root with a working ``unshare -n`` (and ``ip``): a test can get a namespace of its own."""
    if os.geteuid() != 0 or not shutil.which("unshare") or not shutil.which("ip"):
        return False
    p = subprocess.run(["unshare", "-n", "sh", "-c", "ip link set lo up"], capture_output=True,
                       timeout=20, check=False)
    return p.returncode == 0


def in_private_netns(cmd: list[str]) -> list[str]:
    """``cmd`` run in a new network namespace holding only ``lo`` (up)."""
    return [*_NETNS, *cmd]
