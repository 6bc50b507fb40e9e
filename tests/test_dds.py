"""The DDS layer against real Cyclone DDS participants (no mocks), on loopback."""

from __future__ import annotations

import math
import time
from collections import Counter

import numpy as np
import pytest
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from ddsutil import isolated_domain, participant, wait_until

from skyflock.comms.compat import (
    offered_incompatible_qos,
    publication_matched,
    requested_deadline_missed,
    requested_incompatible_qos,
    subscription_matched,
)
from skyflock.comms.contracts import SwarmSnapshot
from skyflock.comms.dds import DdsSettings, DdsTransport, close
from skyflock.comms.messages import (
    FORMATION_CONFIG_TOPIC,
    VEHICLE_STATE_TOPIC,
    FormationConfig,
    VehicleState,
)
from skyflock.comms.qos import CONFIG_QOS, QOS1, QOS2, QosProfile


def state(i: int = 0, seq: int = 1, stamp: float = 0.0, **kw) -> VehicleState:
    base = dict(vehicle_id=i, seq=seq, stamp=stamp, position=[1.5, -2.25, 5.0],
                velocity=[0.1, 0.2, -0.3], acceleration=[0.0, 0.5, 0.0],
                attitude=[0.01, -0.02, 1.0], rates=[0.3, 0.2, 0.1], role=0 if i == 0 else 1, mode=0)
    base.update(kw)
    return VehicleState(**base)


@pytest.fixture
def pair():
    """Two participants in an isolated domain, closed afterwards."""
    domain_id, dom = isolated_domain()
    a, b = participant(domain_id), participant(domain_id)
    yield a, b
    close(a, b, dom)


def link(a, b, wq: QosProfile, rq: QosProfile, topic=VEHICLE_STATE_TOPIC, typ=VehicleState):
    w = DataWriter(a, Topic(a, topic, typ, qos=wq.to_qos()), qos=wq.to_qos())
    r = DataReader(b, Topic(b, topic, typ, qos=rq.to_qos()), qos=rq.to_qos())
    return w, r


def test_write_reads_back_equal(pair) -> None:
    """A VehicleState written is read back field for field, bit-identical."""
    a, b = pair
    w, r = link(a, b, QOS2, QOS2)
    assert wait_until(lambda: publication_matched(w) == 1)
    sent = state(0, seq=7, stamp=12.345678901234, position=[math.pi, -1e-300, 1e300])
    w.write(sent)
    got = []
    assert wait_until(lambda: got.extend(r.take(N=10)) or got)
    assert got == [sent]
    assert got[0].position[0] == math.pi and got[0].position[1] == -1e-300


def test_qos2_delivers_500_in_order(pair) -> None:
    """qos2 (reliable, keep all) delivers every one of 500 samples, in order."""
    a, b = pair
    w, r = link(a, b, QOS2, QOS2)
    assert wait_until(lambda: publication_matched(w) == 1)
    for k in range(500):
        w.write(state(0, seq=k + 1, stamp=float(k)))
    got: list[VehicleState] = []
    assert wait_until(lambda: got.extend(r.take(N=128)) or len(got) >= 500, timeout=10)
    assert [g.seq for g in got] == list(range(1, 501))


def test_qos1_keep_last_slow_reader_gets_only_newest(pair) -> None:
    """qos1 (best effort, keep last 1): a reader that reads late finds only the newest sample."""
    a, b = pair
    w, r = link(a, b, QOS1, QOS1)
    assert wait_until(lambda: publication_matched(w) == 1)
    for k in range(50):
        w.write(state(0, seq=k + 1, stamp=float(k)))
    time.sleep(0.3)  # the slow reader
    got = r.take(N=100)
    assert [g.seq for g in got] == [50]


def test_late_joiner_gets_formation_config(pair) -> None:
    """A follower started after the leader published FormationConfig gets it (TRANSIENT_LOCAL)."""
    a, b = pair
    q = CONFIG_QOS.to_qos()
    w = DataWriter(a, Topic(a, FORMATION_CONFIG_TOPIC, FormationConfig, qos=q), qos=q)
    cfg = FormationConfig(0, 3.0, 2.0, 2.0, 15.0, 2.5, "absolute", "horizontal", 0.0, "ring")
    w.write(cfg)
    time.sleep(0.2)  # published long before the reader exists
    r = DataReader(b, Topic(b, FORMATION_CONFIG_TOPIC, FormationConfig, qos=q), qos=q)
    got = []
    assert wait_until(lambda: got.extend(r.take(N=4)) or got, timeout=5)
    assert got == [cfg]


def test_volatile_late_joiner_gets_nothing_old(pair) -> None:
    """The same late join with VOLATILE durability receives nothing: the difference is the QoS."""
    a, b = pair
    q = QOS2.to_qos()
    w = DataWriter(a, Topic(a, FORMATION_CONFIG_TOPIC, FormationConfig, qos=q), qos=q)
    w.write(FormationConfig(0, 3.0, 2.0, 2.0, 15.0, 2.5, "absolute", "horizontal", 0.0, "ring"))
    time.sleep(0.2)
    r = DataReader(b, Topic(b, FORMATION_CONFIG_TOPIC, FormationConfig, qos=q), qos=q)
    time.sleep(0.5)
    assert r.take(N=4) == []


def test_reliable_reader_best_effort_writer_is_incompatible(pair) -> None:
    """A reliable reader and a best-effort writer raise incompatible QoS and exchange nothing."""
    a, b = pair
    w, r = link(a, b, QOS1, QOS2)
    assert wait_until(lambda: requested_incompatible_qos(r)[0] >= 1)
    assert wait_until(lambda: offered_incompatible_qos(w) >= 1)
    for k in range(20):
        w.write(state(0, seq=k + 1))
    time.sleep(0.3)
    assert r.take(N=100) == []
    assert subscription_matched(r) == 0


def test_deadline_first_miss_between_d_and_2d(pair) -> None:
    """With deadline D the reader's first miss comes between D and 2 D after the last sample."""
    a, b = pair
    d = 0.2
    prof = QosProfile(reliability="reliable", history="keep_last", depth=1, deadline=d)
    w, r = link(a, b, prof, prof)
    assert wait_until(lambda: publication_matched(w) == 1)
    for k in range(10):
        if k:
            time.sleep(d / 4)
        w.write(state(0, seq=k + 1))
    last = time.monotonic()
    base = requested_deadline_missed(r)
    assert base == 0  # samples came every D/4: no miss yet
    assert wait_until(lambda: requested_deadline_missed(r) > base,
                      timeout=3 * d, step=0.002)
    elapsed = time.monotonic() - last
    assert d * 0.95 <= elapsed <= 2 * d


CFG = FormationConfig(0, 3.0, 2.0, 2.0, 15.0, 2.5, "absolute", "horizontal", 0.0, "ring")


def _snapshot(n: int, t: float, pos=None) -> SwarmSnapshot:
    p = np.arange(n * 3, dtype=float).reshape(n, 3) + 1.0 if pos is None else pos
    z = np.zeros((n, 3))
    return SwarmSnapshot(t, p, z, z, z, z, np.zeros(n, dtype=np.int8))


@pytest.fixture
def transport():
    """A lockstep DDS transport for a leader and 3 followers, in its own domain."""
    domain_id, dom = isolated_domain()
    close(dom)  # the transport makes its own Domain (own tag) on this id
    tr = DdsTransport(4, DdsSettings(QOS2, "qos2", domain_id=domain_id), CFG)
    yield tr, domain_id
    tr.close()


def test_transport_lockstep_delivers_every_tick(transport) -> None:
    """Each tick, every follower knows every other vehicle's state of that very tick."""
    tr, _ = transport
    for k in range(20):
        snap = _snapshot(4, k * 0.01)
        view = tr.exchange(snap)
        assert np.all(view.leader_fresh)
        np.testing.assert_array_equal(view.leader_position, np.tile(snap.position[0], (3, 1)))
        for i in range(3):  # follower i+1's knowledge of follower j+1
            for j in range(3):
                if i != j:
                    np.testing.assert_array_equal(view.peer_position[i, j], snap.position[j + 1])
    st = tr.statistics()
    assert st["lost"] == 0 and st["delivered_fraction"] == 1.0 and st["sample_age_p99"] == 0.0
    assert st["formation_config_received"] == 3
    assert st["sent"] == 80 and st["received"] == 20 * 3 * 3


BAD = {
    "non_finite": dict(position=[float("nan"), 0.0, 5.0]),
    "position_out_of_bounds": dict(position=[2e4, 0.0, 5.0]),
    "speed_out_of_bounds": dict(velocity=[300.0, 0.0, 0.0]),
    "stamp_in_future": dict(stamp=1e6),
    "unknown_vehicle": dict(vehicle_id=42, role=1),
    "false_leader": dict(vehicle_id=2, role=0),
    "impostor": dict(vehicle_id=3, role=1),
    "bad_role_or_mode": dict(vehicle_id=2, role=1, mode=9),
}


@pytest.mark.parametrize("reason", [*BAD, "sequence_backwards"])
def test_bad_samples_rejected_and_counted(transport, reason: str) -> None:
    """A bad sample (hostile raw writer, or a replay) is rejected, counted, never passed on."""
    tr, domain_id = transport
    hostile = participant(domain_id)
    w = DataWriter(hostile, Topic(hostile, VEHICLE_STATE_TOPIC, VehicleState, qos=QOS2.to_qos()),
                   qos=QOS2.to_qos())
    assert wait_until(lambda: publication_matched(w) >= 3)
    tr.exchange(_snapshot(4, 0.0))  # every vehicle id now belongs to its own writer
    if reason == "sequence_backwards":
        bad = state(0, seq=1, stamp=0.0, position=[99.0, 99.0, 99.0])
        tr.writers[0].write(bad)  # the leader's own writer replays an old sequence number
        expected = {reason: 3}
    else:
        kw = dict(BAD[reason])
        vid = kw.pop("vehicle_id", 0)
        bad = state(vid, seq=10_000, stamp=kw.pop("stamp", 0.0), **kw)
        w.write(bad)
        # the follower whose own id the sample carries calls it an impostor first
        expected = dict(Counter("impostor" if vid == j else reason for j in (1, 2, 3)))
    time.sleep(0.2)
    view = tr.exchange(_snapshot(4, 0.01))
    assert tr.statistics()["rejected"] == expected
    sent = _snapshot(4, 0.01).position
    np.testing.assert_array_equal(view.leader_position, np.tile(sent[0], (3, 1)))
    for i in range(3):
        for j in range(3):
            if i != j:
                np.testing.assert_array_equal(view.peer_position[i, j], sent[j + 1])
    close(hostile)


def test_silent_leader_ages_and_returns(transport) -> None:
    """A silent leader: followers keep its last state with a growing age; it returns fresh."""
    tr, _ = transport
    tr.settings = DdsSettings(QOS2, "qos2", domain_id=tr.settings.domain_id,
                              leader_silent=(0.05, 0.1))
    for k in range(15):
        view = tr.exchange(_snapshot(4, round(k * 0.01, 2)))
        if 5 <= k < 10:
            assert not view.leader_fresh.any()
            np.testing.assert_allclose(view.leader_age, k * 0.01 - 0.04)
        else:
            assert view.leader_fresh.all()


def test_default_configuration_stays_on_loopback() -> None:
    """The generated Cyclone config binds lo, disables multicast and peers only with 127.0.0.1."""
    import xml.etree.ElementTree as ET

    from skyflock.comms.config import cyclone_xml

    root = ET.fromstring(cyclone_xml("t-1"))
    dom = root.find("Domain")
    assert [i.get("name") for i in dom.iter("NetworkInterface")] == ["lo"]
    assert dom.find("General/AllowMulticast").text == "false"
    assert [p.get("address") for p in dom.iter("Peer")] == ["127.0.0.1"]
    assert dom.find("Discovery/Tag").text == "t-1"
