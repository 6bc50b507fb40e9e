"""Stopping on a signal: a run ends well when asked to end.

SIGINT (Ctrl-C), SIGTERM (a batch system's time limit, ``kill``) and SIGHUP (the terminal or
ssh connection went away) all ask the running command to stop at its next step: the
simulation loop sees the request between two of its compiled chunks (tens of ms), everything
recorded so far is written, ``exit_status`` says which signal came and at which simulated
time, and the command exits with ``128 + signal number`` as a shell reports it (130, 143,
129). A second signal while stopping stops at once (``KeyboardInterrupt``); the metrics of
the last checkpoint stay on disk.

The request is process-wide (signals are); :func:`stop_on_signals` installs the handlers for
the length of a command and :func:`requested` is what loops poll.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@dataclass(frozen=True)
class StopRequest:
    """A signal that asked the run to stop."""

    signum: int
    wall: float  # UNIX time it arrived [s]

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        """What a shell reports for a process ended by this signal."""
        return 128 + self.signum


_request: StopRequest | None = None


def requested() -> StopRequest | None:
    """The stop request received so far, if any."""
    return _request


def request(signum: int) -> None:
    """Ask to stop as if ``signum`` had arrived (also what the handlers do)."""
    global _request
    _request = StopRequest(signum, time.time())


def clear() -> None:
    """Forget a request (before the next command of a long-lived process)."""
    global _request
    _request = None


def _handle(signum: int, frame: FrameType | None) -> None:
    if _request is not None:  # asked twice: stop now
        raise KeyboardInterrupt
    request(signum)
    name = signal.Signals(signum).name
    print(f"skyflock: {name}: stopping at the next step and writing what was recorded "
          f"(send it again to quit at once)", file=sys.stderr, flush=True)


@contextmanager
def stop_on_signals(quiet: bool = False) -> Iterator[None]:
    """Within the block, SIGINT, SIGTERM and SIGHUP ask to stop instead of killing the
    process (``quiet``: say nothing on stderr when one arrives)."""
    clear()
    handler = _quiet if quiet else _handle
    old = {sig: signal.signal(sig, handler) for sig in STOP_SIGNALS}
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def _quiet(signum: int, frame: FrameType | None) -> None:
    if _request is not None:
        raise KeyboardInterrupt
    request(signum)
