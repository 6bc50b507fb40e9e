"""Cyclone DDS configuration: loopback only by default.

The default binds the loopback interface, disables multicast and lists
127.0.0.1 as the only unicast peer, so discovery and data never leave the
machine. A discovery tag isolates concurrent runs on one machine. For a real
multi-host deployment pass ``--interface NAME`` (peers then come from
``peers``), or a complete XML of your own with ``xml``.
"""

from __future__ import annotations

import os
import secrets
import socket
from xml.sax.saxutils import escape


def cyclone_xml(
    tag: str | None = None, interface: str = "lo", peers: tuple[str, ...] | None = None,
    max_participants: int = 120, multicast: bool | None = None, extra_internal: str = "",
    security: str = "",
) -> str:
    """A <CycloneDDS> document for ``Domain(domain_id, xml)``.

    On ``lo`` (the default): multicast off, the only peer 127.0.0.1. On any
    other interface, an explicit multi-host choice, discovery uses multicast
    on that interface unless ``peers`` are given. ``security`` is a
    ``<Security>`` section (``skyflock.security.cyclone.security_xml``): DDS
    Security for every participant of the domain.
    """
    local = interface == "lo"
    if peers is None:
        peers = ("127.0.0.1",) if local else ()
    if multicast is None:
        multicast = not local and not peers
    peer_xml = "".join(f'<Peer address="{escape(p)}"/>' for p in peers)
    tag_xml = f"<Tag>{escape(tag)}</Tag>" if tag else ""
    internal = f"<Internal>{extra_internal}</Internal>" if extra_internal else ""
    return (
        '<CycloneDDS><Domain id="any"><General><Interfaces>'
        f'<NetworkInterface name="{escape(interface)}"/></Interfaces>'
        f"<AllowMulticast>{'true' if multicast else 'false'}</AllowMulticast></General>"
        # SPDP every second (Cyclone's default: 30 s): a participant whose first
        # announcements were lost, or that restarted, is found again within a second
        "<Discovery><ParticipantIndex>auto</ParticipantIndex><SPDPInterval>1s</SPDPInterval>"
        f"<MaxAutoParticipantIndex>{int(max_participants)}</MaxAutoParticipantIndex>"
        f"{'<Peers>' + peer_xml + '</Peers>' if peer_xml else ''}{tag_xml}</Discovery>"
        f"{internal}{security}</Domain></CycloneDDS>"
    )


def interfaces() -> list[str]:
    """The names of the network interfaces here (in this network namespace), sorted."""
    try:
        return sorted(name for _, name in socket.if_nameindex())
    except OSError:
        return []


def check_interface(name: str, option: str = "--interface") -> None:
    """Raise TransportError (one line naming ``option``) unless ``name`` is an interface here:
    before Cyclone sees it, which would print its own log line and a "Non specific error"."""
    names = interfaces()
    if names and name not in names:
        from .dds_errors import TransportError

        raise TransportError(f"{option}: must be a network interface of this machine: "
                             f"{', '.join(names)} (got {name!r})")


def new_tag() -> str:
    """A discovery tag unique to this run."""
    return f"skyflock-{os.getpid()}-{secrets.token_hex(4)}"


def load_xml(path: str) -> str | None:
    """The XML of ``dds.config_file`` (None when empty); raises TransportError when unreadable."""
    if not path:
        return None
    from .dds_errors import TransportError

    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read()
    except OSError as exc:
        raise TransportError(f"dds.config_file: cannot read {path!r} ({exc.strerror})") from None


def loss_internal(fraction: float) -> str:
    """Cyclone's own packet-drop test option: each outgoing packet lost with this probability."""
    permille = round(1000 * fraction)
    return f"<Test><XmitLossiness>{permille}</XmitLossiness></Test>" if permille else ""


# A reliable writer blocks (up to max_blocking_time) once its unacknowledged data reaches
# the writer-history high watermark, which Cyclone starts at 30 kB (WhcHighInit) and adapts
# up to 500 kB (WhcHigh). With 10 % packet loss, agents' qos2 writes then timed out (15 to
# 18 per 20 s run of paper-fig6); with 2 MB fixed (10,000 VehicleState samples) none did.
WRITER_CACHE = ("<Watermarks><WhcHigh>2MB</WhcHigh><WhcHighInit>2MB</WhcHighInit>"
                "<WhcAdaptive>false</WhcAdaptive></Watermarks>")

