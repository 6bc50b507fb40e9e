"""The other process of tests/test_cvehicle.py: VehicleStates through Cyclone's C API.

    python tests/cvehicle_peer.py write DOMAIN TAG N
    python tests/cvehicle_peer.py read DOMAIN TAG N

Both use skyflock.comms.cvehicle on the topic ``skyflock_vehicle_state`` with qos2
(reliable, keep-all), loopback only. ``write`` waits for a reader to match,
writes the N rows of cvehicle_rows(N), prints ``written``, and on a line from
stdin disposes vehicle 3, then exits at the end of stdin. ``read`` takes
(4 rows at a time), prints ``taken`` once it holds N valid samples, and after
one dispose/unregister notice (or 20 s) prints every row and info as JSON.
(A dispose that reaches an instance with an unread sample only marks that
sample disposed, with no notice of its own: hence the handshakes.)
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
from cyclonedds.domain import Domain, DomainParticipant

from skyflock.comms import cvehicle as cv
from skyflock.comms.config import cyclone_xml
from skyflock.comms.messages import VEHICLE_STATE_TOPIC
from skyflock.comms.qos import QOS2


def cvehicle_rows(n: int) -> np.ndarray:
    """n rows with every field distinct, extremes of each integer type and awkward doubles."""
    rows = np.zeros(n, cv.VEHICLE_C_DTYPE)
    k = np.arange(n)
    rows["vehicle_id"] = k + 1
    rows["vehicle_id"][-1] = 2**31 - 1
    rows["seq"] = 4_000_000_000 + k
    rows["stamp"] = 0.1 * k + 1e-300
    rows["values"] = (k[:, None] * 15 + np.arange(15)) * -0.125 + np.pi
    rows["values"][0, 3] = -0.0
    rows["values"][0, 4] = 1.7976931348623157e308
    rows["values"][0, 5] = np.nan
    rows["role"] = np.where(k % 2 == 0, 1, -128)
    rows["mode"] = np.where(k % 3 == 0, 127, -1)
    return rows


def _wait(cond, seconds: float) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return False


def main(role: str, domain_id: int, tag: str, n: int) -> None:
    dom = Domain(domain_id, cyclone_xml(tag))
    dp = DomainParticipant(domain_id)
    qos = QOS2.to_qos()
    topic = cv.CVehicleTopic(dp, VEHICLE_STATE_TOPIC, qos)
    if role == "write":
        w = cv.CVehicleWriter(topic, qos)
        if not _wait(lambda: w.matched() > 0, 20):
            raise SystemExit("no reader matched within 20 s")
        time.sleep(0.2)
        w.write(cvehicle_rows(n))
        print("written", flush=True)
        sys.stdin.readline()
        w.dispose(3)
        sys.stdin.read()
        cv.close(w)
    else:
        r = cv.CVehicleReader(topic, qos, capacity=4)  # smaller than n: several takes
        got: list[dict] = []
        end = time.monotonic() + 20
        while time.monotonic() < end and not any(not g["valid"] for g in got):
            if r.wait(200_000_000):
                for k in range(r.take()):
                    row, info = r.rows[k], r.infos[k]
                    got.append({"hex": row.tobytes().hex(), "valid": bool(info["valid_data"]),
                                "id": int(row["vehicle_id"]),
                                "instance_state": int(info["instance_state"])})
                if sum(g["valid"] for g in got) == n:
                    print("taken", flush=True)
        print(json.dumps(got), flush=True)
        cv.close(r)
    del dp, dom


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4]))
