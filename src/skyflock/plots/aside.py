"""A run's figures drawn in a forked process, beside what the calling process writes meanwhile.

matplotlib holds the GIL for most of its work, so figures drawn in one thread take turns with
whatever Python the other threads run (building run.mcap's messages, pyarrow's columns). A
child made by ``fork`` has an interpreter of its own: it draws on the other core, reading the
run's arrays from the memory it shares with its parent until either writes to it. Its result
(the files, or the exception it raised) comes back through a pipe, pickled.

Only on Linux: elsewhere (and where ``fork`` fails, e.g. out of memory)
:func:`draw_aside` returns None and the caller draws in its own process. The child uses no
compiled parallel code and no DDS, the parts of the parent that a fork does not copy (their
threads); the import of the figures' module is finished before the fork.
"""

from __future__ import annotations

import gc
import os
import pickle
import signal
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

from ..sim.result import Result

Waiter = Callable[[], list[Path]]


def draw_aside(res: Result, out: Path, overrides: Sequence[str] = ()) -> Waiter | None:
    """Start drawing ``res``'s figures into ``out`` in a forked child and return the function
    that waits for it: it returns the files written, or raises what the child raised. None
    where no child can be forked (not Linux, or ``fork`` failed)."""
    if not sys.platform.startswith("linux"):
        return None
    from .figures import write_all  # imported whole before the fork

    reader, writer = os.pipe()
    for stream in (sys.stdout, sys.stderr):
        stream.flush()  # what is buffered would be written twice, once by each process
    gc.freeze()  # neither process's collector walks the objects they share (and copies them)
    try:
        with warnings.catch_warnings():  # Python 3.12+ warns of fork beside threads
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
    except OSError:
        gc.unfreeze()
        os.close(reader)
        os.close(writer)
        return None
    if pid == 0:  # the child: draw, report, exit without the parent's exit handlers
        gc.disable()  # what it leaves is freed at its exit
        os.close(reader)
        _child(lambda: write_all(res, out, overrides), writer)
    os.close(writer)
    return lambda: _wait(pid, reader)


def _child(draw: Callable[[], list[Path]], writer: int) -> None:
    code = 0
    try:
        report = pickle.dumps(("files", draw()))
    except BaseException as exc:  # every failure goes back to the parent
        code = 1
        try:
            report = pickle.dumps(("error", exc))
        except Exception:  # one that cannot be pickled
            report = pickle.dumps(("error", RuntimeError(f"figures: {exc!r}")))
    try:
        with os.fdopen(writer, "wb") as f:
            f.write(report)
    finally:
        os._exit(code)


def _wait(pid: int, reader: int) -> list[Path]:
    """The child's files, or its exception raised here; a child still drawing when this
    process is interrupted is killed."""
    try:
        with os.fdopen(reader, "rb") as f:
            report = f.read()
        _, status = os.waitpid(pid, 0)
    except BaseException:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        raise
    finally:
        gc.unfreeze()
    if not report:
        raise RuntimeError(f"figures: the process drawing them ended without a result "
                           f"({_ended(status)})")
    kind, value = pickle.loads(report)
    if kind == "error":
        raise value
    return value


def _ended(status: int) -> str:
    if os.WIFSIGNALED(status):
        return f"signal {signal.Signals(os.WTERMSIG(status)).name}"
    return f"exit status {os.waitstatus_to_exitcode(status)}"
