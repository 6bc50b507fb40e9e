"""``python -m skyflock`` is the ``skyflock`` command."""

import sys

from .cli import main

sys.exit(main())
