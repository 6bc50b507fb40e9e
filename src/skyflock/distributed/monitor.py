"""``skyflock monitor``: subscribe to a swarm and show a live table.

Columns: id, role, mode, position, radius error (distance to the leader minus
the FormationConfig radius), and sample age (now - stamp). The monitor only
reads (best effort, keep last 1 per vehicle), so it never slows the swarm. It
prints nothing until it hears a vehicle, and gives up (:class:`NoVehicles`) when it
hears none in ``wait`` seconds.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader, Subscriber
from cyclonedds.topic import Topic

from ..comms.compat import info_of
from ..comms.config import cyclone_xml
from ..comms.dds import close, open_domain
from ..comms.messages import (
    FORMATION_CONFIG_TOPIC,
    VEHICLE_STATE_TOPIC,
    FormationConfig,
    VehicleState,
)
from ..comms.qos import CONFIG_QOS

MODES = {0: "track", 1: "formation", 2: "hold", 3: "land"}


def table(latest: dict[int, VehicleState], radius: float | None, now: float, plane: str) -> str:
    rows = [f"{'id':>3} {'role':>8} {'mode':>9} {'x':>8} {'y':>8} {'z':>7} "
            f"{'radius err':>10} {'age [ms]':>9}"]
    lead = latest.get(0)
    for vid in sorted(latest):
        s = latest[vid]
        err = ""
        if vid != 0 and lead is not None and radius is not None:
            k = 2 if plane == "horizontal" else 3
            d = math.dist(s.position[:k], lead.position[:k])
            err = f"{d - radius:+.3f}"
        rows.append(
            f"{vid:>3} {'leader' if s.role == 0 else 'follower':>8} {MODES.get(s.mode, '?'):>9} "
            f"{s.position[0]:8.2f} {s.position[1]:8.2f} {s.position[2]:7.2f} {err:>10} "
            f"{1000 * (now - s.stamp):9.1f}"
        )
    return "\n".join(rows)


def swarm_name(domain_id: int, tag: str | None) -> str:
    """How the swarm a monitor listens for is named in its messages."""
    who = f"vehicles of tag {tag!r}" if tag else "vehicles without a discovery tag"
    return f"{who} on domain {domain_id}"


class NoVehicles(TimeoutError):
    """No vehicle was heard in the time given; the message is one line."""


# long: the options of `skyflock monitor` (where to listen, how long, how often, where to print)
def monitor(domain_id: int, tag: str | None, interface: str = "lo", duration: float = math.inf,
            period: float = 0.5, once: bool = False, out=sys.stdout,
            wait: float = math.inf) -> dict[int, VehicleState]:
    """Print the table every ``period`` s once vehicles are heard; returns the last state seen
    of each vehicle. Raises :class:`NoVehicles` when none is heard within ``wait`` s."""
    dom = open_domain(domain_id, cyclone_xml(tag, interface))
    dp = DomainParticipant(domain_id)
    q = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1), Policy.Durability.Volatile)
    # every partition ("*" matches the default one too): agents with neighbourhoods by cell
    # write into their cells' partitions
    sub = Subscriber(dp, qos=Qos(Policy.Partition(["*"])))
    reader = DataReader(sub, Topic(dp, VEHICLE_STATE_TOPIC, VehicleState, qos=q), qos=q)
    cq = CONFIG_QOS.to_qos()
    creader = DataReader(dp, Topic(dp, FORMATION_CONFIG_TOPIC, FormationConfig, qos=cq), qos=cq)
    latest: dict[int, VehicleState] = {}
    cfg: FormationConfig | None = None
    tty = hasattr(out, "isatty") and out.isatty()
    t0 = time.monotonic()
    try:
        while time.monotonic() < t0 + duration:
            for c in creader.take(N=8):
                if info_of(c).valid_data:
                    cfg = c
            for s in reader.take(N=4096):
                if info_of(s).valid_data and all(np.isfinite(s.position)):
                    latest[s.vehicle_id] = s
            if not latest:  # nothing to show yet: no empty table, and not forever
                if time.monotonic() - t0 > wait:
                    raise NoVehicles(f"monitor: heard no {swarm_name(domain_id, tag)} in "
                                     f"{wait:g} s (--wait)")
                time.sleep(min(period, 0.05))
                continue
            text = table(latest, cfg.radius if cfg else None, time.time(),
                         cfg.plane if cfg else "horizontal")
            out.write("\x1b[H\x1b[2J" + text + "\n" if tty else text + "\n\n")
            out.flush()
            if once:
                break
            time.sleep(period)
    except KeyboardInterrupt:
        pass
    finally:
        close(dp, dom)
    return latest
