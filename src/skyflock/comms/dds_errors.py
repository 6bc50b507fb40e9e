"""Errors of the comms role (importable without loading the DDS library)."""


class TransportError(RuntimeError):
    """A transport could not be set up or broke; the message is one line."""
