"""Private test hosts: one network namespace per vehicle, a bridge, nftables loss.

``NetLab(n, loss=0.2)`` builds, as root, ``n`` namespaces ``<prefix>-<k>``,
each with one veth interface ``eth0`` (address ``10.213.0.<k+1>/24``) whose
other end is a port of a bridge in a hub namespace ``<prefix>-hub``. Nothing
is created in the machine's own namespace, so no packet can leave: the
hosts reach each other and nothing else. In each host an nftables rule drops
the given fraction of incoming UDP packets (``numgen random mod 1000 <
permille drop``), so every packet between two hosts is lost with that
probability, DDS discovery included; counters give the loss actually
applied. Leaving the ``with`` block (or ``close()``) deletes every
namespace, and with them the interfaces.

``tc netem`` would add delay and jitter, but this kernel has no
``sch_netem``; nftables random drop is what works in a namespace.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import subprocess
from dataclasses import dataclass

SUBNET = "10.213.0"  # a /24 that exists only inside the lab's namespaces
TABLE = "skyflock_loss"


class NetLabError(RuntimeError):
    """The lab cannot be built here (not root, no ip/nft, or a command failed)."""


def unavailable_reason() -> str | None:
    """None when a NetLab can be built on this machine, else a one-line reason."""
    if os.geteuid() != 0:
        return "network namespaces and nftables need root"
    for tool in ("ip", "nft"):
        if shutil.which(tool) is None:
            return f"'{tool}' not found (Debian packages iproute2 / nftables)"
    return None


@dataclass(frozen=True)
class Host:
    """One lab host: its namespace, interface and address."""

    netns: str
    address: str
    interface: str = "eth0"

    def prefix(self) -> list[str]:
        """Command prefix that runs a program inside this host."""
        return ["ip", "netns", "exec", self.netns]


class NetLab:
    """``hosts`` namespaces on one private bridge, each dropping ``loss`` of its UDP input."""

    def __init__(self, hosts: int, loss: float = 0.0) -> None:
        if not 1 <= hosts <= 250:
            raise ValueError(f"hosts: must be an integer in [1, 250] (got {hosts})")
        if not 0.0 <= loss <= 1.0:
            raise ValueError(f"loss: must be a fraction in [0, 1] (got {loss})")
        reason = unavailable_reason()
        if reason is not None:
            raise NetLabError(reason)
        self.loss = loss
        self.prefix = f"sf{secrets.token_hex(3)}"
        self.hub = f"{self.prefix}-hub"
        self.hosts = [Host(f"{self.prefix}-{k}", f"{SUBNET}.{k + 1}") for k in range(hosts)]
        self._made: list[str] = []
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    def __enter__(self) -> NetLab:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _ip(self, *args: str) -> None:
        _run(["ip", *args])

    def _build(self) -> None:
        self._ip("netns", "add", self.hub)
        self._made.append(self.hub)
        self._ip("-n", self.hub, "link", "add", "br0", "type", "bridge")
        self._ip("-n", self.hub, "link", "set", "br0", "up")
        for k, h in enumerate(self.hosts):
            self._ip("netns", "add", h.netns)
            self._made.append(h.netns)
            port = f"p{k}"
            self._ip("-n", self.hub, "link", "add", port, "type", "veth",
                     "peer", "name", h.interface, "netns", h.netns)
            self._ip("-n", self.hub, "link", "set", port, "master", "br0", "up")
            self._ip("-n", h.netns, "addr", "add", f"{h.address}/24", "dev", h.interface)
            self._ip("-n", h.netns, "link", "set", h.interface, "up")
            self._ip("-n", h.netns, "link", "set", "lo", "up")
            self._nft(h, self._ruleset())

    def _ruleset(self) -> str:
        permille = round(1000 * self.loss)
        drop = (f"meta l4proto udp numgen random mod 1000 < {permille} counter drop"
                if permille else "")
        return (f"table inet {TABLE} {{\n chain input {{\n"
                "  type filter hook input priority 0; policy accept;\n"
                f"  meta l4proto udp counter\n  {drop}\n }}\n}}\n")

    @staticmethod
    def _nft(h: Host, ruleset: str) -> None:
        _run([*h.prefix(), "nft", "-f", "-"], stdin=ruleset)

    def peers(self, k: int) -> list[str]:
        """The other hosts' addresses (DDS unicast discovery peers of host ``k``)."""
        return [h.address for i, h in enumerate(self.hosts) if i != k]

    def counters(self) -> dict[str, int]:
        """UDP packets seen and dropped at the hosts' inputs since the lab was built."""
        seen = dropped = 0
        for h in self.hosts:
            out = _run([*h.prefix(), "nft", "-j", "list", "table", "inet", TABLE])
            rules = [x["rule"] for x in json.loads(out)["nftables"] if "rule" in x]
            for r in rules:
                c = next((e["counter"] for e in r["expr"] if "counter" in e), None)
                if c is None:
                    continue
                if any("drop" in e for e in r["expr"]):
                    dropped += c["packets"]
                else:
                    seen += c["packets"]
        return {"udp_packets": seen, "udp_dropped": dropped}

    def close(self) -> None:
        while self._made:
            ns = self._made.pop()
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, check=False)


def _run(cmd: list[str], stdin: str | None = None) -> str:
    p = subprocess.run(cmd, input=stdin, capture_output=True, text=True, check=False)
    if p.returncode != 0:
        msg = (p.stderr or p.stdout).strip().splitlines()
        raise NetLabError(f"{' '.join(cmd[:6])}: {msg[-1] if msg else 'failed'}")
    return p.stdout
