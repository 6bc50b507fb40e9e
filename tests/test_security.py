"""DDS Security (docs/security.md): ``skyflock pki init`` and secured Cyclone DDS.

The ``pki init`` and scenario-rule tests run with any binding. The rest need a
cyclonedds binding built with DDS Security (``make secure-setup``; ``make
test-secure`` runs this file there): real participants in separate processes
(tests/secure_peer.py), real ``skyflock`` processes, no mocks. Every test has
its own domain id and discovery tag, on loopback; the wire test captures in a
network namespace of its own (root, ``unshare -n``), run as a driver:
``python tests/test_security.py capture ...``.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import socket
import stat
import struct
import subprocess
import sys
import threading
from pathlib import Path
from xml.dom import minidom

import pytest

HERE = Path(__file__).resolve().parent
PEER = HERE / "secure_peer.py"
CMD = [sys.executable, "-m", "skyflock"]
RESULT = "RESULT "
MARKER = 4711.0815  # a position no real flight writes: its bytes are looked for on the wire


def _has_security() -> bool:
    from skyflock.comms.compat import has_security

    return has_security()


needs_openssl = pytest.mark.skipif(shutil.which("openssl") is None, reason="no openssl command")
needs_security = pytest.mark.skipif(
    not _has_security(), reason="this cyclonedds binding is built without DDS Security (the "
    "PyPI 11.x wheel): 'make test-secure' runs these tests with the one 'make secure-setup' builds")


def _skyflock(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([*CMD, *args], capture_output=True, text=True, timeout=timeout,
                          check=False)


def _openssl(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["openssl", *args], capture_output=True, text=True, timeout=60,
                          check=False)


@pytest.fixture(scope="module")
def pki(tmp_path_factory) -> Path:
    """vehicle-0 .. vehicle-2, vehicle-2 read-only, made by the command line."""
    out = tmp_path_factory.mktemp("pki") / "swarm"
    if shutil.which("openssl") is None:
        pytest.skip("no openssl command")
    p = _skyflock("pki", "init", "--out", str(out), "--vehicles", "3", "--read-only", "2")
    assert p.returncode == 0, p.stderr
    return out


@pytest.fixture(scope="module")
def other_pki(tmp_path_factory) -> Path:
    """A second, unrelated CA with the same identity names."""
    out = tmp_path_factory.mktemp("pki") / "intruder"
    if shutil.which("openssl") is None:
        pytest.skip("no openssl command")
    assert _skyflock("pki", "init", "--out", str(out), "--vehicles", "3").returncode == 0
    return out


# -- pki init (any binding) ---------------------------------------------------------------------


def _texts(doc: minidom.Document, tag: str) -> list[str]:
    return [e.firstChild.data for e in doc.getElementsByTagName(tag)]


@needs_openssl
def test_pki_documents_are_signed_by_the_ca_and_say_what_they_should(pki: Path,
                                                                      other_pki: Path) -> None:
    """Governance and permissions verify against our CA (not another), and state the policy."""
    docs = {}
    for name in ("governance", "permissions"):
        p = _openssl("smime", "-verify", "-text", "-in", str(pki / f"{name}.p7s"), "-CAfile",
                     str(pki / "ca.pem"))  # -text: the signed part is text/plain, as Cyclone wants
        assert p.returncode == 0, p.stderr
        docs[name] = minidom.parseString(p.stdout)
        assert p.stdout.strip() == (pki / f"{name}.xml").read_text().strip()
        wrong = _openssl("smime", "-verify", "-in", str(pki / f"{name}.p7s"), "-CAfile",
                         str(other_pki / "ca.pem"))
        assert wrong.returncode != 0
    g = docs["governance"]
    assert _texts(g, "allow_unauthenticated_participants") == ["false"]
    assert _texts(g, "enable_join_access_control") == ["true"]
    for kind in ("discovery_protection_kind", "liveliness_protection_kind", "rtps_protection_kind",
                 "metadata_protection_kind", "data_protection_kind"):
        assert _texts(g, kind) == ["ENCRYPT"], kind
    assert _texts(g, "topic_expression") == ["*"]
    grants = docs["permissions"].getElementsByTagName("grant")
    assert [gr.getAttribute("name") for gr in grants] == ["vehicle-0", "vehicle-1", "vehicle-2"]
    for k, gr in enumerate(grants):
        subject = _openssl("x509", "-in", str(pki / f"vehicle-{k}.pem"), "-noout", "-subject",
                           "-nameopt", "RFC2253").stdout.strip().removeprefix("subject=")
        assert _texts(gr, "subject_name") == [subject]
        assert _openssl("verify", "-CAfile", str(pki / "ca.pem"),
                        str(pki / f"vehicle-{k}.pem")).returncode == 0
        assert _openssl("verify", "-CAfile", str(other_pki / "ca.pem"),
                        str(pki / f"vehicle-{k}.pem")).returncode != 0
        assert stat.S_IMODE(os.stat(pki / f"vehicle-{k}.key").st_mode) == 0o600
        publishes = bool(gr.getElementsByTagName("publish"))
        assert publishes == (k != 2), f"vehicle-{k}"
        assert _texts(gr, "topic") == ["skyflock_*"] * (2 if publishes else 1)
        assert _texts(gr, "default") == ["DENY"]


@needs_openssl
def test_a_tampered_document_no_longer_verifies(pki: Path, tmp_path: Path) -> None:
    """One changed character in the signed permissions breaks the signature."""
    text = (pki / "permissions.p7s").read_text()
    forged = tmp_path / "permissions.p7s"
    forged.write_text(text.replace("<default>DENY</default>", "<default>ALLOW</default>", 1))
    assert forged.read_text() != text
    p = _openssl("smime", "-verify", "-in", str(forged), "-CAfile", str(pki / "ca.pem"))
    assert p.returncode != 0


@pytest.mark.parametrize("args, field", [
    (["--vehicles", "0"], "--vehicles: must be an integer in [1, 1000] (got 0)"),
    (["--vehicles", "1001"], "--vehicles: must be an integer in [1, 1000]"),
    (["--vehicles", "3", "--days", "0"], "--days: must be an integer in [1, 36500] (got 0)"),
    (["--vehicles", "3", "--read-only", "3"], "--read-only: must be vehicle ids in [0, 2] (got 3)"),
    (["--vehicles", "3", "--read-only", "1,x"], "--read-only: must be comma-separated vehicle ids"),
    (["--vehicles", "two"], "argument --vehicles: invalid int value"),
])
def test_pki_init_bad_arguments_are_one_line(tmp_path: Path, args: list[str], field: str) -> None:
    """Bad arguments: one line naming the field and its range, exit 2, nothing written."""
    out = tmp_path / "p"
    p = _skyflock("pki", "init", "--out", str(out), *args)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"skyflock: error: {field}"), p.stderr
    assert not out.exists()


@needs_openssl
def test_pki_init_never_overwrites(pki: Path) -> None:
    """A folder that holds files (a CA) is refused, and left as it was."""
    before = {f.name: f.read_bytes() for f in pki.iterdir()}
    p = _skyflock("pki", "init", "--out", str(pki), "--vehicles", "2")
    assert p.returncode == 2 and "not an empty folder" in p.stderr
    assert {f.name: f.read_bytes() for f in pki.iterdir()} == before


@pytest.mark.parametrize("overrides, message", [
    (["dds.security='dds-security'"], "dds.pki_dir: must name the folder"),
    (["dds.security='dds-security'", "dds.pki_dir='p'", "dds.domain_id=231"],
     "dds.domain_id: must be an integer in [0, 230] with dds.security"),
    (["dds.security='dds-security'", "dds.pki_dir='p'", "dds.config_file='c.xml'"],
     "dds.config_file: cannot be combined with dds.security"),
    (["dds.security='dds-security'", "dds.pki_dir='p'", "dds.neighbourhood='cells'"],
     "dds.neighbourhood: must be 'all' with dds.security"),
    (["dds.security='tls'"], "dds.security: must be one of 'none', 'dds-security'"),
])
def test_security_keys_are_checked(overrides: list[str], message: str) -> None:
    """The scenario keys: every inconsistent combination is one ScenarioError line."""
    from skyflock.scenarios import ScenarioError, load

    with pytest.raises(ScenarioError, match="^" + message.replace("[", r"\[").replace("]", r"\]")):
        load("paper-fig6", overrides)


@pytest.mark.skipif(_has_security(), reason="this binding has DDS Security; the message is for "
                    "one without it (the plain .venv's PyPI wheel)")
@pytest.mark.parametrize("command", [["run", "paper-fig5"], ["agent", "paper-fig6", "--id", "1"],
                                     ["launch", "paper-fig6"]])
def test_security_without_the_secure_binding_is_one_line(pki: Path, command: list[str]) -> None:
    """On the PyPI wheel, asking for DDS Security is one line naming 'make secure-setup'."""
    p = _skyflock(*command, "--set", "dds.security=dds-security", "--set", f"dds.pki_dir={pki}",
                  "--set", "duration=1")
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1, p.stderr
    assert "built without DDS Security" in lines[0] and "make secure-setup" in lines[0]


# -- secured participants (a binding with DDS Security) ----------------------------------------


def _pair(a: list[str], b: list[str], seconds: float = 4.0) -> tuple[dict, dict]:
    """Run two secure_peer processes side by side in one fresh domain; their reports."""
    from ddsutil import fresh_domain_id

    from skyflock.comms.config import new_tag

    common = [str(fresh_domain_id()), new_tag(), str(seconds)]
    procs = [subprocess.Popen([sys.executable, str(PEER), *common, *args], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for args in (a, b)]
    out = []
    for p in procs:
        stdout, stderr = p.communicate(timeout=seconds + 30)
        assert p.returncode == 0, stderr
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out[0], out[1]


@needs_security
def test_two_authorised_vehicles_exchange_states(pki: Path) -> None:
    """vehicle-0 and vehicle-1 of one PKI exchange VehicleState both ways, values intact."""
    a, b = _pair(["0", str(pki), str(MARKER)], ["1", str(pki), str(MARKER)])
    assert a["participant"] == b["participant"] == a["writer"] == b["writer"] == "ok"
    assert a["received"].get("1", 0) > 100 and b["received"].get("0", 0) > 100, (a, b)
    assert b["positions"][0] == [MARKER, -MARKER, 2 * MARKER]


@needs_security
@pytest.mark.parametrize("case", ["no security", "another CA", "read-only"])
def test_unauthorised_participants_are_refused(pki: Path, other_pki: Path, case: str) -> None:
    """No security, or another CA's certificate: 0 samples either way; read-only: reads only."""
    intruder = {"no security": ["1", "-"], "another CA": ["1", str(other_pki)],
                "read-only": ["2", str(pki)]}[case]
    vehicle, other = _pair(["0", str(pki)], intruder)
    assert vehicle["writer"] == "ok" and vehicle["sent"] > 100
    assert vehicle["received"] == {}, f"{case}: the vehicle heard {vehicle['received']}"
    if case == "read-only":
        assert other["writer"].startswith("refused: [DDS_RETCODE_NOT_ALLOWED_BY_SECURITY]")
        assert other["sent"] == 0
        assert other["received"].get("0", 0) > 100, other
    else:
        assert other["writer"] == "ok" and other["sent"] > 100
        assert other["received"] == {}, f"{case}: it heard {other['received']}"


@needs_security
@pytest.mark.parametrize("security", ["dds-security", "none"])
def test_no_plaintext_state_on_the_wire(pki: Path, security: str) -> None:
    """A capture of lo in a private namespace: the marker's bytes only without DDS Security."""
    from ddsutil import in_private_netns, netns_ok

    if not netns_ok():
        pytest.skip("needs root and 'unshare -n' for a private network namespace to capture in")
    cmd = in_private_netns([sys.executable, str(Path(__file__).resolve()), "capture",
                            str(pki) if security != "none" else "-"])
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=90, check=False,
                       env={**os.environ, "PYTHONPATH": str(HERE)})
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith(RESULT)]
    assert p.returncode == 0 and lines, p.stdout + p.stderr
    res = json.loads(lines[-1][len(RESULT):])
    assert res["interfaces"] == ["lo"]
    assert res["receiver"]["received"].get("0", 0) > 100, res["receiver"]  # data did flow
    assert res["packets"] > 100
    if security == "none":
        assert res["marker_hits"] > 100 and res["topic_name_hits"] > 0, res
    else:
        assert res["marker_hits"] == 0, res
        assert res["topic_name_hits"] == 0, res  # discovery of endpoints is encrypted too


@needs_security
def test_secured_launch_flies(pki: Path, tmp_path: Path) -> None:
    """skyflock launch with dds.security: leader and follower (own processes, own identities)."""
    out = tmp_path / "o"
    p = _skyflock("launch", "paper-fig6", "--out", str(out), "--no-plots", "--set", "followers=1",
                  "--set", "duration=4", "--set", "dds.security=dds-security",
                  "--set", f"dds.pki_dir={pki}", timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "completed"
    link = m["comms"]["links"]["0->1"]  # 100 Hz for 4 s; the handshake may eat the first ones
    assert link["received"] >= 0.5 * 100 * 4 and link["lost"] == 0, link
    assert m["comms"]["rejected"] == {}


@needs_security
def test_secured_in_process_run_and_a_read_only_vehicle(pki: Path, tmp_path: Path) -> None:
    """In one process (leader's identity) the formation forms; a read-only vehicle cannot fly."""
    p = _skyflock("run", "paper-fig3", "--out", str(tmp_path / "o"), "--no-plots", "--set",
                  "transport=dds", "--set", "duration=4", "--set", "dds.security=dds-security",
                  "--set", f"dds.pki_dir={pki}")
    assert p.returncode == 0, p.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["comms"]["transport"] == "dds" and m["comms"]["delivered_fraction"] == 1.0
    assert m["formation_radius_error_final"] < 0.05 * 3.0
    p = _skyflock("agent", "paper-fig6", "--id", "2", "--out", str(tmp_path / "a"), "--set",
                  "followers=2", "--set", "dds.security=dds-security", "--set",
                  f"dds.pki_dir={pki}")
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and "vehicle-2 may only subscribe" in lines[0]


# -- the capture driver (inside the test's own network namespace) ------------------------------


def _capture(pki: str) -> dict:
    """Two peers (vehicle 0 writes the marker, vehicle 1 reads) while an AF_PACKET socket
    records every frame on lo; what the frames contain."""
    sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(0x0003))  # ETH_P_ALL
    sock.bind(("lo", 0))
    sock.settimeout(0.2)
    frames: list[bytes] = []
    stop = threading.Event()

    def pump() -> None:
        while not stop.is_set():
            with contextlib.suppress(TimeoutError):
                frames.append(sock.recv(65535))

    t = threading.Thread(target=pump, daemon=True)
    t.start()
    try:
        sender, receiver = _pair(["0", pki, str(MARKER)], ["1", pki, str(MARKER)], seconds=5.0)
    finally:
        stop.set()
        t.join(5)
        sock.close()
    wire = b"".join(frames)
    marks = (struct.pack("<d", MARKER), struct.pack(">d", MARKER))
    return {
        "packets": len(frames), "bytes": len(wire),
        "marker_hits": sum(wire.count(m) for m in marks),
        "topic_name_hits": wire.count(b"skyflock_vehicle_state"),
        "subject_hits": wire.count(b"vehicle-0"),
        "sender": sender, "receiver": receiver,
        "interfaces": sorted(name for _, name in socket.if_nameindex()),
    }


if __name__ == "__main__":
    if sys.argv[1:2] == ["capture"]:
        print(RESULT + json.dumps(_capture(sys.argv[2])), flush=True)
    else:
        sys.exit(f"usage: {sys.argv[0]} capture PKI_DIR|-")
