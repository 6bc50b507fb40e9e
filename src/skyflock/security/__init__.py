"""OMG DDS Security 1.1 for skyflock: authentication, access control, encryption.

:mod:`.pki` makes a CA, one identity per vehicle and the signed governance and
permissions documents (``skyflock pki init``); :mod:`.documents` writes those
two documents; :mod:`.cyclone` turns an identity into Cyclone DDS configuration
(``dds.security = "dds-security"``, ``dds.pki_dir``).
"""

from .cyclone import (
    Identity,
    SecurityError,
    SecuritySettings,
    check_swarm,
    security_xml,
    vehicle_security,
)
from .pki import PkiError, PkiParams, init_pki

__all__ = ["Identity", "PkiError", "PkiParams", "SecurityError", "SecuritySettings",
           "check_swarm", "init_pki", "security_xml", "vehicle_security"]
