"""The two DDS Security access-control documents, templated in Python.

*Governance* (one per swarm, OMG DDS Security 1.1 §9.4.1.2): no
unauthenticated participant may join, every participant needs a grant
(``enable_join_access_control``), discovery, liveliness and every RTPS
message are encrypted, and on every topic reads and writes are access
controlled and the data and its metadata are encrypted.

*Permissions* (§9.4.1.3): one grant per identity, matched by the subject
name of its certificate, allowing ``skyflock_*`` topics: publish and
subscribe, or subscribe only for a read-only identity. Anything a grant
does not allow is denied.

Both are XML; :mod:`skyflock.security.pki` signs them (S/MIME) with the CA.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from xml.sax.saxutils import escape

TOPICS = "skyflock_*"  # every skyflock topic (fnmatch-style, as the standard's expressions)
DOMAIN_MIN, DOMAIN_MAX = 0, 230  # every domain id Cyclone's access control accepts
PROTECTION = "ENCRYPT"  # NONE | SIGN | ENCRYPT (and the *_WITH_ORIGIN_AUTHENTICATION kinds)

_XSI = 'xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"'
_DOMAINS = (f"<domains><id_range><min>{DOMAIN_MIN}</min><max>{DOMAIN_MAX}</max>"
            "</id_range></domains>")


@dataclass(frozen=True)
class Grant:
    """What one identity may do."""

    name: str  # the grant's name, e.g. "vehicle-1"
    subject: str  # the certificate's subject name, e.g. "CN=vehicle-1,O=skyflock"
    publish: bool = True  # False: subscribe only (a read-only identity)


def governance_xml() -> str:
    """The governance document: authenticated, access-controlled, encrypted everywhere."""
    rule = (
        "<topic_rule>"
        "<topic_expression>*</topic_expression>"
        "<enable_discovery_protection>true</enable_discovery_protection>"
        "<enable_liveliness_protection>true</enable_liveliness_protection>"
        "<enable_read_access_control>true</enable_read_access_control>"
        "<enable_write_access_control>true</enable_write_access_control>"
        f"<metadata_protection_kind>{PROTECTION}</metadata_protection_kind>"
        f"<data_protection_kind>{PROTECTION}</data_protection_kind>"
        "</topic_rule>"
    )
    return _pretty(
        f'<dds {_XSI} xsi:noNamespaceSchemaLocation="omg_shared_ca_governance.xsd">'
        "<domain_access_rules><domain_rule>"
        f"{_DOMAINS}"
        "<allow_unauthenticated_participants>false</allow_unauthenticated_participants>"
        "<enable_join_access_control>true</enable_join_access_control>"
        f"<discovery_protection_kind>{PROTECTION}</discovery_protection_kind>"
        f"<liveliness_protection_kind>{PROTECTION}</liveliness_protection_kind>"
        f"<rtps_protection_kind>{PROTECTION}</rtps_protection_kind>"
        f"<topic_access_rules>{rule}</topic_access_rules>"
        "</domain_rule></domain_access_rules></dds>"
    )


def permissions_xml(grants: Sequence[Grant], not_before: datetime, not_after: datetime) -> str:
    """The permissions document: one grant per identity, valid in [not_before, not_after] (UTC)."""
    topics = f"<topics><topic>{escape(TOPICS)}</topic></topics>"
    body = []
    for g in grants:
        allowed = f"<subscribe>{topics}</subscribe>"
        if g.publish:
            allowed = f"<publish>{topics}</publish>" + allowed
        body.append(
            f'<grant name="{escape(g.name)}">'
            f"<subject_name>{escape(g.subject)}</subject_name>"
            f"<validity><not_before>{_stamp(not_before)}</not_before>"
            f"<not_after>{_stamp(not_after)}</not_after></validity>"
            f"<allow_rule>{_DOMAINS}{allowed}</allow_rule>"
            "<default>DENY</default>"
            "</grant>"
        )
    return _pretty(
        f'<dds {_XSI} xsi:noNamespaceSchemaLocation="omg_shared_ca_permissions.xsd">'
        f"<permissions>{''.join(body)}</permissions></dds>"
    )


def _stamp(t: datetime) -> str:
    """The documents' dateTime form, UTC without offset: 2025-01-31T12:00:00."""
    return t.strftime("%Y-%m-%dT%H:%M:%S")


def _pretty(xml: str) -> str:
    """An XML declaration and two-space indentation, so the signed text reads well."""
    from xml.dom import minidom

    text = minidom.parseString(xml).toprettyxml(indent="  ", encoding="UTF-8").decode("utf-8")
    return "\n".join(line for line in text.splitlines() if line.strip()) + "\n"
