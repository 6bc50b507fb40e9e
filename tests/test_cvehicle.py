"""comms.cvehicle: VehicleState through Cyclone's C API, against the binding and against idlc.

The C path and cyclonedds-python's own VehicleState run in two processes
(tests/cvehicle_peer.py is the C side) on one loopback-only domain of the
test's own; the samples must cross byte for byte, both ways, dispose notices
included. The marshalling ops must be what Cyclone's IDL compiler generates for
``cvehicle.IDL``.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cvehicle_peer import cvehicle_rows
from cyclonedds.core import InstanceState
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from ddsutil import fresh_domain_id, wait_until

from skyflock.comms import cvehicle as cv
from skyflock.comms.codec import VEHICLE_DTYPE, take_vehicle_batch, write_vehicle_state
from skyflock.comms.compat import publication_matched
from skyflock.comms.config import cyclone_xml, new_tag
from skyflock.comms.messages import VEHICLE_STATE_TOPIC, VehicleState
from skyflock.comms.qos import QOS2

HERE = Path(__file__).resolve().parent
BODY = 138  # bytes of the XCDR1 body: the C struct up to its trailing padding
N = 9


def _peer(role: str, domain_id: int, tag: str, n: int) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(HERE / "cvehicle_peer.py"), role,
                             str(domain_id), tag, str(n)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)


def _serialized(rows: np.ndarray) -> list[bytes]:
    """What the binding puts on the wire for these C rows: XCDR1 LE header, body, 2 pad bytes."""
    return [b"\x00\x01\x00\x00" + r.tobytes()[:BODY] + b"\0\0" for r in rows]


def _payload(sample: bytes) -> tuple[bytes, bytes]:
    """(encapsulation id, body): the header's options differ by writer, legitimately: Cyclone's
    C serializer puts the padding count (2) in their low bits, as XTypes 1.3 7.4.3.6 says; the
    binding leaves them 0. Readers, ours included, look at the id only."""
    return sample[:2], sample[4:4 + BODY]


def _binding_side(endpoint: type, role: str):
    """A fresh loopback domain, a binding participant with a VehicleState ``endpoint`` on it
    (qos2), and the C peer in ``role``."""
    domain_id, tag = fresh_domain_id(), new_tag()
    dom = Domain(domain_id, cyclone_xml(tag))
    dp = DomainParticipant(domain_id)
    qos = QOS2.to_qos()
    ep = endpoint(dp, Topic(dp, VEHICLE_STATE_TOPIC, VehicleState, qos=qos), qos=qos)
    return dom, dp, ep, _peer(role, domain_id, tag, N)


def test_c_writer_to_binding_reader_byte_for_byte() -> None:
    dom, dp, reader, peer = _binding_side(DataReader, "write")
    rows, notices = [], []

    def take() -> bool:
        batch = take_vehicle_batch(reader, 64)
        rows.extend(batch.rows)
        notices.extend(batch.others)
        return len(rows) >= N

    try:
        assert peer.stdout.readline().strip() == "written"
        assert wait_until(take, timeout=10, step=0.01), len(rows)
        peer.stdin.write("dispose\n")
        peer.stdin.flush()
        assert wait_until(lambda: take() and notices, timeout=10, step=0.01)
    finally:
        peer.stdin.close()
        peer.wait(30)
    assert peer.returncode == 0
    sent = cvehicle_rows(N)
    assert [_payload(r.tobytes()) for r in rows] == [_payload(s) for s in _serialized(sent)]
    assert {r.tobytes()[2:4] for r in rows} == {b"\x00\x02"}  # the padding count, 2 bytes
    got = np.array(rows, VEHICLE_DTYPE)
    assert np.array_equal(got["values"], sent["values"], equal_nan=True)
    assert got["vehicle_id"].tolist() == sent["vehicle_id"].tolist()
    for name in ("seq", "role", "mode"):
        assert got[name].tolist() == sent[name].tolist()
    (notice,) = notices
    assert not notice.sample_info.valid_data
    assert notice.sample_info.instance_state == InstanceState.NotAliveDisposed
    assert notice.key_sample.vehicle_id == 3
    del dp, dom


def test_binding_writer_to_c_reader_byte_for_byte() -> None:
    dom, dp, writer, peer = _binding_side(DataWriter, "read")
    try:
        assert wait_until(lambda: publication_matched(writer) > 0, timeout=20)
        sent = cvehicle_rows(N)
        wire = _serialized(sent)
        for k, data in enumerate(wire):
            if k % 2:  # the agents' path: ready bytes
                write_vehicle_state(writer, data)
            else:  # the library's: a VehicleState object
                writer.write(VehicleState.deserialize(data))
        assert peer.stdout.readline().strip() == "taken"
        writer.dispose(VehicleState.deserialize(wire[3]))
        out, _ = peer.communicate(timeout=30)
    finally:
        peer.kill()
    got = json.loads(out.strip().splitlines()[-1])
    valid = [g for g in got if g["valid"]]
    assert [bytes.fromhex(g["hex"])[:BODY] for g in valid] == [r.tobytes()[:BODY] for r in sent]
    (notice,) = [g for g in got if not g["valid"]]
    assert notice["id"] == int(sent["vehicle_id"][3])
    assert notice["instance_state"] == 32  # DDS_NOT_ALIVE_DISPOSED_INSTANCE_STATE
    del dp, dom


def test_c_reader_takes_in_batches_of_its_capacity() -> None:
    """One process, two participants: a take returns at most ``capacity`` rows, in order."""
    domain_id, tag = fresh_domain_id(), new_tag()
    dom = Domain(domain_id, cyclone_xml(tag))
    pa, pb = DomainParticipant(domain_id), DomainParticipant(domain_id)
    qos = QOS2.to_qos()
    w = cv.CVehicleWriter(cv.CVehicleTopic(pa, "cvehicle_batches", qos), qos)
    r = cv.CVehicleReader(cv.CVehicleTopic(pb, "cvehicle_batches", qos), qos, capacity=4)
    try:
        assert wait_until(lambda: w.matched() and r.matched(), timeout=10)
        sent = cvehicle_rows(10)
        w.write(sent)
        got: list[bytes] = []
        sizes = []

        def take() -> bool:
            if r.wait(100_000_000):
                n = r.take()
                sizes.append(n)
                got.extend(r.rows[k].tobytes()[:BODY] for k in range(n) if r.infos["valid_data"][k])
            return len(got) >= 10

        assert wait_until(take, timeout=10)
        assert max(sizes) == 4 and got == [s.tobytes()[:BODY] for s in sent]
        assert not r.wait(50_000_000) and r.take() == 0  # nothing left, nothing invented
    finally:
        cv.close(w, r)
        del pa, pb, dom


def test_c_endpoints_in_partitions_statuses_notices_and_writer_identity() -> None:
    """What the agents use: endpoints in partitions (only the matching one hears), a batch
    of everything unread past the capacity, the statuses a poll reports (matches, deadline
    misses, counted as Cyclone counts them), an unregister's notice, and the writer's
    participant."""
    from cyclonedds.core import Policy, Qos
    from cyclonedds.pub import Publisher
    from cyclonedds.sub import Subscriber

    from skyflock.comms.qos import QosProfile

    domain_id, tag = fresh_domain_id(), new_tag()
    dom = Domain(domain_id, cyclone_xml(tag))
    pa, pb = DomainParticipant(domain_id), DomainParticipant(domain_id)
    qos = QosProfile(deadline=0.05).to_qos()  # reliable, keep-all
    ta, tb = (cv.CVehicleTopic(p, "cvehicle_agents", qos) for p in (pa, pb))
    pub = Publisher(pa, qos=Qos(Policy.Partition(["cell/1"])))
    here, there = (Subscriber(pb, qos=Qos(Policy.Partition([c]))) for c in ("cell/1", "cell/2"))
    w = cv.CVehicleWriter(ta, qos, parent=pub)
    r = cv.CVehicleReader(tb, qos, capacity=4, parent=here)
    other = cv.CVehicleReader(tb, qos, parent=there)
    try:
        polled: dict = {}  # a poll reports the match (reading the status itself clears it)
        assert wait_until(lambda: polled.update(r.statuses()) or "matched" in polled, timeout=10)
        assert polled["matched"].current_count == 1 and w.matched() == 1
        assert other.matched() == 0
        sent = cvehicle_rows(10)
        sent["vehicle_id"] = 7  # one instance, ten samples
        w.write(sent)
        got: list[cv.Take] = []
        assert wait_until(lambda: got.append(r.batch()) or sum(len(g.rows) for g in got) >= 10,
                          timeout=10)
        rows = np.concatenate([g.rows for g in got])
        # past the capacity of 4, in order (the struct's padding is not on the wire)
        assert [x.tobytes()[:BODY] for x in rows] == [s.tobytes()[:BODY] for s in sent]
        writers = set(np.concatenate([g.writers for g in got]).tolist())
        (handle,) = writers
        assert r.participant_of(handle) == bytes(pa.guid.bytes)
        assert r.participant_of(12345) is None
        assert other.batch().rows.size == 0
        changes: list[int] = []  # no sample for 50 ms: a miss, as each poll reports them

        def polled_misses() -> bool:
            for kind, st in r.statuses():
                assert kind == "deadline_missed"
                changes.append(st.total_count_change)
            return sum(changes) >= 2

        assert wait_until(polled_misses, timeout=10)
        w.unregister(7)  # the writer's default lifecycle disposes what it unregisters
        notices: list[int] = []
        assert wait_until(lambda: notices.extend(r.batch().notices.tolist()) or notices,
                          timeout=10)
        assert [cv.INSTANCE_STATES[s] for s in notices] == ["disposed"]
        time.sleep(0.2)  # no deadline is due from a disposed instance: the count stops
        polled_misses()
        assert r.deadline_missed() == sum(changes)  # every miss, counted once by the polls
    finally:
        cv.close(w, r, other)
        del pub, here, there, pa, pb, dom


def test_bad_arguments_are_one_line_errors() -> None:
    domain_id = fresh_domain_id()
    dom = Domain(domain_id, cyclone_xml(new_tag()))
    dp = DomainParticipant(domain_id)
    topic = cv.CVehicleTopic(dp, "cvehicle_errors")
    with pytest.raises(ValueError, match="capacity: must be at least 1, got 0"):
        cv.CVehicleReader(topic, capacity=0)
    w = cv.CVehicleWriter(topic)
    with pytest.raises(ValueError, match="rows: a C-contiguous VEHICLE_C_DTYPE array"):
        w.write(np.zeros(2, VEHICLE_DTYPE))
    with pytest.raises(ValueError, match="rows: a C-contiguous"):
        w.write(cvehicle_rows(4)[::2])
    cv.close(w)
    del dp, dom


def test_the_c_struct_is_the_established_one() -> None:
    """The C struct derived from the declaration: the rows benchmarks and peers exchange."""
    established = np.dtype([
        ("vehicle_id", "<i4"), ("seq", "<u4"), ("stamp", "<f8"), ("values", "<f8", (15,)),
        ("role", "i1"), ("mode", "i1"),
    ], align=True)
    assert established == cv.VEHICLE_C_DTYPE
    assert (cv.VEHICLE_C_DTYPE.itemsize, cv.VEHICLE_C_DTYPE.alignment) == (144, 8)
    assert cv._flagset() == cv._FIXED_KEY | cv._FIXED_KEY_XCDR2 | cv._FIXED_SIZE


@pytest.mark.skipif(not (shutil.which("idlc") and shutil.which("cc")),
                    reason="needs Cyclone's idlc (make interop-deps: cyclonedds-dev) and cc")
def test_ops_are_what_idlc_generates(tmp_path: Path) -> None:
    (tmp_path / "vs.idl").write_text(cv.IDL)
    subprocess.run(["idlc", "vs.idl"], cwd=tmp_path, check=True, capture_output=True)
    (tmp_path / "main.c").write_text(r'''
#include <stdio.h>
#include "vs.h"
int main (void) {
  const dds_topic_descriptor_t *d = &skyflock_VehicleState_desc;
  unsigned kof = d->m_keys[0].m_offset, n = kof + 1 + (d->m_ops[kof] & 0xffff);
  printf ("%u %u %u %u %u %u %s\n", d->m_size, d->m_align, d->m_flagset, d->m_nkeys,
          d->m_nops, kof, d->m_typename);
  for (unsigned i = 0; i < n; i++) printf ("%u ", d->m_ops[i]);
  printf ("\n");
  return 0;
}
''')
    subprocess.run(["cc", "-o", "desc", "main.c", "vs.c"], cwd=tmp_path, check=True,
                   capture_output=True)
    head, ops = subprocess.run([str(tmp_path / "desc")], check=True, capture_output=True,
                               text=True).stdout.splitlines()
    size, align, flags, nkeys, nops, kof, name = head.split()
    ours, our_nops, our_kof = cv.vehicle_ops()
    topic_flags = cv._FIXED_KEY | cv._FIXED_KEY_XCDR2 | cv._FIXED_SIZE
    assert [int(x) for x in ops.split()] == ours
    assert (int(nops), int(kof), int(nkeys), name) == (our_nops, our_kof, 1, cv.TYPE_NAME)
    assert (int(size), int(align)) == (cv.VEHICLE_C_DTYPE.itemsize, cv.VEHICLE_C_DTYPE.alignment)
    assert int(flags) & ~(1 << 6) == topic_flags  # all but the XTypes metadata we do not carry
