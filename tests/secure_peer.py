"""One DDS participant in its own process, for tests/test_security.py.

    python tests/secure_peer.py DOMAIN TAG SECONDS VID [PKI_DIR|-] [MARKER]

Joins DOMAIN (loopback only: skyflock's own configuration, discovery tag TAG)
as vehicle VID, with that vehicle's identity from PKI_DIR (``-``: no DDS
Security at all), reads ``skyflock_vehicle_state`` and, if its permissions
let it create a writer, writes a VehicleState every 10 ms whose position is
(MARKER, -MARKER, 2 MARKER), for SECONDS. Prints one JSON line: whether the
participant and the writer could be created (or the DDS error), samples sent,
samples received per vehicle id, and the positions received.
"""

from __future__ import annotations

import json
import sys
import time

from cyclonedds.core import DDSException, Policy, Qos
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from skyflock.comms.config import cyclone_xml
from skyflock.comms.dds import close
from skyflock.comms.messages import VEHICLE_STATE_TOPIC, VehicleState
from skyflock.comms.qos import QOS2
from skyflock.security.cyclone import security_xml, vehicle_identity


def main(argv: list[str]) -> dict:
    domain_id, tag, seconds, vid = int(argv[0]), argv[1], float(argv[2]), int(argv[3])
    pki = argv[4] if len(argv) > 4 else "-"
    marker = float(argv[5]) if len(argv) > 5 else 4242.4242
    security = security_xml(vehicle_identity(pki, vid)) if pki != "-" else ""
    out: dict = {"vehicle": vid, "sent": 0, "received": {}, "positions": []}
    dom = Domain(domain_id, cyclone_xml(tag, security=security))
    try:
        dp = DomainParticipant(domain_id)
    except DDSException as exc:
        out["participant"] = f"refused: {exc}"
        close(dom)
        return out
    out["participant"] = "ok"
    qos = QOS2.to_qos()
    topic = Topic(dp, VEHICLE_STATE_TOPIC, VehicleState, qos=qos)
    reader = DataReader(dp, topic, qos=Qos(*qos, Policy.IgnoreLocal.Participant))
    try:
        writer = DataWriter(dp, topic, qos=qos)
        out["writer"] = "ok"
    except DDSException as exc:
        writer = None
        out["writer"] = f"refused: {exc}"
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if writer is not None:
            out["sent"] += 1
            writer.write(VehicleState(vid, out["sent"], time.time(), [marker, -marker, 2 * marker],
                                      [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3, 0, 0))
        for s in reader.take(N=256):
            if s.sample_info.valid_data:
                key = str(s.vehicle_id)
                out["received"][key] = out["received"].get(key, 0) + 1
                if len(out["positions"]) < 5:
                    out["positions"].append(list(s.position))
        time.sleep(0.01)
    close(dp, dom)
    return out


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1:])), flush=True)
