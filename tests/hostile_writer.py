"""A hostile DDS program: spams invalid and impostor VehicleState samples until SIGTERM.

    python tests/hostile_writer.py DOMAIN TAG COUNT_FILE RATE

Writes RATE samples per second; on SIGTERM it writes how many it sent to COUNT_FILE.
"""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import numpy as np
from cyclonedds.core import DDSException
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic

from skyflock.comms.config import cyclone_xml
from skyflock.comms.messages import VEHICLE_STATE_TOPIC, VehicleState
from skyflock.comms.qos import QOS2


def main(domain_id: int, tag: str, count_file: str, rate: float) -> None:
    dom = Domain(domain_id, cyclone_xml(tag))
    dp = DomainParticipant(domain_id)
    w = DataWriter(dp, Topic(dp, VEHICLE_STATE_TOPIC, VehicleState, qos=QOS2.to_qos()),
                   qos=QOS2.to_qos())
    stop = []
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    rng = np.random.default_rng(5)
    sent = 0
    t0 = time.monotonic()
    while not stop:
        lag = t0 + sent / rate - time.monotonic()
        if lag > 0:
            time.sleep(lag)
        vid = int(rng.integers(0, 6))
        pos = rng.choice([np.nan, 1e9, 20.0, -4.0], size=3).tolist()
        try:
            w.write(VehicleState(vid, 10_000 + sent, float(rng.choice([0.0, 1e9, 5.0])), pos,
                                 [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3,
                                 int(rng.integers(0, 2)), 1))
        except DDSException:
            continue  # a reliable write that timed out: try the next one
        sent += 1
    Path(count_file).write_text(str(sent))
    del w, dp, dom


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2], sys.argv[3], float(sys.argv[4]))
