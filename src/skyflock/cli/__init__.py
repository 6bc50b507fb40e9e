"""Command line: ``skyflock run | launch | agent | monitor | sweep | experiment | animate |
scenarios | pki | --version``.

Errors in scenarios or overrides print one line, ``skyflock: error: ...``, and exit with
status 2; no traceback. Each command is in a module of its own: ``runs`` (run, launch),
``agents`` (agent, monitor), ``tools`` (scenarios, animate, pki); ``main`` builds the parser
and hands each command over.
"""

from .main import build_parser, entry, main

__all__ = ["build_parser", "entry", "main"]
