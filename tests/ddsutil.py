"""Shared helpers for tests that talk to real Cyclone DDS participants.

Every test gets its own domain id and discovery tag, on loopback only, so
tests never see each other (or anything off this machine).
"""

from __future__ import annotations

import itertools
import os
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
