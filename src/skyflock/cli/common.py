"""What every command shares: the parser class, one-line errors and warnings."""

from __future__ import annotations

import argparse
import sys

EXIT_USAGE = 2
INTERFACE_HELP = "network interface (default lo: this machine only)"


class Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, like every other error here
        self.exit(EXIT_USAGE, f"skyflock: error: {message}\n")


def positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not v > 0.0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a number of seconds > 0 (got {text!r})")
    return v


def show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings as one line each, ``skyflock: warning: ...``."""
    print(f"skyflock: warning: {message}", file=sys.stderr)


def fail(msg: str) -> int:
    print(f"skyflock: error: {msg}", file=sys.stderr)
    return EXIT_USAGE
