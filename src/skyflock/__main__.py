"""``python -m skyflock`` is the ``skyflock`` command."""

from .cli import entry

entry()
