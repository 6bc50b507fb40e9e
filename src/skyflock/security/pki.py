"""``skyflock pki init``: a certificate authority, one identity per vehicle, and the
signed governance and permissions documents, all made with the ``openssl`` command.

Layout of the folder it writes (every file PEM or S/MIME text)::

    ca.pem, ca.key              the CA (self-signed), identity CA and permissions CA at once
    vehicle-K.pem, vehicle-K.key  vehicle K's identity certificate (signed by the CA) and key
    governance.xml/.p7s         the governance document, and the same signed by the CA
    permissions.xml/.p7s        the permissions document (one grant per vehicle), signed
    pki.json                    what was made: vehicles, read-only ids, validity

Keys are ECDSA P-256 (prime256v1, one of the two kinds the builtin
authentication plugin accepts), unencrypted, readable by the owner only.
A vehicle needs ``ca.pem``, its own certificate and key and the two ``.p7s``
documents; ``ca.key`` signs and should be kept away from the vehicles in a
real deployment.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path

from .documents import Grant, governance_xml, permissions_xml

VEHICLES_MAX = 1000  # identities one `pki init` makes at most
DAYS_MAX = 36_500  # [days] longest validity
ORGANISATION = "skyflock"
CA_CERT, CA_KEY = "ca.pem", "ca.key"
GOVERNANCE, PERMISSIONS = "governance.p7s", "permissions.p7s"
MANIFEST = "pki.json"
_CA_EXT = ("basicConstraints=critical,CA:TRUE\n"
           "keyUsage=critical,keyCertSign,cRLSign,digitalSignature\n")
_LEAF_EXT = "basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature,keyAgreement\n"


class PkiError(ValueError):
    """Bad arguments to, or a failed step of, ``pki init``; the message is one line."""


@dataclass(frozen=True)
class PkiParams:
    """What ``pki init`` makes."""

    vehicles: int  # identities vehicle-0 .. vehicle-(vehicles-1); 0 = leader
    read_only: tuple[int, ...] = ()  # vehicle ids allowed to subscribe only
    days: int = 365  # [days] validity of the certificates and the grants

    def __post_init__(self) -> None:
        if isinstance(self.vehicles, bool) or not isinstance(self.vehicles, int) \
                or not 1 <= self.vehicles <= VEHICLES_MAX:
            raise PkiError(f"--vehicles: must be an integer in [1, {VEHICLES_MAX}] "
                           f"(got {self.vehicles!r})")
        if isinstance(self.days, bool) or not isinstance(self.days, int) \
                or not 1 <= self.days <= DAYS_MAX:
            raise PkiError(f"--days: must be an integer in [1, {DAYS_MAX}] (got {self.days!r})")
        bad = [i for i in self.read_only if not 0 <= i < self.vehicles]
        if bad:
            raise PkiError(f"--read-only: must be vehicle ids in [0, {self.vehicles - 1}] "
                           f"(got {bad[0]})")


def parse_ids(text: str) -> tuple[int, ...]:
    """``"1,3"`` -> ``(1, 3)`` (``--read-only``); raises PkiError on anything else."""
    items = [s.strip() for s in text.split(",")] if text.strip() else []
    try:
        ids = tuple(int(s, 10) for s in items)
    except ValueError:
        raise PkiError(f"--read-only: must be comma-separated vehicle ids, e.g. 1,3 "
                       f"(got {text!r:.60})") from None
    return tuple(dict.fromkeys(ids))


def identity_name(vid: int) -> str:
    """The identity (certificate, grant) of vehicle ``vid``."""
    return f"vehicle-{vid}"


def subject_name(name: str) -> str:
    """An identity's subject as the permissions document states it (RFC 4514 order)."""
    return f"CN={name},O={ORGANISATION}"


@dataclass(frozen=True)
class Pki:
    """The files of a folder ``pki init`` wrote."""

    root: Path

    @property
    def ca_cert(self) -> Path:
        return self.root / CA_CERT

    @property
    def governance(self) -> Path:
        return self.root / GOVERNANCE

    @property
    def permissions(self) -> Path:
        return self.root / PERMISSIONS

    def cert(self, name: str) -> Path:
        return self.root / f"{name}.pem"

    def key(self, name: str) -> Path:
        return self.root / f"{name}.key"


def init_pki(out: Path, params: PkiParams, openssl: str = "openssl") -> Pki:
    """Make the CA, every vehicle's identity and the signed documents in ``out``.

    ``out`` must be new or empty: a CA is never overwritten. Raises PkiError.
    """
    exe = shutil.which(openssl)
    if exe is None:
        raise PkiError(f"openssl: command {openssl!r} not found (install OpenSSL)")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise PkiError(f"--out: {str(out)!r} exists and is not an empty folder "
                       "(pki init never overwrites a CA)")
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
        os.chmod(out, 0o700)
    except OSError as exc:
        raise PkiError(f"--out: cannot create {str(out)!r} ({exc.strerror})") from None
    pki = Pki(out.resolve())
    try:
        _make(pki, params, exe)
    except BaseException:  # leave no half-made PKI behind
        if created:
            shutil.rmtree(pki.root, ignore_errors=True)
        else:
            for f in pki.root.iterdir():
                f.unlink()
        raise
    return pki


def _make(pki: Pki, params: PkiParams, exe: str) -> None:
    """The openssl steps of :func:`init_pki`, in ``pki.root``."""
    now = datetime.now(UTC).replace(microsecond=0)
    not_before, not_after = now - timedelta(minutes=5), now + timedelta(days=params.days)
    run = _Runner(exe, pki.root)
    (pki.root / "ca.ext").write_text(_CA_EXT)
    (pki.root / "leaf.ext").write_text(_LEAF_EXT)
    run("CA key", "genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:prime256v1",
        "-out", CA_KEY)
    run("CA request", "req", "-new", "-key", CA_KEY, "-subj", _subj(f"{ORGANISATION} CA"),
        "-out", "ca.csr")
    run("CA certificate", "x509", "-req", "-in", "ca.csr", "-signkey", CA_KEY, "-sha256",
        "-days", str(params.days), "-extfile", "ca.ext", "-set_serial", "1", "-out", CA_CERT)
    names = [identity_name(v) for v in range(params.vehicles)]
    for serial, name in enumerate(names, start=2):
        _identity(run, pki, name, serial, params.days)
    grants = [Grant(n, subject_name(n), publish=v not in params.read_only)
              for v, n in enumerate(names)]
    _sign_document(run, pki, "governance", governance_xml())
    _sign_document(run, pki, "permissions", permissions_xml(grants, not_before, not_after))
    for tmp in ("ca.csr", "ca.ext", "leaf.ext"):
        (pki.root / tmp).unlink()
    for key in [CA_KEY, *(f"{n}.key" for n in names)]:
        os.chmod(pki.root / key, 0o600)
    (pki.root / MANIFEST).write_text(json.dumps({
        "vehicles": params.vehicles, "read_only": sorted(params.read_only),
        "identities": names, "not_before": not_before.isoformat(),
        "not_after": not_after.isoformat(), "organisation": ORGANISATION,
    }, indent=2) + "\n")


class _Runner:
    """Runs one openssl step in the PKI folder; a failure becomes a one-line PkiError."""

    def __init__(self, exe: str, cwd: Path) -> None:
        self.exe, self.cwd = exe, cwd

    def __call__(self, step: str, *args: str) -> None:
        p = subprocess.run([self.exe, *args], cwd=self.cwd, capture_output=True, text=True,
                           stdin=subprocess.DEVNULL, timeout=60, check=False)
        if p.returncode != 0:
            lines = [ln.strip() for ln in (p.stderr or p.stdout).splitlines() if ln.strip()]
            raise PkiError(f"openssl ({step}) failed: {lines[-1] if lines else p.returncode}")


def _subj(common_name: str) -> str:
    return f"/O={ORGANISATION}/CN={common_name}"


def _identity(run: _Runner, pki: Pki, name: str, serial: int, days: int) -> None:
    key, csr = pki.key(name).name, f"{name}.csr"
    run(f"{name} key", "genpkey", "-algorithm", "EC", "-pkeyopt",
        "ec_paramgen_curve:prime256v1", "-out", key)
    run(f"{name} request", "req", "-new", "-key", key, "-subj", _subj(name), "-out", csr)
    run(f"{name} certificate", "x509", "-req", "-in", csr, "-CA", CA_CERT, "-CAkey", CA_KEY,
        "-sha256", "-days", str(days), "-extfile", "leaf.ext", "-set_serial", str(serial),
        "-out", pki.cert(name).name)
    (pki.root / csr).unlink()


def _sign_document(run: _Runner, pki: Pki, stem: str, xml: str) -> None:
    """Write ``stem.xml`` and its S/MIME signature by the CA, ``stem.p7s`` (clear text)."""
    (pki.root / f"{stem}.xml").write_text(xml, encoding="utf-8")
    run(f"sign {stem}", "smime", "-sign", "-in", f"{stem}.xml", "-text", "-signer", CA_CERT,
        "-inkey", CA_KEY, "-out", f"{stem}.p7s")

