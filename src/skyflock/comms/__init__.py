"""Comms role: transports that carry vehicle states between vehicles."""

from .contracts import SwarmSnapshot, SwarmView, Transport
from .ideal import IdealTransport

__all__ = ["IdealTransport", "SwarmSnapshot", "SwarmView", "Transport"]
