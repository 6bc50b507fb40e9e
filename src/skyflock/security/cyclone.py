"""DDS Security for Cyclone DDS: one identity, as a ``<Security>`` section of the
domain's XML configuration.

Every participant of that domain gets the identity. ``skyflock agent`` (one
vehicle per process) uses its own vehicle's; the in-process transport (one
participant per vehicle, one domain) uses the leader's for all: Cyclone 0.10's
access-control plugin keeps a single set of local permissions per domain
(its ``ACCESS_CONTROL_USE_ONE_PERMISSION``), and participants of one process
exchange samples locally, without a handshake, so per-vehicle identities
would protect nothing more there. The section names the builtin plugins
(``dds_security_auth``, ``dds_security_ac``, ``dds_security_crypto``: PKI-DH
authentication, permissions access control, AES-GCM crypto), found on the
library path as Cyclone's own defaults are.

The cyclonedds PyPI wheel (11.x) is built without DDS Security: it rejects a
``<Security>`` section as an unknown element. :func:`require_support` says so
in one line before anything is created.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol
from xml.sax.saxutils import escape

from ..comms.dds_errors import TransportError
from .pki import MANIFEST, Pki, identity_name

SETUP_HINT = "run 'make secure-setup' and use the binding it builds in .venv-secure"
PLUGINS = {  # section: (library, init function, finalize function)
    "Authentication": ("dds_security_auth", "init_authentication", "finalize_authentication"),
    "AccessControl": ("dds_security_ac", "init_access_control", "finalize_access_control"),
    "Cryptographic": ("dds_security_crypto", "init_crypto", "finalize_crypto"),
}


class SecurityError(TransportError):
    """DDS Security cannot be set up as asked; the message is one line."""


class SecuritySettings(Protocol):
    """What the set-up reads from a scenario's ``[dds]`` section (``scenarios.model.DdsParams``).

    Declared here so that security needs nothing from the scenarios above it.
    """

    @property
    def security(self) -> str: ...  # none | dds-security

    @property
    def pki_dir(self) -> str: ...  # with dds-security: the folder 'skyflock pki init' wrote


@dataclass(frozen=True)
class Identity:
    """Everything one participant needs to join a secured swarm (absolute paths)."""

    name: str  # e.g. "vehicle-1"
    identity_ca: Path
    certificate: Path
    private_key: Path
    permissions_ca: Path
    governance: Path
    permissions: Path

    def settings(self) -> dict[str, dict[str, Path]]:
        """Section -> {setting: file}, in the XML's element names."""
        return {
            "Authentication": {"IdentityCA": self.identity_ca,
                               "IdentityCertificate": self.certificate,
                               "PrivateKey": self.private_key},
            "AccessControl": {"Governance": self.governance,
                              "PermissionsCA": self.permissions_ca,
                              "Permissions": self.permissions},
            "Cryptographic": {},
        }


def vehicle_identity(pki_dir: str | Path, vid: int) -> Identity:
    """Vehicle ``vid``'s identity in a ``pki init`` folder; raises SecurityError if incomplete."""
    pki = Pki(Path(pki_dir).expanduser().resolve())
    name = identity_name(vid)
    ident = Identity(name, pki.ca_cert, pki.cert(name), pki.key(name), pki.ca_cert,
                     pki.governance, pki.permissions)
    for files in ident.settings().values():
        for path in files.values():
            if not path.is_file():
                raise SecurityError(
                    f"dds.pki_dir: {str(pki.root)!r} has no {path.name} for {name} "
                    f"(make it with 'skyflock pki init --out DIR --vehicles N')")
    return ident


def security_xml(ident: Identity) -> str:
    """The ``<Security>`` section of a Cyclone DDS 0.10 domain configuration."""
    parts = []
    for section, files in ident.settings().items():
        lib, init, fini = PLUGINS[section]
        body = (f'<Library path="{lib}" initFunction="{init}" finalizeFunction="{fini}"/>'
                + "".join(f"<{k}>{escape(_uri(p))}</{k}>" for k, p in files.items()))
        parts.append(f"<{section}>{body}</{section}>")
    return f"<Security>{''.join(parts)}</Security>"


def _uri(path: Path) -> str:
    return f"file:{path}"


def require_support() -> None:
    """Raise SecurityError unless the loaded Cyclone DDS library has DDS Security built in."""
    from ..comms.compat import has_security

    if not has_security():
        import cyclonedds

        version = getattr(cyclonedds, "__version__", "") or _dist_version()
        raise SecurityError(
            f"dds.security: the cyclonedds binding in use ({version}) is built without "
            f"DDS Security; {SETUP_HINT}")


def _dist_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"cyclonedds {version('cyclonedds')}"
    except PackageNotFoundError:
        return "cyclonedds, version unknown"



def vehicle_security(dds: SecuritySettings, vid: int) -> str:
    """The ``<Security>`` section vehicle ``vid`` flies with under a scenario's ``[dds]``
    (``""`` when dds.security = "none").

    Raises SecurityError when the binding has no DDS Security, the PKI lacks the
    identity, or the PKI made it read-only (a vehicle must publish its state).
    """
    if dds.security == "none":
        return ""
    require_support()
    ident = vehicle_identity(dds.pki_dir, vid)
    manifest = ident.certificate.parent / MANIFEST
    try:
        read_only = json.loads(manifest.read_text()).get("read_only", [])
    except (OSError, ValueError, AttributeError):  # a PKI made by other means: no manifest
        read_only = []
    if vid in read_only:
        raise SecurityError(f"dds.pki_dir: {ident.name} may only subscribe in this PKI "
                            f"({manifest}), but a vehicle publishes its state")
    return security_xml(ident)


def check_swarm(dds: SecuritySettings, vehicles: int) -> None:
    """Every vehicle of the swarm can fly secured (see :func:`vehicle_security`)."""
    for vid in range(vehicles):
        vehicle_security(dds, vid)
